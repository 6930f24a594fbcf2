"""Files a scenario makes the tool read: regular files of bounded size, or a clean refusal.

Every file a scenario names (the scenario itself, a settlement CSV, a measured irregularity CSV,
a vehicle or track FMU) goes through `read_input` (read it) or `check_input` (another library
reads it: the FMU's zip archive). A FIFO would block the reader, /dev/zero would never end, a
directory cannot be read: each is refused before a byte is read, naming the key and the path.
The file is opened without blocking and checked again on the open descriptor, so a path
swapped for a FIFO between the two checks cannot block either; at most the bound + 1 bytes
are read, so a file that grows (or a /proc file of size 0) is refused too.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import ParameterError

MiB = 1 << 20
MAX_INPUT_BYTES = 64 * MiB
"""Largest data file a scenario may name when no [limits] key bounds it (a settlement CSV):
64 MiB is about two million x,s rows, far beyond any surveyed profile."""
MAX_SCENARIO_BYTES = 10_000_000  # a scenario is a short text file; a huge one is a mistake

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _checked(st: os.stat_result, key: str, path: Path, max_bytes: int, limit: str) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(key, str(path), f"is not a regular file ({_kind(st.st_mode)})")
    if st.st_size > max_bytes:
        raise ParameterError(key, str(path), f"has {st.st_size} bytes, at most {limit or max_bytes}")


def _stat(path: Path, key: str) -> os.stat_result:
    try:
        return os.stat(path)
    except FileNotFoundError:
        raise ParameterError(key, str(path), "does not exist") from None
    except (OSError, ValueError) as e:  # ValueError: an embedded NUL
        raise ParameterError(key, str(path), f"cannot be read ({getattr(e, 'strerror', None) or e})") from None


def check_input(path, key: str, max_bytes: int = MAX_INPUT_BYTES, limit: str = "") -> Path:
    """`path` if it is a regular file of at most max_bytes [B], else ParameterError(key, path, rule).

    limit: how the bound is named in the message (e.g. "limits.fmu_bytes = 2147483648")."""
    path = Path(path)
    _checked(_stat(path, key), key, path, max_bytes, limit)
    return path


def read_input(path, key: str, max_bytes: int = MAX_INPUT_BYTES, limit: str = "") -> bytes:
    """The bytes of `path`, a regular file of at most max_bytes [B] (see check_input)."""
    path = check_input(path, key, max_bytes, limit)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        raise ParameterError(key, str(path), f"cannot be read ({e.strerror or e})") from None
    with os.fdopen(fd, "rb") as f:
        _checked(os.fstat(fd), key, path, max_bytes, limit)  # the path may have been swapped
        try:
            data = f.read(max_bytes + 1)
        except OSError as e:
            raise ParameterError(key, str(path), f"cannot be read ({e.strerror or e})") from None
    if len(data) > max_bytes:
        raise ParameterError(key, str(path), f"has more than {limit or max_bytes} bytes")
    return data


def read_text(path, key: str, max_bytes: int = MAX_INPUT_BYTES, limit: str = "") -> str:
    """The text of `path` (UTF-8, a byte-order mark dropped), read as `read_input`."""
    data = read_input(path, key, max_bytes, limit)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ParameterError(key, str(path), f"cannot be read as text: not UTF-8 (byte "
                             f"{e.start} is 0x{data[e.start]:02x}: a binary file, or text in "
                             "another encoding)") from None

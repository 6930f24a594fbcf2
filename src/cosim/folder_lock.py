"""One run per output folder: a lock file taken atomically before anything is written.

`cosim run` (its results folder) and `cosim sweep` (the study folder) take `FILE` in the folder
with `os.open(O_CREAT | O_EXCL)`: of two processes exactly one creates it. It holds JSON naming
the owner (pid, host, the pid's start time, when it was taken). While it is held, another run
into the folder is refused with an error naming the folder, the pid and the host. A lock whose
owner is gone (same host, no such pid, or the pid now belongs to a later process) is stale: it
is reclaimed with a note. A lock of another host is never reclaimed (we cannot tell whether its
owner lives): the error says which file to remove. The lock is released at the end, also after
an error or SIGTERM/SIGHUP (turned into SystemExit while it is held, when nothing else handles
them); after SIGKILL it is left behind and reclaimed as stale by the next run.

A thread may take the lock of a folder it already holds (nested calls): only the outermost
release removes it; another thread of the process is refused like another process. Only the
folder itself is locked, not its parents, so a run into a subfolder of a locked folder (a
sweep's cases) is not blocked.
"""
from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import stat
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from .errors import CosimError

FILE = ".cosim.lock"
UNREADABLE_GRACE = 10.0  # s: an empty/garbled lock younger than this is being written, not stale

_held: dict[Path, list] = {}  # folder -> [token, depth, thread] of the locks this process holds


class FolderBusy(CosimError):
    """The folder is locked by another run; `owner` is the lock's JSON (pid, host, started)."""

    def __init__(self, message: str, owner: dict | None = None):
        self.owner = owner or {}
        super().__init__(message)


def _pid_start(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux /proc), None elsewhere."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            stat = f.read().decode("ascii", "replace")
        return stat.rsplit(")", 1)[1].split()[19]  # field 22: starttime (after the comm field)
    except (OSError, IndexError):
        return None


def _alive(pid: int, started: str | None) -> bool:
    """Is `pid` on this host the process that took the lock?"""
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by another user
        pass
    now = _pid_start(pid)
    return started is None or now is None or now == started  # a reused pid is another process


MAX_LOCK_BYTES = 1 << 16  # a lock is a few hundred bytes of JSON


def _read(path: Path) -> dict | None:
    """The lock's JSON, or None; never blocks (a FIFO planted as the lock hung the reader)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        data = json.loads(os.read(fd, MAX_LOCK_BYTES).decode("utf-8"))
    except (OSError, ValueError):
        return None
    finally:
        os.close(fd)
    return data if isinstance(data, dict) else None


def _describe(owner: dict) -> str:
    return (f"pid {owner.get('pid')} on host {owner.get('host')!r}, started "
            f"{owner.get('started', '?')}, {owner.get('what', 'a run')}")


def acquire(folder, what: str = "cosim run", note=None, kind: str = "results directory") -> str:
    """Take the lock of `folder` (created if missing); returns the token for `release`.

    note: called with a line for the log when a stale lock is reclaimed (default: stderr);
    kind: what the folder is, for the messages.
    Raises FolderBusy while another live process holds it, CosimError if the folder cannot be
    written (naming it and the reason).
    """
    folder = Path(folder).resolve()
    note = note or (lambda line: print(f"cosim: {line}", file=sys.stderr))
    if folder in _held:  # this process holds it already: a nested call of the same thread
        if _held[folder][2] != threading.get_ident():
            raise FolderBusy(f"{kind} {folder} is in use by another thread of this process "
                             f"(pid {os.getpid()}): one run per folder")
        _held[folder][1] += 1
        return _held[folder][0]
    path = folder / FILE
    token = secrets.token_hex(8)
    owner = {"pid": os.getpid(), "host": socket.gethostname(), "pid_start": _pid_start(os.getpid()),
             "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "what": what, "token": token}
    if folder.exists() and not folder.is_dir():
        raise CosimError(f"{kind} {folder}: is a file, not a folder; nothing was run (choose "
                         "another -o)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for _ in range(3):  # a reclaimed stale lock may be retaken by a third process meanwhile
            try:
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                _reclaim_or_refuse(folder, path, note, kind)
                continue
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(json.dumps(owner, indent=2) + "\n")
            _held[folder] = [token, 1, threading.get_ident()]
            return token
    except OSError as e:
        raise CosimError(f"{kind} {folder}: not writable, cannot take the lock {FILE} "
                         f"({e.strerror or e}); nothing was run") from None
    raise FolderBusy(f"{kind} {folder}: its lock {path} was taken and released by other "
                     "processes while this one waited; try again")


def _reclaim_or_refuse(folder: Path, path: Path, note, kind: str) -> None:
    """The lock exists: remove it if stale (with a note), else raise FolderBusy."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return  # released meanwhile: try again
    if not stat.S_ISREG(mode):  # this tool writes a regular file only: not reclaimed blindly
        from .files import _kind

        kind_of = "a symbolic link" if stat.S_ISLNK(mode) else _kind(mode)
        raise CosimError(f"{kind} {folder}: its lock {path} is not a regular file ({kind_of}): "
                         "not a lock this tool wrote; remove it if no run is using the folder")
    owner = _read(path)
    here = socket.gethostname()
    if owner is None:
        try:
            age = time.time() - path.stat().st_mtime
        except FileNotFoundError:
            return  # released meanwhile: try again
        if age < UNREADABLE_GRACE:
            raise FolderBusy(f"{kind} {folder} is being locked by another process "
                             f"({path} is being written); try again")
        reason = f"unreadable and {age:.0f} s old"
    elif owner.get("host") != here:
        raise FolderBusy(f"{kind} {folder} is in use by {_describe(owner)}: one run per "
                         f"folder (if that run is gone, remove {path})", owner)
    elif _alive(owner.get("pid"), owner.get("pid_start")):
        raise FolderBusy(f"{kind} {folder} is in use by {_describe(owner)}: one run per "
                         "folder (wait for it, or choose another -o)", owner)
    else:
        reason = f"its owner, {_describe(owner)}, is gone"
    # rename first: of two processes reclaiming at once, only one moves this lock away
    grave = path.with_name(f"{FILE}.stale-{os.getpid()}-{secrets.token_hex(4)}")
    try:
        os.rename(path, grave)
    except FileNotFoundError:
        return
    grave.unlink(missing_ok=True)
    note(f"reclaimed the stale lock of {folder} ({reason})")


def release(folder, token: str) -> None:
    """Give the lock back (the outermost release of this process removes the file, if it is
    still ours)."""
    folder = Path(folder).resolve()
    held = _held.get(folder)
    if held is None or held[0] != token:
        return
    held[1] -= 1
    if held[1] > 0:
        return
    del _held[folder]
    path = folder / FILE
    owner = _read(path)
    if owner is not None and owner.get("token") == token:
        path.unlink(missing_ok=True)


@contextmanager
def locked(folder, what: str = "cosim run", note=None, kind: str = "results directory"):
    """The folder's lock for the duration of the block (released on any exit)."""
    token = acquire(folder, what, note, kind)
    try:
        with _exit_on_termination():
            yield
    finally:
        release(folder, token)


@contextmanager
def _exit_on_termination():
    """SIGTERM/SIGHUP with their default action (kill, no cleanup) raise SystemExit instead,
    so the lock is released; a handler installed inside (a run's) takes precedence."""
    names = ("SIGTERM", "SIGHUP")
    sigs = [s for s in (getattr(signal, n, None) for n in names) if s is not None]
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def leave(signum, frame):
        raise SystemExit(128 + signum)

    old = {}
    for s in sigs:
        if signal.getsignal(s) == signal.SIG_DFL:
            old[s] = signal.signal(s, leave)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)

"""Small C kernels, compiled on first use and loaded with ctypes, or None (the numpy path).

A kernel module `x.py` keeps its C source in `x.c` beside it (`source(__file__)` reads it; the
FMU build packs the `*.c` files with the `*.py` and hashes both, the wheel ships them as
package data), and may join it to other modules' sources. `load(name, source, signatures)`
compiles the source with the system C compiler (`$CC`, else cc or gcc; -O2, no
-march=native: the same arithmetic on every x86-64) into the kernel cache, in a file named by
the hash of source and flags, written under a temporary name and renamed (concurrent
processes share it), loads it and declares the functions' argument types. Any failure (no
compiler, a compile error, a library that will not load) gives one warning line on stderr and
None: the caller keeps its numpy code, never crashes. `TTI_KERNELS=numpy` turns the compiled
kernels off (to compare both paths or rule the kernels out).

Why ctypes and a compiler at run time rather than numba or Cython: measured on the track's
banded solve and the vehicle step, a C loop called through ctypes is as fast as numba's (numba
adds a 40 MB dependency, ~0.4 s of JIT per kernel and process, and cannot follow the
FMU into an interpreter that lacks it), and Cython would need a build step at `pip install`
for a module that pythonfmu copies into the FMU as source. gcc is there wherever the tests
run (they compile a C FMU); where it is not, the numpy path answers the same to round-off.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

FLAGS = ["-O2", "-std=c99", "-fPIC", "-shared", "-fno-fast-math"]
_LOADED: dict[str, ctypes.CDLL | None] = {}


def cache_dir() -> Path:
    """Where compiled kernels are kept: the FMU cache's `kernels/` (`$COSIM_CACHE`, else
    `$XDG_CACHE_HOME/tti-cosim`, else `~/.cache/tti-cosim`, as `cosim.build` resolves it: the
    FMUs may not import the master)."""
    if os.environ.get("COSIM_CACHE"):
        base = Path(os.environ["COSIM_CACHE"])
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "tti-cosim"
    return base / "kernels"


def _compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc"):
        if cc and shutil.which(cc):
            return cc
    return None


def _build(name: str, source: str) -> Path:
    key = hashlib.sha256("\0".join([source, *FLAGS, sys.platform]).encode()).hexdigest()[:16]
    target = cache_dir() / f"{name}-{key}.so"
    if target.is_file():
        return target
    cc = _compiler()
    if cc is None:
        raise OSError("no C compiler (cc, gcc or $CC) found")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        src, lib = Path(tmp) / f"{name}.c", Path(tmp) / f"{name}.so"
        src.write_text(source)
        proc = subprocess.run([cc, *FLAGS, "-o", str(lib), str(src), "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            first = (proc.stderr.strip().splitlines() or ["?"])[0]
            raise OSError(f"{cc} failed: {first}")
        os.replace(lib, target)
    return target


def source(module_file: str) -> str:
    """The C source of the kernel module `module_file` (its `__file__`): the file of the same
    name with the suffix `.c` beside it, as written (bytes decoded as UTF-8, no newline
    translation: the compiler sees exactly that text)."""
    return Path(module_file).with_suffix(".c").read_bytes().decode("utf-8")


def load(name: str, source: str, signatures: dict) -> ctypes.CDLL | None:
    """The compiled library `name` with `signatures` ({function: [ctypes argument types]}) set,
    or None (numpy path) after one warning line. Loaded once per process."""
    if name in _LOADED:
        return _LOADED[name]
    lib = None
    if os.environ.get("TTI_KERNELS", "").lower() != "numpy":
        try:
            lib = ctypes.CDLL(str(_build(name, source)))
            for fn, argtypes in signatures.items():
                f = getattr(lib, fn)
                f.argtypes, f.restype = argtypes, None
        except (OSError, AttributeError) as err:
            lib = None
            print(f"tti-cosim: compiled kernels '{name}' unavailable ({err}); using numpy",
                  file=sys.stderr)
    _LOADED[name] = lib
    return lib


_from_buffer, _addressof = ctypes.c_char.from_buffer, ctypes.addressof


def ptr(a) -> int:
    """Address of a numpy array's data (for a ctypes c_void_p argument): through the buffer
    protocol for a writable C-contiguous array (0.6 us against 1.9 us for a.ctypes.data, which
    builds an object; a track step passes some sixty addresses), else a.ctypes.data."""
    try:
        return _addressof(_from_buffer(a))
    except (TypeError, ValueError, BufferError):  # read-only, non-contiguous or empty
        return a.ctypes.data

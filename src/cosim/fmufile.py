"""Open an FMU file safely: inspect it, then extract it once into a cache directory.

An FMU is a zip archive from someone else, so nothing in it is trusted. Before anything is
extracted, every member is checked: no absolute path, no `..` component, no symlink, no
backslash path, no member that would land outside the extraction directory; and the sizes
the archive's central directory declares are bounded (`cosim.limits`: total uncompressed
size, member count, compression ratio of a member), so a zip bomb is refused unread. The
extraction writes no more than those declared sizes. The archive
must hold a valid FMI 2.0 model description with a co-simulation interface and a binary for
this platform, and no member may be encrypted (zip flag bit 0: unreadable without a password).
Any failure is an FMUError naming the file and the problem.

The extraction directory is keyed by the SHA-256 of the file, so the same FMU is
extracted once and reused by every later `open_fmu` (and by every instance of it);
extraction goes to a temporary directory that is renamed into place when complete.
"""
from __future__ import annotations

import atexit
import ctypes
import hashlib
import os
import shutil
import stat
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from .errors import FMUError, ParameterError

_DONE = ".complete"  # marker written last: a directory without it is an interrupted extraction


@dataclass
class FMUFile:
    """An inspected FMU and the directory it is extracted in."""

    path: Path
    unzipdir: Path
    model_description: object  # fmpy.model_description.ModelDescription
    model_identifier: str


def default_cache_dir() -> Path:
    """`<cosim cache>/unzipped` (see `cosim.build.default_cache_dir`)."""
    from .build import default_cache_dir as base

    return base() / "unzipped"


def file_digest(path: Path) -> str:
    """SHA-256 of the file contents (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def unsafe_member(info: zipfile.ZipInfo) -> str | None:
    """Why extracting this member is unsafe, or None if it is a plain relative file/dir."""
    name = info.filename
    if "\\" in name:
        return "contains a backslash"
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return "is an absolute path"
    if ".." in PurePosixPath(name).parts:
        return "contains '..'"
    kind = stat.S_IFMT(info.external_attr >> 16)  # 0 when the archiver stored no file type
    if kind == stat.S_IFLNK:
        return "is a symbolic link"
    if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
        return "is not a regular file or directory"
    return None


_ENCRYPTED = 0x1  # general purpose flag bit 0 of a zip member: encrypted
RATIO_MIN_BYTES = 1 << 20  # members smaller than 1 MiB may compress as well as they like


def archive_problems(infos: list[zipfile.ZipInfo], limits=None) -> list[str]:
    """Size problems of an archive from its central directory alone (nothing is read)."""
    from .limits import DEFAULT

    limits = limits or DEFAULT
    problems = []
    if len(infos) > limits.fmu_members:
        problems.append(f"{len(infos)} members, at most limits.fmu_members = {limits.fmu_members}")
    seen, repeated = set(), []
    for i in infos:
        if i.filename in seen:
            repeated.append(i.filename)
        seen.add(i.filename)
    if repeated:  # two members of one name: which one a tool reads is up to the tool
        problems.append(f"member name(s) repeated: {', '.join(sorted(set(repeated))[:5])}")
    total = sum(i.file_size for i in infos)
    if total > limits.fmu_bytes:
        problems.append(f"{total} bytes uncompressed, at most limits.fmu_bytes = {limits.fmu_bytes}")
    for i in infos:
        if i.file_size > RATIO_MIN_BYTES and i.file_size > limits.fmu_ratio * max(i.compress_size, 1):
            problems.append(f"member {i.filename!r} expands {i.compress_size} to {i.file_size} "
                            f"bytes (ratio {i.file_size / max(i.compress_size, 1):.0f}, at most "
                            f"limits.fmu_ratio = {limits.fmu_ratio:g}): a zip bomb?")
            break
    return problems


def inspect_fmu(path: Path, validate: bool = True, limits=None) -> tuple[object, list[str]]:
    """Check `path` without extracting it; returns (model description, member names).

    Raises FMUError for: not a zip, an unsafe or encrypted member, sizes beyond `limits`
    (cosim.limits.SizeLimits; default: the defaults), no or invalid modelDescription.xml,
    no co-simulation interface, no binary for this platform. `validate` applies fmpy's
    schema and basic checks (as `fmpy.simulate_fmu` does); without it only an XML that
    fmpy cannot read at all is invalid.
    """
    import fmpy
    from fmpy import read_model_description

    from .files import check_input
    from .limits import DEFAULT

    path = Path(path)
    label = str(path)
    bound = (limits or DEFAULT).fmu_bytes  # a zip holds at most about its contents' size
    try:  # a FIFO or a device would block zipfile or never end
        check_input(path, "fmu", bound, f"limits.fmu_bytes = {bound}")
    except ParameterError as e:
        raise FMUError(f"{label}: " + ("no such file" if e.rule == "does not exist" else e.rule)) from None
    if not zipfile.is_zipfile(path):
        raise FMUError(f"{label}: not an FMU (not a zip archive)")
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, OSError) as e:
        raise FMUError(f"{label}: unreadable zip archive ({e})") from None
    sizes = archive_problems(infos, limits)
    if sizes:
        raise FMUError(f"{label}: refused before extraction: " + "; ".join(sizes))
    bad = [f"{i.filename!r} {why}" for i in infos if (why := unsafe_member(i))]
    if bad:
        raise FMUError(f"{label}: refused, member paths would escape the extraction directory: "
                       + "; ".join(bad))
    locked = [i.filename for i in infos if i.flag_bits & _ENCRYPTED]
    if locked:  # zipfile would ask for a password (RuntimeError) when reading them
        raise FMUError(f"{label}: refused, encrypted member(s) {', '.join(map(repr, locked[:5]))}: "
                       "an FMU must be a plain, unencrypted zip archive")
    names = [i.filename for i in infos]
    if "modelDescription.xml" not in names:
        raise FMUError(f"{label}: no modelDescription.xml in the archive")
    try:
        md = read_model_description(str(path), validate=validate)
    except Exception as e:  # noqa: BLE001 - fmpy raises ValidationError, plain Exception, lxml
        # and zipfile errors (a corrupt member) for an untrusted file: every one is a refusal
        detail = "; ".join(getattr(e, "problems", [])) or str(e)
        raise FMUError(f"{label}: invalid model description: {detail}") from None
    if md.fmiVersion != "2.0":
        raise FMUError(f"{label}: FMI version {md.fmiVersion} (this tool runs FMI 2.0 FMUs)")
    if md.coSimulation is None:
        raise FMUError(f"{label}: no co-simulation interface (model exchange only)")
    ident = md.coSimulation.modelIdentifier
    binary = f"binaries/{fmpy.platform}/{ident}{fmpy.sharedLibraryExtension}"
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") > 1})
        raise FMUError(f"{label}: no binary for this platform ({binary} missing; "
                       f"platforms in the FMU: {', '.join(have) or 'none'})")
    return md, names


def open_fmu(path: Path, cache_dir: Path | None = None, limits=None,
             validate: bool = True) -> FMUFile:
    """Inspect `path` and extract it (once per file content) under `cache_dir`."""
    path = Path(path).resolve()
    md, _ = inspect_fmu(path, validate=validate, limits=limits)
    _register_exit_hook()
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    target = cache / f"{path.stem}-{file_digest(path)[:20]}"
    if not (target / _DONE).is_file():
        _extract(path, cache, target)
    return FMUFile(path=path, unzipdir=target, model_description=md,
                   model_identifier=md.coSimulation.modelIdentifier)


def _extract(path: Path, cache: Path, target: Path) -> None:
    tmp = Path(tempfile.mkdtemp(prefix=".extract-", dir=cache))
    os.chmod(tmp, 0o755)  # mkdtemp makes it private; the extraction is shared like the cache
    root = tmp.resolve()
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                dest = (root / info.filename).resolve()
                if root != dest and root not in dest.parents:  # second line of defence
                    raise FMUError(f"{path}: member {info.filename!r} escapes the extraction directory")
                if info.is_dir():
                    dest.mkdir(parents=True, exist_ok=True)
                    continue
                dest.parent.mkdir(parents=True, exist_ok=True)
                with zf.open(info) as src, open(dest, "wb") as out:
                    # zipfile stops at the declared (bounded) size and checks the CRC
                    shutil.copyfileobj(src, out)
                if (info.external_attr >> 16) & 0o111:
                    os.chmod(dest, 0o755)
        (tmp / _DONE).write_text(str(path))
        if target.exists():  # an interrupted earlier extraction (no marker): replace it
            shutil.rmtree(target, ignore_errors=True)
        try:
            tmp.rename(target)
        except OSError:  # another process finished the same extraction first
            if not (target / _DONE).is_file():
                raise
            shutil.rmtree(tmp, ignore_errors=True)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError,
            NotImplementedError, RuntimeError) as e:  # RuntimeError: encrypted (refused earlier)
        shutil.rmtree(tmp, ignore_errors=True)  # a corrupt member (CRC, truncated) or a full disk
        raise FMUError(f"{path}: cannot be extracted ({e.__class__.__name__}: {e})") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def release_pythonfmu_globals() -> int:
    """Drop the global interpreter handle of every loaded pythonfmu binary; returns how many.

    Works around a use-after-free at process exit in pythonfmu 0.7 (docs/fmi-tools.md): its
    binary keeps a static `std::shared_ptr` that a C++ static destructor frees and an ELF
    destructor then writes to, which can corrupt the heap and abort the process after it
    has finished its work. Calling the binary's `finalizePythonInterpreter` export first
    leaves a null pointer to both. Safe at any time: live instances hold their own reference.
    Linux only (elsewhere a no-op).
    """
    if not sys.platform.startswith("linux"):
        return 0
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return 0
    paths = set()
    for line in maps.splitlines():
        fields = line.split(maxsplit=5)
        # a host that extracted the FMU to a temporary directory (fmpy's simulate_fmu) has
        # deleted the file: the mapping reads "<path> (deleted)", and dlopen(RTLD_NOLOAD)
        # still finds the loaded library by its name
        path = fields[5].removesuffix(" (deleted)") if len(fields) == 6 else ""
        if path.endswith(".so") and "/binaries/" in path:
            paths.add(path)  # FMU binaries live in <extraction dir>/binaries/<platform>/
    released = 0
    for p in sorted(paths):
        try:
            lib = ctypes.CDLL(p, mode=os.RTLD_NOW | os.RTLD_NOLOAD)  # only if already loaded
        except OSError:
            continue
        finalize = getattr(lib, "finalizePythonInterpreter", None)  # pythonfmu binaries only
        if finalize is not None:
            finalize()
            released += 1
    return released


_hook_registered = False


def _register_exit_hook() -> None:
    """Run `release_pythonfmu_globals` when Python exits (before the C-level destructors)."""
    global _hook_registered
    if not _hook_registered:
        atexit.register(release_pythonfmu_globals)
        _hook_registered = True

"""Build the project's FMUs with pythonfmu into a cache directory (`cosim build`).

Each FMU lives in `fmus/<name>/`: the facade script `tti_<name>_fmu.py` (one Fmi2Slave
subclass), its physics modules and packages (every other `*.py` and every package directory
there, e.g. `fmus/track/tti_track/`), the C sources of its kernels (`*.c` beside the modules
that compile them) and the shared `fmus/common/*.py`.
An FMU is rebuilt only when those sources, the build options or pythonfmu change: the
cache key is a hash of all three. The pythonfmu build runs in a subprocess because it
imports the facade by module name, which must not leak into the master's interpreter.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import FMUError

FMU_NAMES = ("track", "vehicle", "contact", "vehicle3d", "track3d")
DEFAULT_OPTIONS = {"track": {"n_contacts": 32, "n_monitors": 8}, "vehicle": {},
                   "contact": {"n_wheels": 4}, "vehicle3d": {},
                   "track3d": {"n_contacts": 16, "n_monitors": 8}}
SOURCE_DIRS: dict[str, str] = {"vehicle3d": "vehicle", "track3d": "track"}
"""FMUs whose sources live in another FMU's directory (e.g. a 3D variant sharing the physics
package): name -> directory under fmus/. The default is the FMU's own name."""


def sources_root() -> Path:
    """Directory holding `track/`, `vehicle/`, `common/` (repo checkout or installed wheel)."""
    try:
        import cosim_fmu_sources  # installed wheel or editable install

        return Path(cosim_fmu_sources.__file__).parent
    except ImportError:  # running from a checkout without installing
        return Path(__file__).resolve().parents[2] / "fmus"


def default_cache_dir() -> Path:
    """`$COSIM_CACHE`, else `$XDG_CACHE_HOME/tti-cosim`, else `~/.cache/tti-cosim`."""
    if os.environ.get("COSIM_CACHE"):
        return Path(os.environ["COSIM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "tti-cosim"


@dataclass
class FMUSource:
    """The files one FMU is built from."""

    name: str
    script: Path
    project_files: list[Path] = field(default_factory=list)

    @classmethod
    def of(cls, name: str) -> "FMUSource":
        if name not in FMU_NAMES:
            raise FMUError(f"unknown FMU {name!r}; known: {', '.join(FMU_NAMES)}")
        root = sources_root()
        folder = root / SOURCE_DIRS.get(name, name)
        script = folder / f"tti_{name}_fmu.py"
        if not script.is_file():
            raise FMUError(f"FMU source {script} is missing")
        # another FMU's facade in the same folder is not part of this one
        files = sorted(p for p in folder.glob("*.py") if p != script and not p.name.endswith("_fmu.py"))
        files += sorted(folder.glob("*.c"))  # kernel sources, read beside their modules
        files += sorted(p for p in folder.iterdir() if (p / "__init__.py").is_file())
        files += sorted((root / "common").glob("*.py"))
        return cls(name, script, files)

    def source_files(self) -> list[Path]:
        """Every source file the FMU is built from (package directories expanded)."""
        out = []
        for p in [self.script, *self.project_files]:
            out += sorted(q for q in p.rglob("*") if q.suffix in (".py", ".c")
                          and "__pycache__" not in q.parts) if p.is_dir() else [p]
        return out

    def digest(self, options: dict) -> str:
        import pythonfmu

        h = hashlib.sha256()
        root = self.script.parent
        for p in self.source_files():
            h.update(str(p.relative_to(root) if p.is_relative_to(root) else p.name).encode())
            h.update(p.read_bytes())
        h.update(json.dumps(options, sort_keys=True).encode())
        h.update(pythonfmu.__version__.encode())
        h.update(_postprocess_digest().encode())
        return h.hexdigest()[:16]


def _postprocess_digest() -> str:
    """Changing the post-processor must rebuild the FMUs too."""
    return hashlib.sha256((Path(__file__).parent / "modeldescription.py").read_bytes()).hexdigest()


_NOT_WRITABLE = (errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT,
                 errno.EEXIST, errno.ENOTDIR)  # the last two: a file where a folder should be

_BUILD_SNIPPET = """
import json, sys
from pythonfmu.builder import FmuBuilder
a = json.loads(sys.argv[1])
FmuBuilder.build_FMU(a["script"], dest=a["dest"], project_files=a["files"],
                     canGetAndSetFMUstate=True, canSerializeFMUstate=True)
"""


def build_fmu(name: str, out_dir: Path | None = None, *, force: bool = False, progress: bool = True,
              **options) -> Path:
    """Build FMU `name` (one of FMU_NAMES) and return the path of the `.fmu` file.

    `options` override DEFAULT_OPTIONS (e.g. `n_contacts=64` for the track). With `out_dir`
    the FMU is written there; otherwise into the cache, keyed by the source hash. A build that
    runs (not cached) says so on stderr with its time unless `progress` is false: a cold build
    takes tens of seconds per FMU. A folder that cannot be written is an FMUError naming it.
    """
    src = FMUSource.of(name)
    opts = {**DEFAULT_OPTIONS[name], **options}
    key = src.digest(opts)
    # absolute: the pythonfmu subprocess runs in the build folder, a relative path would nest
    target_dir = Path(out_dir).resolve() if out_dir else default_cache_dir().resolve() / "fmus" / name / key
    stamp = target_dir / f".{name}.key"
    existing = list(target_dir.glob("*.fmu")) if target_dir.is_dir() else []
    if not force and stamp.is_file() and stamp.read_text() == key and len(existing) == 1:
        return existing[0]
    if progress:
        print(f"cosim: building the {name} FMU into {target_dir} ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    try:
        final = _build(name, src, opts, key, target_dir, existing)
    except OSError as e:
        if e.errno not in _NOT_WRITABLE:
            raise
        clash = ": a file is in the way" if e.errno in (errno.EEXIST, errno.ENOTDIR) else ""
        raise FMUError(f"cannot write the {name} FMU into {target_dir}: {e.strerror or e}{clash} "
                       f"(choose a writable folder: `cosim build -o DIR`, or set COSIM_CACHE)") from None
    if progress:
        print(f"cosim: built the {name} FMU in {time.perf_counter() - t0:.0f} s", file=sys.stderr,
              flush=True)
    return final


def _build(name: str, src: FMUSource, opts: dict, key: str, target_dir: Path, existing: list[Path]) -> Path:
    """The build proper: pythonfmu in a subprocess, post-processing, the cache stamp."""
    target_dir.mkdir(parents=True, exist_ok=True)
    tmp = target_dir / f".build-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    # Options travel as a resources file, read by each instance (see tti_build_options.py), not
    # as pythonfmu newargs baked into the facade's source: that would break when two builds
    # with other options are loaded in one process (same module name, first one wins).
    options_file = tmp / "tti_build_options.json"
    options_file.write_text(json.dumps(opts))
    args = {"script": str(src.script), "dest": str(tmp / "out"),
            "files": [str(p) for p in src.project_files] + [str(options_file)]}
    # the facade imports its physics and the shared modules by name, as inside the FMU
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(src.script.parent), str(sources_root() / "common"),
                                         env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.run([sys.executable, "-c", _BUILD_SNIPPET, json.dumps(args)],
                          capture_output=True, text=True, cwd=tmp, env=env)
    built = list((tmp / "out").glob("*.fmu"))
    if proc.returncode != 0 or len(built) != 1:
        shutil.rmtree(tmp, ignore_errors=True)
        raise FMUError(f"building the {name} FMU failed:\n{proc.stderr.strip() or proc.stdout.strip()}")
    from .interface import ROLES
    from .modeldescription import postprocess

    postprocess(built[0], role=name if name in ROLES else None)  # the contact FMU has no contract
    final = target_dir / built[0].name
    for old in existing:
        old.unlink()
    built[0].replace(final)
    shutil.rmtree(tmp, ignore_errors=True)
    (target_dir / f".{name}.key").write_text(key)
    return final

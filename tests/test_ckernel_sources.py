"""The C kernels' `.c` files: read beside their bindings, carried by the FMUs and the wheel,
hashed into the FMU cache key, and compiled from the copies inside a built FMU."""
from __future__ import annotations

import fnmatch
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

from cosim.build import FMUSource
import pytest

ROOT = Path(__file__).resolve().parents[1]

KERNEL_SOURCES = {  # .c file (under fmus/) -> the FMUs that carry it
    "track/tti_track/kernels.c": ("track", "track3d"),
    "track/tti_track/lateral_kernels.c": ("track", "track3d"),
    "track/tti_track/pair_kernels.c": ("track", "track3d"),
    "vehicle/tti_vehicle_kernels.c": ("vehicle", "vehicle3d"),
}


def test_every_kernel_module_has_its_c_file():
    found = {str(p.relative_to(ROOT / "fmus")) for p in (ROOT / "fmus").rglob("*.c")}
    assert found == set(KERNEL_SOURCES)
    assert (ROOT / "src" / "cosim" / "contact3d_kernel.c").is_file()


def test_c_files_are_fmu_sources_and_change_the_key(tmp_path, monkeypatch):
    import cosim.build as build

    for rel, fmus in KERNEL_SOURCES.items():
        for name in fmus:
            files = {str(p.relative_to(build.sources_root())) for p in FMUSource.of(name).source_files()}
            assert rel in files, (name, rel)
    copy = tmp_path / "fmus"
    shutil.copytree(build.sources_root(), copy)
    monkeypatch.setattr(build, "sources_root", lambda: copy)
    before = {n: FMUSource.of(n).digest({}) for n in ("track", "vehicle")}
    for rel in ("track/tti_track/lateral_kernels.c", "vehicle/tti_vehicle_kernels.c"):
        c = copy / rel
        c.write_text(c.read_text() + "\n/* changed */\n")
    assert all(FMUSource.of(n).digest({}) != before[n] for n in before)


def test_wheel_package_data_matches_the_c_files():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    for rel in KERNEL_SOURCES:
        assert any(fnmatch.fnmatch(rel, pat) and pat.count("/") == rel.count("/")
                   for pat in data["cosim_fmu_sources"]), rel
    assert any(fnmatch.fnmatch("contact3d_kernel.c", pat) for pat in data["cosim"])


@pytest.mark.slow
def test_track_fmu_carries_and_compiles_its_kernels(track_fmu, tmp_path):
    with zipfile.ZipFile(track_fmu) as z:
        z.extractall(tmp_path)
    res = tmp_path / "resources"
    for rel in ("tti_track/kernels.c", "tti_track/lateral_kernels.c", "tti_track/pair_kernels.c"):
        assert (res / rel).read_bytes() == (ROOT / "fmus" / "track" / rel).read_bytes(), rel
    # the FMU's own copies compile (a fresh kernel cache, so nothing is reused from outside)
    code = ("import sys; sys.path[:0] = [sys.argv[1]]\n"
            "from tti_track import kernels, lateral_kernels, pair_kernels\n"
            "assert kernels.__file__.startswith(sys.argv[1])\n"
            "print(all(m.LIB is not None for m in (kernels, lateral_kernels, pair_kernels)))")
    env = {k: v for k, v in os.environ.items() if k not in ("TTI_KERNELS", "PYTHONPATH")}
    env["COSIM_CACHE"] = str(tmp_path / "cache")
    proc = subprocess.run([sys.executable, "-c", code, str(res)], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    if shutil.which("cc") or shutil.which("gcc"):
        assert proc.stdout.strip() == "True", proc.stderr
        assert len(list((tmp_path / "cache" / "kernels").glob("*.so"))) == 3

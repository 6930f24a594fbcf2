"""Opening FMUs: refused with a clear message when unsafe or unusable; extracted once."""
from __future__ import annotations

import stat
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from cosim.errors import FMUError
from cosim.fmufile import inspect_fmu, open_fmu

sys.path.insert(0, str(Path(__file__).parent / "fixtures"))
from interop_helpers import build_fixture_fmu, edit_model_description  # noqa: E402


@pytest.fixture(scope="module")
def good_fmu(tmp_path_factory) -> Path:
    return build_fixture_fmu(tmp_path_factory.mktemp("good"), role="track")


def _everything_under(path: Path) -> set[Path]:
    return set(path.rglob("*")) if path.exists() else set()


def test_open_extracts_into_the_cache_and_reuses_it(good_fmu, tmp_path):
    cache = tmp_path / "cache"
    first = open_fmu(good_fmu, cache)
    assert first.unzipdir.parent == cache
    assert first.model_identifier == "FixtureSlave"
    assert (first.unzipdir / "modelDescription.xml").is_file()
    assert (first.unzipdir / "binaries" / "linux64" / "FixtureSlave.so").is_file()
    assert first.model_description.coSimulation.modelIdentifier == "FixtureSlave"
    marker = first.unzipdir / "modelDescription.xml"
    mtime = marker.stat().st_mtime_ns
    second = open_fmu(good_fmu, cache)
    assert second.unzipdir == first.unzipdir
    assert marker.stat().st_mtime_ns == mtime  # not extracted again
    assert [p.name for p in cache.iterdir()] == [first.unzipdir.name]  # no temporary left


def test_a_different_file_gets_its_own_directory(good_fmu, tmp_path):
    other = edit_model_description(good_fmu, tmp_path / "other.fmu",
                                   lambda root: root.set("description", "changed"))
    cache = tmp_path / "cache"
    assert open_fmu(good_fmu, cache).unzipdir != open_fmu(other, cache).unzipdir


def test_interrupted_extraction_is_redone(good_fmu, tmp_path):
    cache = tmp_path / "cache"
    fmu = open_fmu(good_fmu, cache)
    (fmu.unzipdir / ".complete").unlink()  # as if the process died mid-extraction
    (fmu.unzipdir / "modelDescription.xml").unlink()
    again = open_fmu(good_fmu, cache)
    assert (again.unzipdir / "modelDescription.xml").is_file()


def test_not_a_zip(tmp_path):
    bad = tmp_path / "notes.fmu"
    bad.write_text("this is not an FMU")
    with pytest.raises(FMUError, match=r"notes\.fmu: not an FMU \(not a zip archive\)"):
        open_fmu(bad, tmp_path / "cache")


def _zip_with(path: Path, good_fmu: Path, extra: zipfile.ZipInfo, payload: bytes = b"x") -> Path:
    """A copy of good_fmu plus one hostile member."""
    with zipfile.ZipFile(good_fmu) as zin, zipfile.ZipFile(path, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, zin.read(info))
        zout.writestr(extra, payload)
    return path


@pytest.mark.parametrize("member, reason", [
    ("../escaped.txt", "contains '..'"),
    ("resources/../../escaped.txt", "contains '..'"),
    ("/tmp/escaped-absolute.txt", "is an absolute path"),
    ("..\\escaped.txt", "contains a backslash"),
])
def test_path_traversal_is_refused_before_anything_is_extracted(good_fmu, tmp_path, member, reason):
    evil = _zip_with(tmp_path / "evil.fmu", good_fmu, zipfile.ZipInfo(member))
    cache = tmp_path / "deep" / "cache"
    before = _everything_under(tmp_path)
    with pytest.raises(FMUError) as err:
        open_fmu(evil, cache)
    assert "evil.fmu" in str(err.value) and reason in str(err.value)
    assert _everything_under(tmp_path) == before  # nothing written anywhere
    assert not Path("/tmp/escaped-absolute.txt").exists()


def test_symlink_member_is_refused(good_fmu, tmp_path):
    link = zipfile.ZipInfo("resources/link")
    link.external_attr = (stat.S_IFLNK | 0o777) << 16
    evil = _zip_with(tmp_path / "link.fmu", good_fmu, link, b"/etc/passwd")
    with pytest.raises(FMUError, match="'resources/link' is a symbolic link"):
        open_fmu(evil, tmp_path / "cache")
    assert not (tmp_path / "cache").exists()


def test_no_co_simulation_interface(good_fmu, tmp_path):
    def model_exchange_only(root):
        cs = root.find("CoSimulation")
        index = list(root).index(cs)
        root.remove(cs)
        root.insert(index, ET.Element("ModelExchange", modelIdentifier="FixtureSlave"))

    me = edit_model_description(good_fmu, tmp_path / "me.fmu", model_exchange_only)
    with pytest.raises(FMUError, match=r"me\.fmu: no co-simulation interface"):
        open_fmu(me, tmp_path / "cache")


def test_no_binary_for_this_platform(good_fmu, tmp_path):
    win_only = tmp_path / "win.fmu"
    with zipfile.ZipFile(good_fmu) as zin, zipfile.ZipFile(win_only, "w") as zout:
        for info in zin.infolist():
            if not info.filename.startswith("binaries/linux64/"):
                zout.writestr(info, zin.read(info))
    with pytest.raises(FMUError, match=r"no binary for this platform .*platforms in the FMU: win64"):
        open_fmu(win_only, tmp_path / "cache")


def test_invalid_model_description(good_fmu, tmp_path):
    bad = edit_model_description(good_fmu, tmp_path / "bad.fmu", lambda root: root.attrib.pop("guid"))
    with pytest.raises(FMUError, match=r"bad\.fmu: invalid model description: .*guid"):
        open_fmu(bad, tmp_path / "cache")


def test_missing_model_description(tmp_path):
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("resources/readme.txt", "no model description")
    with pytest.raises(FMUError, match="no modelDescription.xml"):
        inspect_fmu(empty)


def test_missing_file(tmp_path):
    with pytest.raises(FMUError, match="no such file"):
        open_fmu(tmp_path / "absent.fmu", tmp_path / "cache")


def test_loaded_pythonfmu_binaries_are_released_before_exit(good_fmu, tmp_path):
    """The work-around for pythonfmu's use-after-free at exit finds the loaded binary."""
    script = f"""
from fmpy.fmi2 import FMU2Slave
from cosim.fmufile import open_fmu, release_pythonfmu_globals
f = open_fmu({str(good_fmu)!r}, {str(tmp_path / "cache")!r})
s = FMU2Slave(guid=f.model_description.guid, unzipDirectory=str(f.unzipdir),
              modelIdentifier=f.model_identifier, instanceName="a")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
s.doStep(0.0, 1e-4)
print(release_pythonfmu_globals())  # safe with a live instance: it holds its own reference
s.doStep(1e-4, 1e-4)
s.terminate()
s.freeInstance()
s.freeLibrary()
print(release_pythonfmu_globals())
"""
    # own process: it loads a pythonfmu FMU, and exits (the atexit hook runs a third time)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["1", "1"]  # one pythonfmu binary mapped, found both times


def _with_member(src: Path, dst: Path, name: str, data: bytes, count: int = 1) -> Path:
    """A copy of the FMU `src` with extra member(s) `name` (deflated)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            zout.writestr(info, zin.read(info))
        for k in range(count):
            zout.writestr(name if count == 1 else f"{name}{k}", data)
    return dst


def test_zip_bomb_is_refused_from_the_central_directory(good_fmu, tmp_path):
    """A member declaring 64 MiB of zeros (64 kB on disk) is refused unread, by validate too."""
    from cosim.limits import SizeLimits

    bomb = _with_member(good_fmu, tmp_path / "bomb.fmu", "resources/zeros.bin", bytes(64 << 20))
    assert bomb.stat().st_size < 1 << 20
    cache = tmp_path / "cache"
    with pytest.raises(FMUError, match=r"refused before extraction: member 'resources/zeros.bin' "
                                       r"expands \d+ to 67108864 bytes \(ratio \d+, at most "
                                       r"limits.fmu_ratio = 200\): a zip bomb\?"):
        open_fmu(bomb, cache)
    assert _everything_under(cache) == set()  # nothing was extracted
    small = SizeLimits.from_table({**SizeLimits.from_table().__dict__, "fmu_bytes": 1 << 20,
                                   "fmu_ratio": 1e9})
    with pytest.raises(FMUError, match=r"67\d+ bytes uncompressed, at most limits.fmu_bytes = 1048576"):
        inspect_fmu(bomb, limits=small)


def test_too_many_members_are_refused(good_fmu, tmp_path):
    many = _with_member(good_fmu, tmp_path / "many.fmu", "resources/f", b"x", count=10_001)
    with pytest.raises(FMUError, match=r"\d+ members, at most limits.fmu_members = 10000"):
        inspect_fmu(many)


def test_corrupt_member_is_an_error_not_a_traceback(good_fmu, tmp_path):
    """A CRC mismatch in the binary (the central directory intact) shows up at extraction."""
    data = bytearray(good_fmu.read_bytes())
    with zipfile.ZipFile(good_fmu) as zf:
        info = zf.getinfo("binaries/linux64/FixtureSlave.so")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 100
    data[start:start + 64] = bytes(64)  # damage the compressed data of the binary
    bad = tmp_path / "crc.fmu"
    bad.write_bytes(bytes(data))
    with pytest.raises(FMUError, match="cannot be extracted"):
        open_fmu(bad, tmp_path / "cache")


def test_release_finds_a_binary_whose_extraction_was_deleted(good_fmu):
    """fmpy's simulate_fmu extracts into a temporary directory and deletes it afterwards; the
    binary stays mapped as "<path> (deleted)" and must still be released (the exit-time
    use-after-free aborted the docs' fmpy example in about 1 run in 12 without it)."""
    script = f"""
from fmpy import simulate_fmu
from cosim.fmufile import release_pythonfmu_globals
simulate_fmu({str(good_fmu)!r}, stop_time=2e-4, step_size=1e-4)
print(open("/proc/self/maps").read().count("(deleted)") > 0, release_pythonfmu_globals())
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[-2:] == ["True", "1"]  # deleted on disk, found and released

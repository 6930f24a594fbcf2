"""`cosim build`: cached builds keyed by sources, options and tools; rebuild when they change."""
from __future__ import annotations

import errno
import re

import pytest

from cosim.build import FMUSource, build_fmu
from cosim.cli import main
from cosim.errors import FMUError


def test_cached_build_is_reused(track_fmu):
    again = build_fmu("track")
    assert again == track_fmu
    assert again.stat().st_mtime_ns == track_fmu.stat().st_mtime_ns  # not rebuilt


def test_key_changes_with_sources_and_options(tmp_path, monkeypatch):
    import shutil

    import cosim.build as build

    src = FMUSource.of("track")
    assert src.digest({"n_contacts": 32}) != src.digest({"n_contacts": 64})
    assert src.digest({}) == FMUSource.of("track").digest({})  # deterministic
    # a copy of the sources with one physics line changed gets another key
    copy = tmp_path / "fmus"
    shutil.copytree(build.sources_root(), copy)
    monkeypatch.setattr(build, "sources_root", lambda: copy)
    assert FMUSource.of("track").digest({}) == src.digest({})
    fe = copy / "track" / "tti_track" / "model.py"  # a module of the track package
    fe.write_text(fe.read_text() + "\n# changed\n")
    assert FMUSource.of("track").digest({}) != src.digest({})


@pytest.mark.slow
def test_cli_build_into_directory(tmp_path, capsys):
    assert main(["build", "vehicle", "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "vehicle:" in out
    fmu = tmp_path / "vehicle" / "TtiVehicle.fmu"
    assert fmu.is_file()
    # built FMUs are post-processed: fmpy validate reports nothing
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmu)) == []


@pytest.mark.slow
def test_two_slot_counts_in_one_process(track_fmu):
    """Build options live in the FMU's resources: a 40-slot build loaded after the default
    32-slot one (same facade module name, imported once) still has 40 working slots."""
    from cosim.fmufile import open_fmu
    from cosim.slave import Slave

    wide = build_fmu("track", n_contacts=40)
    assert wide != track_fmu
    results = {}
    for path, n in ((track_fmu, 32), (wide, 40)):
        with Slave(open_fmu(path), f"track{n}") as s:
            assert s.has(f"contact[{n}].x") and not s.has(f"contact[{n + 1}].x")
            s.setup(0.0)
            s.enter_initialization()
            s.set_values({f"contact[{n}].x": 50.0, f"contact[{n}].F": 7e4})
            s.exit_initialization()
            results[n] = s.get_real([f"contact[{n}].z"])[0]
    # the same load on the same track in the last slot of either build: same static deflection
    assert results[40] == results[32] > 0


def test_cli_build_into_a_relative_directory(tmp_path, monkeypatch, capsys):
    """`cosim build NAME -o RELATIVE`: the pythonfmu subprocess runs in the build folder, so a
    relative folder once resolved inside it (FileNotFoundError on tti_build_options.json)."""
    monkeypatch.chdir(tmp_path)
    assert main(["build", "contact", "-o", "fmus_out"]) == 0
    captured = capsys.readouterr()
    fmu = tmp_path / "fmus_out" / "contact" / "TtiContact.fmu"
    assert fmu.is_file() and f"contact: {fmu}" in captured.out
    # the build announces itself and its time on stderr (a cold track build takes ~20 s)
    assert "building the contact FMU" in captured.err
    assert re.search(r"built the contact FMU in \d+ s", captured.err)
    assert main(["build", "contact", "-o", "fmus_out"]) == 0  # up to date: silent
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("error", [OSError(errno.EROFS, "Read-only file system"),
                                   PermissionError(errno.EACCES, "Permission denied")])
def test_build_into_a_folder_that_cannot_be_written_is_a_clean_error(tmp_path, monkeypatch, capsys,
                                                                     error):
    """Tests run as root: a read-only file system is simulated by mkdir raising its OSError."""
    import pathlib

    def refuse(self, *args, **kwargs):
        raise error

    monkeypatch.setattr(pathlib.Path, "mkdir", refuse)
    target = tmp_path / "ro"
    assert main(["build", "contact", "-o", str(target), "--force"]) == 2
    err = capsys.readouterr().err
    assert f"cannot write the contact FMU into {target / 'contact'}" in err
    assert error.strerror in err and "Traceback" not in err
    with pytest.raises(FMUError, match="choose a writable folder"):
        build_fmu("contact", target, force=True, progress=False)


def test_build_into_a_file_is_a_clean_error(tmp_path, capsys):
    """`cosim build -o afile` raised NotADirectoryError (a traceback)."""
    target = tmp_path / "afile"
    target.write_text("mine\n")
    assert main(["build", "contact", "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert (f"cannot write the contact FMU into {target / 'contact'}: Not a directory: a file is "
            "in the way") in err and "Traceback" not in err
    assert target.read_text() == "mine\n"

"""The command line's first contact: `cosim` alone, `--version`, help texts for every option."""
from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

import cosim
from cosim.cli import main, make_parser


def test_cosim_alone_prints_the_help_and_exits_0(capsys):
    """`cosim` without a command is a request for help, as `cosim --help`: exit status 0."""
    assert main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: cosim")
    for command in ("run", "validate", "build", "sweep", "check", "export"):
        assert f"\n    {command} " in out


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"cosim {cosim.__version__}"


def test_the_installed_entry_point_alone_is_not_an_error():
    proc = subprocess.run([sys.executable, "-m", "cosim.cli"], capture_output=True, text=True)
    assert proc.returncode == 0 and "usage: cosim" in proc.stdout and proc.stderr == ""


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    raise AssertionError("no sub-commands")


def test_every_command_and_option_has_a_help_text():
    sub = _subparsers(make_parser())
    helps = {a.dest: a.help for a in sub._choices_actions}
    for name, parser in sub.choices.items():
        assert helps.get(name), f"{name}: no help in the command list"
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help and len(action.help) > 10, (name, action.dest)


def test_help_names_units_and_defaults(capsys):
    for argv, words in ((["run", "--help"], ("default", "SI units", "(s)")),
                        (["export", "osp", "--help"], ("[s]", "default", "stable")),
                        (["build", "--help"], ("default: all five", "relative"))):
        with pytest.raises(SystemExit):
            main(argv)
        out = capsys.readouterr().out
        for w in words:
            assert w in out, (argv, w)


def test_a_run_error_does_not_hide_the_files_that_were_not_written(monkeypatch, tmp_path, capsys):
    """A checkpoint that fails on a full disk stops the run; the results written then also fail:
    both are said (the files lost were only in summary.json, behind 'the results were written')."""
    from types import SimpleNamespace

    from cosim import master
    from cosim.errors import RunStopped

    summary = {"steps": 100, "end_time_s": 0.01, "wall_time_s": 0.2, "real_time_factor": 0.05,
               "scheme": {"scheme": "exact", "iterations_mean": 1.0}, "max_force_N": None,
               "write_errors": {"timeseries.h5": "not written: 32768 bytes free on the disk",
                                "plots": "No space left on device"}}
    error = RunStopped("could not write the checkpoint after step 100 (No space left on device)",
                       reason="write-failed")
    scenario = type("S", (dict,), {"source": "<test>"})(output={"directory": str(tmp_path)})
    plan = SimpleNamespace(warnings=[], scenario=scenario)
    monkeypatch.setattr(master, "prepare", lambda *a, **k: plan)
    monkeypatch.setattr(master, "run_scenario", lambda *a, **k: master.Outcome(
        None, summary, [tmp_path / "summary.json"], error))
    assert main(["run", "-q", "-o", str(tmp_path)]) == 3
    err = capsys.readouterr().err
    assert "cosim: error: could not write the checkpoint after step 100" in err
    assert ("cosim: error: writing the results failed: timeseries.h5: not written: 32768 bytes "
            "free on the disk; plots: No space left on device") in err
    assert "the other results up to that point were written" in err

"""`cosim compare` on a simulated run: against itself (no difference), a shifted copy (the shift
found), a scaled copy (the difference as expected), by position, and a spectrum."""
from __future__ import annotations

import json

import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.compare import CompareError, compare, load_simulated

CASE = {"simulation": {"distance": 12.0}, "train": {"x_start": 40.0, "speed": 60.0},
        "track": {"length": 70.0, "monitors": [46.0]},
        "irregularity": {"random": [{"spectrum": "german-high", "wavelength": [1.0, 30.0], "seed": 2}],
                         "dip": [{"position": 46.0, "length": 0.5, "depth": 2e-4}]},
        "output": {"plots": False, "bands": [[0.0, 200.0], [200.0, 2000.0]]}}
CH = "monitor[1].rail.a"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cosim.run(CASE, out_dir=out, progress=False)
    return out


def _write(path, a, b, header="time [s], value"):
    np.savetxt(path, np.column_stack([a, b]), delimiter=",", header=header, comments="", fmt="%.17g")
    return path


@pytest.mark.slow
def test_a_run_compared_with_itself_differs_by_nothing(run_dir, tmp_path):
    sim = load_simulated(run_dir, CH)
    meas = _write(tmp_path / "m.csv", sim["time"], sim["value"])
    r = compare(run_dir, meas, CH, bands=[[0.0, 200.0], [200.0, 2000.0]])
    assert r["shift_s"] == pytest.approx(0.0, abs=1e-12)  # round-off of the time grid
    for row in r["statistics"]:
        for v in row["difference"].values():
            assert v == pytest.approx(0.0, abs=1e-9 * row["simulated"]["max_abs"])
    assert all(abs(t["difference_dB"]) < 1e-9 for t in r["third_octave"])
    assert (tmp_path / "m.csv").exists() and r["plot"].endswith("compare_monitor1_rail_a_time.png")
    # the run's own band table (summary.json) is what compare finds for the simulated side
    summary = json.loads((run_dir / "summary.json").read_text())
    own = summary["monitors"]["monitor[1]"]["rail.a"]
    assert own["bands"][1]["rms"] == pytest.approx(r["statistics"][2]["simulated"]["rms"], rel=1e-9)


def test_a_shifted_copy_is_found_and_realigned(run_dir, tmp_path):
    sim = load_simulated(run_dir, CH)
    delay = 0.0137  # s, not a multiple of dt = 1e-4 s: the shift is found to the nearest step
    meas = _write(tmp_path / "m.csv", sim["time"] + delay, sim["value"])
    r = compare(run_dir, meas, CH, bands=[[200.0, 2000.0]])
    assert r["shift_s"] == pytest.approx(-delay, abs=0.51e-4)
    raw = r["statistics"][0]
    # realigned to within half a step: the records agree to the interpolation error of
    # a signal moved by < dt/2 (a few % of the broadband acceleration's RMS)
    assert raw["difference"]["rms"] == pytest.approx(0.0, abs=0.05 * raw["simulated"]["rms"])
    fixed = compare(run_dir, meas, CH, shift=-delay)
    assert fixed["statistics"][0]["difference"]["max_abs"] == pytest.approx(0.0, abs=1e-9)


def test_a_scaled_copy_differs_by_the_factor(run_dir, tmp_path):
    sim = load_simulated(run_dir, CH)
    meas = _write(tmp_path / "m.csv", sim["time"], 3.0 * sim["value"])
    r = compare(run_dir, meas, CH, bands=[[200.0, 2000.0]], quantile=0.9)
    for row in r["statistics"]:  # linear statistics: measured - simulated = 2 x simulated
        for k, v in row["difference"].items():
            assert v == pytest.approx(2.0 * row["simulated"][k], rel=1e-6)
    for t in r["third_octave"]:  # 20 log10(3) dB in every band
        assert t["difference_dB"] == pytest.approx(20 * np.log10(3.0), abs=1e-6)


def test_aligned_by_position(run_dir, tmp_path):
    sim = load_simulated(run_dir, CH)
    assert sim["monitor_x"] == 46.0
    past = sim["x_lead"] - 46.0
    meas = _write(tmp_path / "m.csv", past, sim["value"], header="position [m], value")
    r = compare(run_dir, meas, CH, align="position")
    assert r["shift_s"] is None
    raw = r["statistics"][0]
    assert raw["difference"]["rms"] == pytest.approx(0.0, abs=1e-6 * raw["simulated"]["rms"])


def test_a_measured_spectrum(run_dir, tmp_path):
    summary = json.loads((run_dir / "summary.json").read_text())
    t = summary["monitors"]["monitor[1]"]["rail.a"]["third_octave"]
    meas = _write(tmp_path / "s.csv", t["centre_Hz"], np.array(t["level_dB"]) + 6.0,
                  header="centre [Hz], level [dB re 1e-6 m/s2]")
    r = compare(run_dir, meas, CH)
    assert r["kind"] == "spectrum" and len(r["third_octave"]) == len(t["centre_Hz"])
    assert all(x["difference_dB"] == pytest.approx(6.0, abs=1e-6) for x in r["third_octave"])


def test_cli_prints_the_statistics_side_by_side(run_dir, tmp_path, capsys):
    sim = load_simulated(run_dir, CH)
    meas = _write(tmp_path / "m.csv", sim["time"], sim["value"])
    assert main(["compare", str(run_dir), str(meas), "--channel", CH, "--band", "0.5", "200"]) == 0
    out = capsys.readouterr().out
    assert "0.5-200" in out and "difference" in out and "plot:" in out
    assert main(["compare", str(run_dir), str(meas), "--channel", "monitor[9].rail.a"]) == 2
    assert "not in" in capsys.readouterr().err


def test_bad_inputs_are_named(run_dir, tmp_path):
    bad = tmp_path / "b.csv"
    bad.write_text("time, value\n0.1, 1\n0.05, 2\n")
    with pytest.raises(CompareError, match="must increase strictly"):
        compare(run_dir, bad, CH)
    with pytest.raises(CompareError, match="--shift 'soon'"):
        compare(run_dir, bad, CH, shift="soon")
    with pytest.raises(CompareError, match="--band 5 1"):
        compare(run_dir, bad, CH, bands=[[5.0, 1.0]])


def test_a_slower_measured_record_is_compared_in_the_common_band(run_dir, tmp_path):
    """A field record sampled 4x slower (every 4e-4 s: Nyquist 1250 Hz) than the run. A band
    beyond that Nyquist ends there for both records (like with like: the same 200-1250 Hz
    band is filtered from the simulated and the measured record); one starting above it is
    refused naming the band, the record and its Nyquist frequency."""
    from scipy.signal import decimate

    sim = load_simulated(run_dir, CH)
    slow = decimate(sim["value"], 4, ftype="fir", zero_phase=True)  # anti-aliased, as a DAQ does
    meas = _write(tmp_path / "m.csv", sim["time"][::4], slow)
    r = compare(run_dir, meas, CH, bands=[[200.0, 2000.0]], shift=0.0)
    row = r["statistics"][1]
    # the Nyquist frequency of the measured times' median step: 1250 Hz to their round-off
    assert row["band_Hz"] == pytest.approx([200.0, 1250.0], rel=1e-12)
    assert row["requested_Hz"] == [200.0, 2000.0]
    own = compare(run_dir, _write(tmp_path / "s.csv", sim["time"], sim["value"]), CH,
                  bands=[row["band_Hz"]], shift=0.0)["statistics"][1]["simulated"]
    assert row["simulated"] == own  # the simulated side filtered in the same 200-1250 Hz band
    # the FIR anti-alias filter passes 200-1000 Hz unchanged but cuts 1000-1250 Hz: the band
    # RMS of the slow record is within 15 % of the simulated one (measured: a few %)
    assert row["measured"]["rms"] == pytest.approx(row["simulated"]["rms"], rel=0.15)
    with pytest.raises(CompareError, match=r"--band 1500 3000: at or above the Nyquist frequency "
                                           r"1250 Hz of the measured record"):
        compare(run_dir, meas, CH, bands=[[1500.0, 3000.0]], shift=0.0)


def test_a_spectrum_without_a_hz_header_is_named_not_read_as_a_time_history(run_dir, tmp_path):
    """Band centres 50 Hz ... 2 kHz under a header without 'Hz' were read as a 2000 s time
    history and correlated on the run's time grid (a memory failure for a 1e-5 s step); now a
    clear error says how to read it, and --kind spectrum does."""
    summary = json.loads((run_dir / "summary.json").read_text())
    t = summary["monitors"]["monitor[1]"]["rail.a"]["third_octave"]
    meas = _write(tmp_path / "s.csv", t["centre_Hz"], np.array(t["level_dB"]) + 2.0,
                  header="centre, level")
    with pytest.raises(CompareError, match="looks like one-third-octave band centres.*--kind spectrum"):
        compare(run_dir, meas, CH)
    r = compare(run_dir, meas, CH, kind="spectrum")
    assert all(x["difference_dB"] == pytest.approx(2.0, abs=1e-6) for x in r["third_octave"])
    # read as a time history on purpose: refused before the correlation grid is made
    long = _write(tmp_path / "l.csv", [0.0, 1.0e4], [0.0, 1.0])
    with pytest.raises(CompareError, match=r"spans 1e\+04 s.*give --shift SECONDS"):
        compare(run_dir, long, CH)


def test_a_damaged_summary_is_named(tmp_path, run_dir):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run_dir, copy)
    (copy / "summary.json").write_text("{not json")
    with pytest.raises(CompareError, match="summary.json: not a readable summary"):
        load_simulated(copy, CH)
    assert main(["compare", str(copy), str(copy / "summary.json"), "--channel", CH]) == 2

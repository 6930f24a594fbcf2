"""Band statistics and one-third-octave levels against closed forms (cosim.bands)."""
import csv

import numpy as np
import pytest

from cosim.bands import (band_statistics, bandpass, nominal, reference, statistics,
                         third_octave, write_third_octave_csv)
from cosim.indices import summarize
from cosim.scenario import check_tables

DT = 1e-4
T = np.arange(0, 4.0, DT)
SINES = [(2.0, 1.0), (50.0, 3.0), (80.0, 2.0), (1000.0, 5.0)]  # (f [Hz], amplitude)


def multisine(which=None):
    return sum(A * np.sin(2 * np.pi * f * T + 0.3 * i) for i, (f, A) in enumerate(SINES)
               if which is None or f in which)


def test_band_rms_is_the_closed_form_rms_of_the_in_band_sines():
    x = multisine()
    inner = (T > 0.5) & (T < 3.5)  # away from the record ends (filtfilt's padding)
    (band,) = band_statistics(x, DT, [[10.0, 200.0]], 0.99, inner)
    # 50 and 80 Hz lie >= 2.5x inside the edges, 2 and 1000 Hz >= 5x outside: the 8th-order
    # (4 forward + 4 backward) response there is within 0.5 % of 1 and below 1e-4
    assert band["rms"] == pytest.approx(np.sqrt((3.0 ** 2 + 2.0 ** 2) / 2), rel=5e-3)
    pure = multisine({50.0, 80.0})[inner]
    assert band["max_abs"] == pytest.approx(np.max(np.abs(pure)), rel=1e-2)
    assert band["quantile_abs"] == pytest.approx(np.quantile(np.abs(pure), 0.99), rel=1e-2)
    raw = statistics(x[inner], 0.99)
    assert raw["rms"] == pytest.approx(np.sqrt(sum(A ** 2 for _, A in SINES) / 2), rel=1e-3)


def test_low_pass_and_high_pass_ends_of_a_band():
    x = multisine()
    inner = (T > 0.5) & (T < 3.5)
    low = bandpass(x, DT, 0.0, 20.0)[inner]  # the 2 Hz sine alone
    assert np.sqrt(np.mean(low ** 2)) == pytest.approx(1 / np.sqrt(2), rel=5e-3)
    high = bandpass(x, DT, 300.0, 0.5 / DT)[inner]  # the 1000 Hz sine alone
    assert np.sqrt(np.mean(high ** 2)) == pytest.approx(5 / np.sqrt(2), rel=5e-3)
    # zero phase: the filtered sine peaks where the sine does (no delay)
    s = 5 * np.sin(2 * np.pi * 1000 * T + 0.9)
    np.testing.assert_allclose(high, s[inner], atol=0.05 * 5)


@pytest.mark.parametrize("f, A", [(100.0, 2.0), (1000.0, 0.5), (31.622776601683793, 10.0)])
def test_third_octave_level_of_a_sine_at_its_band_centre(f, A):
    x = A * np.sin(2 * np.pi * f * T)
    t = third_octave(x, DT, 1e-6)
    i = int(np.argmin(np.abs(np.array(t["exact_centre_Hz"]) - f)))
    # closed form: all the sine's power A²/2 lies in its band; 0.05 dB: the Hann window's
    # leakage outside the band (its main lobe is 4 bins wide, the band >= 8)
    assert t["level_dB"][i] == pytest.approx(20 * np.log10(A / np.sqrt(2) / 1e-6), abs=0.05)
    assert t["level_dB"][i + 2] < t["level_dB"][i] - 40  # two bands off: nothing


def test_band_centres_and_references():
    assert [nominal(k) for k in (0, 5, 8, 10, 25, 31, -3)] == [1.0, 3.15, 6.3, 10.0, 315.0, 1250.0, 0.5]
    assert reference("rail.a") == (1e-6, "m/s2") and reference("slab.z") == (1e-12, "m")
    assert reference("fastener.F") == (1e-6, "N") and reference("stress.xx") is None
    t = third_octave(np.sin(T), DT, 1e-6)
    df = 1 / (T.size * DT)
    lo = np.array(t["exact_centre_Hz"]) / 10 ** 0.05
    hi = np.array(t["exact_centre_Hz"]) * 10 ** 0.05
    assert np.all(hi - lo >= 8 * df) and hi[-1] <= 0.5 / DT  # each band holds >= 8 bins


def test_summary_monitor_entries_gain_bands_and_third_octave(tmp_path):
    names = ["car1.wheel[1].F", "car1.wheel[1].x", "monitor[1].rail.a", "monitor[1].stress.xx"]
    rows = np.column_stack([np.full(T.size, 7e4), 97 * T, multisine(), multisine()])
    mask = T > 0.5
    s = summarize(names, T, rows, {"car1.wheel[1]": 7e4}, mask, 20.0,
                  bands=[[10.0, 200.0], [500.0, 2000.0]], quantile=0.95)
    a = s["monitors"]["monitor[1]"]["rail.a"]
    assert a["quantile"] == 0.95 and [b["band_Hz"] for b in a["bands"]] == [[10.0, 200.0], [500.0, 2000.0]]
    assert a["bands"][1]["rms"] == pytest.approx(5 / np.sqrt(2), rel=5e-3)  # the 1000 Hz sine
    assert a["third_octave"]["unit"] == "dB re 1e-06 m/s2"
    assert "third_octave" not in s["monitors"]["monitor[1]"]["stress.xx"]  # no ISO 1683 reference
    path = write_third_octave_csv(tmp_path / "third_octave.csv", s)
    with open(path) as f:
        table = list(csv.reader(f))
    assert table[0] == ["centre [Hz]", "monitor[1].rail.a [dB re 1e-06 m/s2]"]
    row = next(r for r in table if r[0] == "1000")
    assert float(row[1]) == pytest.approx(20 * np.log10(5 / np.sqrt(2) / 1e-6), abs=0.1)


def test_bad_output_keys_are_named():
    _, problems = check_tables({"simulation": {"dt": 1e-4}, "output": {
        "bands": [[10.0, 8000.0], [5.0, 1.0]], "quantile": 1.5}})
    text = "\n".join(problems)
    assert "output.bands[1] = [5.0, 1.0]: must be [min, max] with min < max" in text
    assert "output.quantile = 1.5: must be in [0.5, 0.9999]" in text
    _, problems = check_tables({"simulation": {"dt": 1e-4}, "output": {"bands": [[10.0, 8000.0]]}})
    assert problems == ["output.bands[0] = [10.0, 8000.0]: must lie within [0, Nyquist frequency "
                        "of the record 1/(2 dt record_every) = 5000 Hz]"]
    # the bands are evaluated on the recorded samples: every 4th step halves the limit twice
    _, problems = check_tables({"simulation": {"dt": 1e-4, "record_every": 4},
                                "output": {"bands": [[10.0, 2000.0]]}})
    assert problems == ["output.bands[0] = [10.0, 2000.0]: must lie within [0, Nyquist frequency "
                        "of the record 1/(2 dt record_every) = 1250 Hz]"]


def test_line_loads_have_a_per_metre_reference():
    """slab.F, base.F and subgrade.F are forces per metre of track [N/m]: their levels are in
    dB re 1 µN/m, not 'dB re 1 µN' (ISO 1683 has no line-load reference); fastener.F stays N."""
    for q in ("base.F", "subgrade.F", "slab.F", "monitor[2].base.F", "monitor[1].left.subgrade.F"):
        assert reference(q) == (1e-6, "N/m"), q
    assert reference("monitor[1].fastener.F") == (1e-6, "N") and reference("girder.F") == (1e-6, "N")
    names = ["car1.wheel[1].F", "car1.wheel[1].x", "monitor[1].subgrade.F"]
    rows = np.column_stack([np.full(T.size, 7e4), 97 * T, multisine()])
    s = summarize(names, T, rows, {"car1.wheel[1]": 7e4}, T > 0.5, 20.0, bands=[], quantile=0.99)
    assert s["monitors"]["monitor[1]"]["subgrade.F"]["third_octave"]["unit"] == "dB re 1e-06 N/m"


def test_bands_a_record_cannot_hold():
    """A band starting at or above the record's Nyquist frequency is refused by name (scipy's
    butter raised a bare ValueError); in the summary it is noted, not a crash (record_every
    lowers the recorded Nyquist below the one the scenario check uses). A lower edge below
    1/T of the evaluated record is computed and noted. A record shorter than the filter's
    default padding is filtered with less padding (a run that stopped after a few steps)."""
    from cosim.bands import BandError, channel_tables

    with pytest.raises(BandError, match=r"band \[6000, 8000\] Hz: its low edge is at or above the "
                                        r"Nyquist frequency 5000 Hz"):
        bandpass(multisine(), DT, 6000.0, 8000.0)
    with pytest.raises(BandError, match="must be 0 <= low < high"):
        bandpass(multisine(), DT, 300.0, 200.0)
    mask = T > 0.5  # 3.5 s evaluated: 1/T = 0.286 Hz
    out = channel_tables(multisine(), DT, mask, "rail.a", [[0.1, 200.0], [6000.0, 8000.0],
                                                           [10.0, 200.0], [500.0, 8000.0]], 0.99)
    low, above, fine, high_pass = out["bands"]
    assert "a high-pass at 500 Hz" in high_pass["note"]
    assert high_pass["rms"] == pytest.approx(5 / np.sqrt(2), rel=5e-3)  # the 1000 Hz sine
    assert "below 1/T = 0.286 Hz" in low["note"] and low["rms"] > 0
    assert above["rms"] is None and "Nyquist frequency 5000 Hz" in above["note"]
    assert "note" not in fine
    short = bandpass(np.sin(2 * np.pi * 50 * T[:20]), DT, 10.0, 200.0)  # 20 samples < padding 27
    assert short.shape == (20,) and np.all(np.isfinite(short))

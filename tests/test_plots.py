"""The plots of a run: every figure an engineer reads is written (content is checked by eye;
the numbers behind them are tested in test_indices / test_irregularity_psd)."""
from __future__ import annotations

import cosim
import pytest

CASE = {"simulation": {"distance": 1.0}, "train": {"x_start": 40.0, "speed": 60.0},
        "track": {"length": 70.0, "monitors": [41.0]},
        "irregularity": {"random": [{"spectrum": "german-low", "wavelength": [1.0, 30.0], "seed": 2}]}}


@pytest.mark.slow
def test_a_run_writes_every_plot(tmp_path):
    r = cosim.run(CASE, out_dir=tmp_path, progress=False)
    names = {p.name for p in r.files if p.suffix == ".png"}
    assert names == {"wheel_forces.png", "displacements.png", "carbody.png", "carbody_spectrum.png",
                     "monitors.png", "irregularity.png", "irregularity_psd.png",
                     *(f"third_octave_{q}.png" for q in ("rail_z", "rail_v", "rail_a", "slab_z",
                                                          "slab_a", "fastener_F"))}
    assert all((tmp_path / "plots" / n).stat().st_size > 10_000 for n in names)


@pytest.mark.slow
def test_a_smooth_track_gets_no_irregularity_plot_and_every_axis_has_its_unit(tmp_path, monkeypatch):
    """No irregularity: no flat-zero irregularity figure. Every axis of every figure names its
    unit in brackets ([1] for a dimensionless one)."""
    import matplotlib.figure

    labels = {}
    original = matplotlib.figure.Figure.savefig

    def record(fig, *args, **kwargs):
        labels[args[0].name] = [(a, lab) for ax in fig.axes
                                for a, lab in (("x", ax.get_xlabel()), ("y", ax.get_ylabel()))]
        return original(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", record)
    smooth = {**CASE, "irregularity": {}}
    r = cosim.run(smooth, out_dir=tmp_path, progress=False)
    names = {p.name for p in r.files if p.suffix == ".png"}
    assert "irregularity.png" not in names and "wheel_forces.png" in names
    assert not (tmp_path / "plots" / "irregularity.png").exists()
    assert set(labels) == names
    for name, axes in labels.items():
        # shared and twin axes label one of them only: every label given names its unit
        assert all("[" in lab and "]" in lab for _, lab in axes if lab), (name, axes)
        assert {a for a, lab in axes if lab} == {"x", "y"}, (name, axes)


@pytest.mark.slow
def test_layer_monitors_alone_are_plotted(tmp_path):
    """Monitors at the base and subgrade only (no rail/slab quantity): their own panels, no crash."""
    case = {**CASE, "track": {"length": 70.0, "monitors": [{"x": 41.0, "layer": "base"},
                                                          {"x": 42.0, "layer": "subgrade"}]}}
    r = cosim.run(case, out_dir=tmp_path, progress=False)
    assert "monitors.png" in {p.name for p in r.files}
    assert r.summary["monitors"]  # the layer channels are summarized as the others are

"""Sweep plots (issue 23): every axis names its unit, histogram counts are whole numbers."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

from cosim.sweep_plots import axis_label, unit_of, write_sweep_plots  # noqa: E402


def test_units_of_scenario_keys_come_from_the_schema():
    assert axis_label("train.speed") == "train.speed [m/s]"
    assert axis_label("simulation.max_force") == "simulation.max_force [N]"
    assert axis_label("irregularity.random[0].seed") == "irregularity.random[0].seed [1]"
    assert unit_of("train.parameters.carbody.mass") is None  # an FMU's name: the schema can't say
    assert axis_label("train.parameters.carbody.mass").endswith("[as in the scenario]")


def test_every_axis_has_a_unit_and_histogram_counts_are_integers(tmp_path, monkeypatch):
    seen = []

    def record(fig, *a, **k):
        for ax in fig.axes:
            seen.append((ax.get_xlabel(), ax.get_ylabel(), list(ax.get_yticks())))

    monkeypatch.setattr(Figure, "savefig", record)
    rows = [{"case": f"c{i:03d}", "train.speed": v, "seed": s, "status": "done",
             "max_force_N": 1e5 + 1e3 * s + v, "max_load_reduction_rate": 0.1 + 0.01 * s}
            for i, (v, s) in enumerate((v, s) for v in (60.0, 80.0) for s in range(3))]
    written = write_sweep_plots(tmp_path, ["train.speed"], rows, monte_carlo=True)
    assert {p.name for p in written} == {"max_force_N_vs_train.speed.png",
                                         "max_load_reduction_rate_vs_train.speed.png",
                                         "max_force_N_distribution.png",
                                         "max_load_reduction_rate_distribution.png"}
    assert len(seen) == 4
    for xlabel, ylabel, _ in seen:
        assert xlabel.endswith("]") and ylabel.endswith("]"), (xlabel, ylabel)
    hist = [ticks for _, ylabel, ticks in seen if ylabel.startswith("cases per bin")]
    assert len(hist) == 2
    # three samples per speed in 5 bins: counts 0..3, ticks only at whole numbers
    assert all(float(t).is_integer() for ticks in hist for t in ticks)

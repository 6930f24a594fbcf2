"""The plots of a run: every figure an engineer reads is written (content is checked by eye;
the numbers behind them are tested in test_indices / test_irregularity_psd)."""
from __future__ import annotations

import cosim

CASE = {"simulation": {"distance": 1.0}, "train": {"x_start": 40.0, "speed": 60.0},
        "track": {"length": 70.0, "monitors": [41.0]},
        "irregularity": {"random": [{"spectrum": "german-low", "wavelength": [1.0, 30.0], "seed": 2}]}}


def test_a_run_writes_every_plot(tmp_path):
    r = cosim.run(CASE, out_dir=tmp_path, progress=False)
    names = {p.name for p in r.files if p.suffix == ".png"}
    assert names == {"wheel_forces.png", "displacements.png", "carbody.png", "carbody_spectrum.png",
                     "monitors.png", "irregularity.png", "irregularity_psd.png",
                     *(f"third_octave_{q}.png" for q in ("rail_z", "rail_v", "rail_a", "slab_z",
                                                          "slab_a", "fastener_F"))}
    assert all((tmp_path / "plots" / n).stat().st_size > 10_000 for n in names)

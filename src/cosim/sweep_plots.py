"""Plots of a sweep (`cosim sweep`, DIR/plots/): each index against each varied key, and for a
Monte Carlo study the distribution of each index. Every axis names its unit ([1]: a ratio)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

SWEEP_INDICES = {  # sweep.csv column -> axis label
    "max_force_N": "max wheel-rail force [N]",
    "max_load_reduction_rate": "max ΔP/P̄ (raw) [1]",
    "filtered.max_load_reduction_rate": "max ΔP/P̄ (low-pass filtered) [1]",
    "max_carbody_acceleration_m_s2": "peak carbody acceleration [m/s²]",
    "rms_carbody_acceleration_m_s2": "RMS carbody acceleration [m/s²]",
    "carbody.car1.centre.sperling_Wz": "Sperling Wz, carbody centre [1]",
    "carbody.car1.centre.Wb_rms_m_s2": "W_b-weighted RMS, carbody centre [m/s²]",
}


def unit_of(key: str) -> str | None:
    """The unit of a dotted scenario key from the scenario schema ("" for a pure number,
    None when the schema does not say: an FMU parameter, an unknown path)."""
    from .overrides import _child, split_path
    from .scenario import SCHEMA
    from .schema import Key, Table, Tables

    parts = split_path(key, SCHEMA)
    if isinstance(parts, str):
        return None
    node, found = SCHEMA, None
    for part in parts:
        if isinstance(part, int):
            continue  # an index of an array of tables: _child already stepped into the table
        if not isinstance(node, Table) or part not in node.by_name:
            return None
        found: Key = node.by_name[part]
        node = _child(node, part)
        if isinstance(node, Tables):
            node = node.table
    if found is None:
        return None
    return found.unit or getattr(found.type, "unit", "") or ""


def axis_label(key: str) -> str:
    """`key [unit]` ([1] for a pure number; the scenario's unit when the schema has none)."""
    unit = unit_of(key)
    if unit is None:
        return f"{key} [as in the scenario]"
    return f"{key} [{unit or '1'}]"


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def write_sweep_plots(out: Path, keys: list[str], rows: list[dict], monte_carlo: bool) -> list[Path]:
    """plots/<index>_vs_<key>.png for every numeric varied key (Monte Carlo: mean and the
    5-95 % band over the seeds) and, for Monte Carlo, plots/<index>_distribution.png
    (histogram per parameter set with its mean and 95th percentile; counts on an integer axis)."""
    from matplotlib.ticker import MaxNLocator

    from .plots import _figure

    done = [r for r in rows if r.get("status") == "done"]
    indices = [i for i in SWEEP_INDICES if any(isinstance(r.get(i), (int, float)) for r in done)]
    if not done or not indices:
        return []
    plt = _figure()
    folder = Path(out) / "plots"
    folder.mkdir(parents=True, exist_ok=True)
    written = []

    def groups(exclude):  # rows grouped by the varied values other than `exclude`
        g: dict = {}
        for r in done:
            label = ", ".join(f"{k} = {r[k]:g}" if isinstance(r[k], (int, float)) else f"{k} = {r[k]}"
                              for k in keys if k != exclude)
            g.setdefault(label, []).append(r)
        return g

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(folder / name, dpi=110)
        plt.close(fig)
        written.append(folder / name)

    for key in keys:
        if not _numeric([r[key] for r in done]):
            continue
        for index in indices:
            fig, ax = plt.subplots(figsize=(7, 4))
            for label, members in groups(key).items():
                xs = sorted({r[key] for r in members})
                samples = [[r[index] for r in members if r[key] == x and r.get(index) is not None]
                           for x in xs]
                mean = [np.mean(s) if s else np.nan for s in samples]
                line, = ax.plot(xs, mean, "o-", lw=1, label=label or None)
                if monte_carlo:
                    lo = [np.percentile(s, 5) if s else np.nan for s in samples]
                    hi = [np.percentile(s, 95) if s else np.nan for s in samples]
                    ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.2)
            ax.set(xlabel=axis_label(key), ylabel=SWEEP_INDICES[index],
                   title="mean and 5–95 % over the seeds" if monte_carlo else None)
            if len(groups(key)) > 1:
                ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
            save(fig, f"{index}_vs_{key}.png")
    if monte_carlo:
        for index in indices:
            fig, ax = plt.subplots(figsize=(7, 4))
            for g, (label, members) in enumerate(groups(None).items()):
                values = np.array([r[index] for r in members if r.get(index) is not None])
                if not len(values):
                    continue
                _, _, patches = ax.hist(values, bins=max(5, min(30, len(values) // 2)), alpha=0.5,
                                        label=f"{label or 'all'} (n = {len(values)})")
                color = patches[0].get_facecolor()[:3]
                ax.axvline(values.mean(), color=color, lw=1.5, label="mean" if g == 0 else None)
                ax.axvline(np.percentile(values, 95), color=color, lw=1.5, ls="--",
                           label="95th percentile" if g == 0 else None)
            ax.set(xlabel=SWEEP_INDICES[index], ylabel="cases per bin [1]")
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts: no 0.5 cases
            ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
            save(fig, f"{index}_distribution.png")
    return written

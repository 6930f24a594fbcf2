"""A measured 3D track geometry read from a CSV file with named columns."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .base import bad, finite
from .measured import CONVENTIONS, MeasuredProfile, read_rows
from .rails import COMPONENTS, TrackIrregularity3D


def _column_name(cell: str) -> str:
    """Header cell → name: case and '-' / ' ' vs '_' do not matter ('Cross-level' = 'cross_level')."""
    return cell.strip().lower().replace("-", "_").replace(" ", "_")


class MeasuredTrack3D(TrackIrregularity3D):
    """Components given at points x_k, each resampled like a 2D MeasuredProfile.

    x: positions [m], strictly increasing, at least 2.
    values: {component name: values [m] at x} in the definitions of rails.py (vertical as a
        deficit, + = lower); use `from_csv` for a file.
    dx: resampling grid [m] (default: the median spacing of x); zero outside [x_0, x_last].
    """

    def __init__(self, x, values: dict, dx: float | None = None, source: str = "data",
                 max_samples: int | None = None):
        if not values:
            raise bad("values", values, "must give at least one component")
        for name in values:
            if name not in COMPONENTS:
                raise bad("values", name, f"is not one of {', '.join(COMPONENTS)}")
        self.source = source
        self.profiles: dict[str, MeasuredProfile] = {}
        for name, v in values.items():  # the first one checks x and fixes dx for the others
            p = MeasuredProfile(x, v, dx=dx, source=source if not self.profiles else f"{source}: {name}",
                                max_samples=max_samples)
            dx = p.dx
            self.profiles[name] = p
        self.x, self.dx = p.x, p.dx

    @classmethod
    def from_csv(cls, path, components=COMPONENTS, scale: float = 1.0, x_offset: float = 0.0,
                 convention: str = "elevation", dx: float | None = None,
                 max_samples: int | None = None, max_bytes: int | None = None) -> "MeasuredTrack3D":
        """Read the components from a CSV file whose first row names the columns.

        path: CSV (',' ';' tab or spaces; '#' lines skipped) with a header naming `x` and
            the columns of `components` (vertical, alignment, cross_level, gauge; case,
            '-' and spaces do not matter); other columns are ignored.
        components: the columns to use; the others are zero.
        scale: metres per file unit of the component columns (1e-3 for mm) [m/unit];
            x is in metres.
        x_offset: added to the positions [m].
        convention: of the vertical column: 'elevation' (default, + = higher, η = −value)
            or 'deficit' (+ = lower). The other columns have one sign whatever it is:
            alignment + = right, cross_level = h_L − h_R (+ = left rail higher),
            gauge + = wider.
        Raises ParameterError naming the file, the line and the problem.
        """
        path = Path(path)
        if convention not in CONVENTIONS:
            raise bad("convention", convention, f"is not one of {', '.join(CONVENTIONS)}")
        scale, x_offset = finite("scale", scale), finite("x_offset", x_offset)
        components = list(components)
        for name in components:
            if name not in COMPONENTS:
                raise bad("components", components, f"{name!r} is not one of {', '.join(COMPONENTS)}")
        rows = read_rows(path, max_bytes=max_bytes)  # max_bytes [B]: as MeasuredProfile.from_csv
        lineno, line, header = rows[0]
        names = [_column_name(c) for c in header]
        wanted = ["x", *components]
        missing = [n for n in wanted if n not in names]
        if missing:
            raise bad(f"{path}: line {lineno}", line, "the first row must name the columns "
                      f"{', '.join(wanted)} (missing: {', '.join(missing)})")
        twice = sorted({n for n in wanted if names.count(n) > 1})
        if twice:
            raise bad(f"{path}: line {lineno}", line, f"names the column(s) {', '.join(twice)} twice")
        cols = [names.index(n) for n in wanted]
        data = []
        for lineno, line, cells in rows[1:]:
            if len(cells) <= max(cols):
                raise bad(f"{path}: line {lineno}", line, f"has {len(cells)} column(s), need {max(cols) + 1}")
            try:
                data.append([float(cells[c]) for c in cols])
            except ValueError:
                raise bad(f"{path}: line {lineno}", line, f"{', '.join(wanted)} must be numbers") from None
        if not data:
            raise bad("file", str(path), "has a header but no data rows")
        table = np.array(data)
        values = {name: scale * table[:, k + 1] for k, name in enumerate(components)}
        if "vertical" in values and convention == "elevation":
            values["vertical"] = -values["vertical"]
        return cls(table[:, 0] + x_offset, values, dx=dx, source=str(path), max_samples=max_samples)

    def components(self, x):
        x = np.asarray(x, dtype=float)
        return {name: p.rail(x) for name, p in self.profiles.items()}

    def __repr__(self):
        return (f"MeasuredTrack3D({self.source!r}, components={list(self.profiles)}, "
                f"x=[{self.x[0]:g}, {self.x[-1]:g}] m, dx={self.dx:g} m)")

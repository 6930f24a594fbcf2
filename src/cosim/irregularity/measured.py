"""A measured rail profile read from a CSV file (position, elevation)."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..files import read_text
from ..limits import DEFAULT
from .base import RailIrregularity, bad, finite, positive

CONVENTIONS = ("elevation", "deficit")


class MeasuredProfile(RailIrregularity):
    """A profile given at points (x_k, η_k), resampled on a uniform grid, linear in between.

    x: positions [m], strictly increasing, at least 2.
    eta: elevation deficit η [m] at x (η > 0 = lower); use `from_csv` for elevations.
    dx: resampling grid [m]; default: the median spacing of x. Resampling is linear
        interpolation, so a grid finer than the data adds no content and a coarser one
        drops the wavelengths shorter than ~8 dx.
    η = 0 outside [x_0, x_last].
    """

    def __init__(self, x, eta, dx: float | None = None, source: str = "data",
                 max_samples: int | None = None):
        x = np.asarray(x, dtype=float)
        eta = np.asarray(eta, dtype=float)
        self.source = source
        if x.ndim != 1 or x.shape != eta.shape:
            raise bad("x, eta", (x.shape, eta.shape), "must be 1-D arrays of equal length")
        if x.size < 2:
            raise bad(f"{source}: points", x.size, "need at least 2 (position, elevation) rows")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(eta))):
            raise bad(f"{source}: values", "non-finite", "positions and elevations must be finite numbers")
        steps = np.diff(x)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise bad(f"{source}: position", float(x[k + 1]),
                      f"positions must increase strictly (row {k + 2} follows {float(x[k])})")
        self.dx = float(np.median(steps)) if dx is None else positive("dx", dx)
        n = np.floor((x[-1] - x[0]) / self.dx + 1e-9) + 1
        if max_samples is not None and n > max_samples:  # refused before the grid is allocated
            raise bad("dx", self.dx, f"resamples {x[-1] - x[0]:g} m into {n:.3g} points, at "
                      f"most {max_samples} (limits.profile_samples; give a coarser dx)")
        n = int(n)
        self.x = x[0] + self.dx * np.arange(n)
        self.eta = np.interp(self.x, x, eta)

    @classmethod
    def from_csv(cls, path, position_column: int = 0, elevation_column: int = 1,
                 scale: float = 1.0, x_offset: float = 0.0, convention: str = "elevation",
                 dx: float | None = None, delimiter: str | None = None,
                 max_samples: int | None = None, max_bytes: int | None = None) -> "MeasuredProfile":
        """Read a profile from a CSV file.

        path: file with one row per point; lines starting with '#' and one header row
            of non-numbers are skipped; delimiter ',' ';' tab or spaces (sniffed).
        position_column, elevation_column: 0-based column indices.
        scale: metres per file unit of the elevation column (1e-3 for mm) [m/unit].
        x_offset: added to the positions [m] (place the record on the track).
        convention: 'elevation' (default: positive = surface higher, η = −scale·value)
            or 'deficit' (positive = lower, η = +scale·value).
        dx: resampling grid [m] (default: median spacing).
        max_samples: most grid points (None: no bound).
        max_bytes: largest file [B] (None: limits.profile_file_bytes' default).
        Raises ValueError naming the file, the row and the problem.
        """
        path = Path(path)
        if convention not in CONVENTIONS:
            raise bad("convention", convention, f"is not one of {', '.join(CONVENTIONS)}")
        scale = finite("scale", scale)
        x_offset = finite("x_offset", x_offset)
        for name, c in (("position_column", position_column), ("elevation_column", elevation_column)):
            if isinstance(c, bool) or not isinstance(c, int) or c < 0:
                raise bad(name, c, "must be an integer >= 0")
        need = max(position_column, elevation_column) + 1
        xs, vs = [], []
        for j, (lineno, line, cells) in enumerate(read_rows(path, delimiter, max_bytes)):
            try:
                xv, ev = float(cells[position_column]), float(cells[elevation_column])
            except (ValueError, IndexError):
                if j == 0:  # one header row is allowed
                    continue
                if len(cells) < need:
                    raise bad(f"{path}: line {lineno}", line, f"has {len(cells)} column(s), need {need}") from None
                raise bad(f"{path}: line {lineno}", line, "position and elevation must be numbers") from None
            xs.append(xv)
            vs.append(ev)
        sign = -1.0 if convention == "elevation" else 1.0
        return cls(np.array(xs) + x_offset, sign * scale * np.array(vs), dx=dx, source=str(path),
                   max_samples=max_samples)

    def rail(self, x):
        return np.interp(x, self.x, self.eta, left=0.0, right=0.0)

    def __repr__(self):
        return f"MeasuredProfile({self.source!r}, x=[{self.x[0]:g}, {self.x[-1]:g}] m, dx={self.dx:g} m)"


def read_rows(path: Path, delimiter: str | None = None,
              max_bytes: int | None = None) -> list[tuple[int, str, list[str]]]:
    """The rows of a CSV file as (line number, line, stripped cells).

    Blank lines and lines starting with '#' are skipped; the delimiter (',' ';' tab or
    spaces) is sniffed from the second row (the first may be a header) unless given.
    Raises ParameterError naming the file when it is missing, not a regular file (a FIFO, a
    device), larger than max_bytes [B] (default: limits.profile_file_bytes' default), unreadable
    or empty (`cosim.files.read_text`).
    """
    bound = max_bytes or DEFAULT.profile_file_bytes
    text = read_text(path, "file", bound, f"limits.profile_file_bytes = {bound}")
    rows = [(i + 1, line) for i, line in enumerate(text.splitlines())
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise bad("file", str(path), "has no data rows")
    if delimiter is None:
        delimiter = _sniff(rows[0][1] if len(rows) == 1 else rows[1][1])
    out = []
    for lineno, line in rows:
        cells = next(csv.reader([line], delimiter=delimiter)) if delimiter != " " else line.split()
        out.append((lineno, line, [c.strip() for c in cells]))
    return out


def _sniff(line: str) -> str:
    for d in (",", ";", "\t"):
        if d in line:
            return d
    return " "

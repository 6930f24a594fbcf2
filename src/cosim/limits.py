"""Size bounds: a run is sized and refused with the limit named before anything is allocated.

Every bound is a key of the scenario's `[limits]` table (raise it there for a bigger case);
`cosim check` and `cosim validate` on an FMU alone use the defaults. The estimates are upper
bounds computed from the scenario alone, so a refusal never needs a build or an instance.
"""
from __future__ import annotations

from dataclasses import dataclass

from .schema import Integer, Key, Number, Report, Table, at_least_one, positive

GiB = 1 << 30

TABLE = Table([
    Key("cars", Integer((at_least_one,)), 64, "", "most cars (vehicle FMU instances) in a train"),
    Key("wheels", Integer((at_least_one,)), 512, "", "most wheels in a train (= contact slots "
        "of the track FMU)"),
    Key("monitors", Integer((at_least_one,)), 256, "", "most monitor points"),
    Key("track_elements", Integer((at_least_one,)), 200_000, "", "most rail elements "
        "(track.length / fastener spacing x track.elements_per_bay, estimated with a 0.5 m bay)"),
    Key("steps", Integer((at_least_one,)), 20_000_000, "", "most macro steps of a run"),
    Key("recorder_bytes", Integer((at_least_one,)), 2 * GiB, "B", "most memory of the "
        "recorded time series (points x channels x 8 bytes)"),
    Key("profile_samples", Integer((at_least_one,)), 20_000_000, "", "most grid points of one "
        "irregularity profile (random or measured)"),
    Key("profile_file_bytes", Integer((at_least_one,)), 200_000_000, "B", "largest measured "
        "profile file"),
    Key("fmu_bytes", Integer((at_least_one,)), 2 * GiB, "B", "largest total uncompressed size "
        "of an FMU archive"),
    Key("fmu_members", Integer((at_least_one,)), 10_000, "", "most members of an FMU archive"),
    Key("fmu_ratio", Number("1", (positive,)), 200.0, "1", "largest compression ratio of an "
        "FMU member (uncompressed / compressed; larger is a zip bomb)"),
    Key("sweep_cases", Integer((at_least_one,)), 10_000, "", "most cases of a `cosim sweep` "
        "(grid product or zipped length x samples; counted before any case is built)"),
])
"""The [limits] table (docs/scenario.md)."""

CONTINUUM_KINDS = ("continuum", "transition")  # meshed kinds (as cosim.layout.CONTINUUM_KINDS)
DEFAULT_CONTINUUM_ROWS = 12  # element rows of the default layer stack: 1 + 1 + 1 + 3 + 3 + 3
MIN_BAY = 0.5  # m: the shortest fastener spacing assumed by the element estimate
RECORD_CHANNELS_PER_WHEEL = 5  # F, z, x, rail z, irregularity (cosim.observer.WHEEL_QUANTITIES)
RECORD_CHANNELS_PER_CAR = 16  # upper bound of the body channels a vehicle FMU reports
RECORD_CHANNELS_PER_MONITOR = 12  # at most: cosim.layout's rail, stress and bridge quantities


@dataclass(frozen=True)
class SizeLimits:
    """The bounds in force: TABLE's keys with the scenario's values or the defaults."""

    cars: int
    wheels: int
    monitors: int
    track_elements: int
    steps: int
    recorder_bytes: int
    profile_samples: int
    profile_file_bytes: int
    fmu_bytes: int
    fmu_members: int
    fmu_ratio: float
    sweep_cases: int

    @classmethod
    def from_table(cls, values: dict | None = None) -> "SizeLimits":
        """From a checked [limits] table (None = every default)."""
        if values is None:
            values = TABLE.check({}, "limits", Report())
        return cls(**values)


DEFAULT = SizeLimits.from_table()


def recorder_bytes(n_points: int, n_wheels: int, n_cars: int, n_monitors: int,
                   per_wheel: float = RECORD_CHANNELS_PER_WHEEL) -> int:
    """Upper bound of the recorder's memory [B] for n_points communication points
    (per_wheel: channels per wheel, the 2D recorder's by default)."""
    channels = (per_wheel * n_wheels + RECORD_CHANNELS_PER_CAR * n_cars
                + RECORD_CHANNELS_PER_MONITOR * n_monitors + 2)
    return int(8 * n_points * channels)


def check_sizes(data: dict, limits: SizeLimits, problems: list[str]) -> None:
    """Bounds that follow from the scenario keys alone (before any FMU is built)."""
    train, track = data["train"], data["track"]
    n_wheels = train["cars"] * train["wheels"]
    if train["cars"] > limits.cars:
        problems.append(f"train.cars = {train['cars']}: at most limits.cars = {limits.cars} "
                        "cars (raise [limits] cars for a longer train)")
    if n_wheels > limits.wheels:
        problems.append(f"train.cars x train.wheels = {n_wheels} wheels: at most limits.wheels "
                        f"= {limits.wheels} (raise [limits] wheels)")
    if len(track["monitors"]) > limits.monitors:
        problems.append(f"track.monitors: {len(track['monitors'])} points, at most "
                        f"limits.monitors = {limits.monitors} (raise [limits] monitors)")
    if track.get("section"):
        for i, sec in enumerate(track["section"]):
            if not isinstance(sec, dict):  # not a table: refused by the schema already
                continue
            elements = _section_elements(sec)
            if elements > limits.track_elements:
                problems.append(f"track.section[{i}]: about {elements:.3g} rail and continuum "
                                f"elements, at most limits.track_elements = "
                                f"{limits.track_elements} (raise [limits] track_elements, or "
                                "coarsen elements_per_bay, element_length, layers' elements)")
        return
    given = track["parameters"]  # the track FMU's own parameters win over track.length & co.
    length, epb = (v if isinstance(v, (int, float)) and not isinstance(v, bool) else track[k]
                   for k, v in (("length", given.get("length")),
                                ("elements_per_bay", given.get("elements_per_bay"))))
    elements = length / MIN_BAY * epb
    if elements > limits.track_elements:
        problems.append(f"track.length = {length:g} m with elements_per_bay = {epb}: about "
                        f"{elements:.3g} rail elements, at most limits.track_elements = "
                        f"{limits.track_elements} (raise [limits] track_elements)")


def _number(v, default: float) -> float:
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
    return float(v) if ok else default


def _section_elements(sec: dict) -> float:
    """An upper estimate of a section's rail elements plus its continuum elements (the track FMU
    checks the section in depth; this only keeps an absurd mesh from being built)."""
    x = sec.get("x") or [0.0, 0.0]
    length = max(0.0, float(x[1]) - float(x[0]))
    fastener = sec.get("fastener") if isinstance(sec.get("fastener"), dict) else {}
    spacing = _number(fastener.get("spacing"), MIN_BAY)
    rail = length / spacing * _number(sec.get("elements_per_bay"), 2)
    layers = sec.get("layers")
    if sec.get("kind") not in CONTINUUM_KINDS and not isinstance(layers, list):
        return rail
    dx = min(_number(sec.get("element_length"), 0.65), spacing)
    if isinstance(layers, list):
        rows = sum(_number(la.get("elements"), 1) if isinstance(la, dict) else 1 for la in layers)
    else:  # the kind's default stack (fmus/track/tti_track/substructures/continuum.py)
        rows = DEFAULT_CONTINUUM_ROWS
    return rail + (length / dx + 1) * rows


def check_steps(n_steps: float, record_every: int, n_wheels: int, n_cars: int, n_monitors: int,
                limits: SizeLimits, problems: list[str],
                per_wheel: float = RECORD_CHANNELS_PER_WHEEL) -> None:
    """Bounds on the steps and the recorder (n_steps as a float: it may be huge; per_wheel as
    in recorder_bytes)."""
    if n_steps > limits.steps:
        problems.append(f"simulation: {n_steps:.4g} macro steps (end_time / dt), at most "
                        f"limits.steps = {limits.steps} (a larger dt, a shorter run or [limits] steps)")
        return
    need = recorder_bytes(int(n_steps) // record_every + 1, n_wheels, n_cars, n_monitors,
                          per_wheel)
    if need > limits.recorder_bytes:
        problems.append(f"simulation: the recorded time series would need {need / GiB:.3g} GiB, "
                        f"at most limits.recorder_bytes = {limits.recorder_bytes / GiB:.3g} GiB "
                        "(raise simulation.record_every or [limits] recorder_bytes)")

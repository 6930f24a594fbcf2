"""Command line: `cosim build`, `run`, `validate`, `sweep`, `check`, `export`."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import CosimError


def _cmd_build(args) -> int:
    from .build import FMU_NAMES, build_fmu

    for name in args.fmus or FMU_NAMES:
        path = build_fmu(name, Path(args.output) / name if args.output else None, force=args.force)
        print(f"{name}: {path}")
    return 0


def _overrides(items: list[str] | None) -> list[str]:
    """`--set KEY.PATH=VALUE` items, applied by `cosim.overrides` (merged, indices 0-based)."""
    return list(items or [])


def _cmd_run(args) -> int:
    from .master import prepare, run_scenario

    plan = prepare(args.scenario, _overrides(args.set))
    _warn(plan)
    sc = plan.scenario
    out = Path(args.output) if args.output else Path(sc["output"]["directory"])
    print(f"cosim: running {sc.source} -> {out}/", file=sys.stderr)
    outcome = run_scenario(plan, out, progress=not args.quiet, resume=_resume(args, plan, out))
    s = outcome.summary
    print(f"steps {s['steps']}, simulated {s['end_time_s']:.3f} s in {s['wall_time_s']:.1f} s "
          f"(real-time factor {s['real_time_factor'] or 0:.2g}), scheme {s['scheme']['scheme']} "
          f"(mean {s['scheme']['iterations_mean']:.2f} track steps per macro step)")
    if s["max_force_N"] is not None:
        print(f"wheel-rail force: max {s['max_force_N'] / 1e3:.2f} kN, min {s['min_force_N'] / 1e3:.2f} kN, "
              f"max load reduction rate {s['max_load_reduction_rate']:.3f}")
    lateral = [(label, s.get(key), scale, unit) for label, key, scale, unit in (
        ("max Y", "max_lateral_force_N", 1e-3, " kN"), ("max Y/Q", "max_derailment_coefficient", 1, ""),
        ("max H", "max_wheelset_lateral_force_N", 1e-3, " kN"),
        ("max gauge widening", "max_gauge_widening_m", 1e3, " mm")) if s.get(key) is not None]
    if lateral:  # a 3D run
        print("lateral: " + ", ".join(f"{label} {v * scale:.3g}{unit}" for label, v, scale, unit in lateral))
    if s.get("filtered"):
        f = s["filtered"]
        print(f"  low-pass {f['cutoff_Hz']:g} Hz: max {f['max_force_N'] / 1e3:.2f} kN, min "
              f"{f['min_force_N'] / 1e3:.2f} kN, max load reduction rate "
              f"{f['max_load_reduction_rate']:.3f}")
    _print_studies_summary(s)
    for f in outcome.files:
        print(f"  wrote {f}")
    if outcome.error is not None:
        print(f"cosim: error: {outcome.error}", file=sys.stderr)
        print("cosim: the results up to that point were written", file=sys.stderr)
        return 3
    return 0


def _print_studies_summary(s: dict) -> None:
    """The evaluation window, the ride-comfort indices the record allows, the index warnings."""
    e = s.get("evaluation")
    if e:
        print(f"evaluated: leading wheel {e['x0_m']:.2f}-{e['x1_m']:.2f} m "
              f"(first {e['excluded_start_m']:.2f} m after the start left out; {e['from']})")
    for car, points in (s.get("carbody") or {}).items():
        c = points.get("centre", {})
        if c.get("sperling_Wz") is not None or c.get("Wb_rms_m_s2") is not None:
            wz = f"Sperling Wz {c['sperling_Wz']:.2f}, " if c.get("sperling_Wz") is not None else ""
            print(f"{car} carbody centre: {wz}W_b RMS {c['Wb_rms_m_s2']:.3f} m/s²")
    for w in s.get("warnings") or []:
        print(f"cosim: warning: {w}", file=sys.stderr)


def _resume(args, plan, out: Path):
    """`--resume`: the checkpoint in the output folder, refused with the reason if unusable."""
    if not args.resume:
        return None
    from .checkpoint import load

    state = load(out, plan)
    print(f"cosim: resuming from step {state['step']} of {plan.n_steps}", file=sys.stderr)
    return state


def _warn(plan) -> None:
    for w in plan.warnings:
        print(f"cosim: warning: {w}", file=sys.stderr)


def _cmd_validate(args) -> int:
    from .master import prepare

    plan = prepare(args.scenario, _overrides(args.set))
    _warn(plan)
    print(f"{plan.scenario.source}: OK ({plan.n_wheels} wheels, {plan.n_steps} steps of "
          f"{plan.scenario['simulation']['dt']:g} s, leading wheel from {plan.x_start:g} m)")
    return 0


def _cmd_check(args) -> int:
    from .check import check_fmu, format_report

    name_map = {}
    for item in args.map or []:
        contract, sep, fmu_name = item.partition("=")
        if not sep:
            raise CosimError(f"--map {item!r}: expected CONTRACT=FMU_NAME, e.g. 'wheel[{{i}}].F=F_{{i}}'")
        name_map[contract.strip()] = fmu_name.strip()
    verified: list[str] = []
    problems = check_fmu(Path(args.fmu), args.role, name_map or None, verified)
    print(format_report(problems, f"{args.fmu} as a {args.role} FMU", verified))
    if not name_map and any(p.startswith("missing ") for p in problems):
        print("(an FMU with its own variable names: map them, e.g. --map 'wheel[{i}].F=F_contact_{i}'"
              " --map 'speed=velocity'; the same map goes into the scenario's [train.map])")
    return 1 if problems else 0


def _cmd_export(args) -> int:
    from .master import prepare
    from .osp import export_osp

    plan = prepare(args.scenario)
    path = export_osp(plan, Path(args.output))
    print(f"{plan.scenario.source}: exported for OSP libcosim ({plan.n_steps} steps of "
          f"{plan.scenario['simulation']['dt']:g} s) -> {path}")
    print(f"run it with libcosim: python -m cosim.osp {args.output}  (needs `pip install libcosimpy`)")
    if plan.scenario["simulation"]["dt"] > 2.5e-5:
        print(f"cosim: warning: simulation.dt = {plan.scenario['simulation']['dt']:g} s: libcosim's "
              "fixed-step exchange was seen to ring on slab track above 2.5e-5 s "
              "(docs/fmi-tools.md); consider simulation.dt = 2.5e-5", file=sys.stderr)
    return 0


def _cmd_sweep(args) -> int:
    from .sweep import load_sweep, run_sweep

    sweep = load_sweep(args.sweep)
    out = Path(args.output)
    print(f"cosim: sweep {sweep.source}: {len(sweep.cases)} cases of {sweep.scenario_source} "
          f"-> {out}/", file=sys.stderr)
    rows = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler,
                     progress=not args.quiet)
    failed = [r for r in rows if r["status"] != "done"]
    reused = sum(r["run"] == "reused" for r in rows)
    print(f"{len(rows) - len(failed)} of {len(rows)} cases done ({reused} reused from an earlier "
          f"run of the same scenario); table {out / 'sweep.csv'}")
    for r in failed:
        print(f"  {r['case']}: {r['status']}: {r['error']}")
    return 3 if failed else 0


def _add_sweep_parser(sub) -> None:
    w = sub.add_parser("sweep", help="run a parameter sweep or Monte Carlo study on Dask")
    w.add_argument("sweep", help="sweep TOML file (base scenario, [vary], samples)")
    w.add_argument("-o", "--output", required=True,
                   help="study directory (locked while the sweep runs; a rerun reuses the cases "
                        "whose scenario and FMUs are unchanged)")
    w.add_argument("--workers", type=int, help="worker processes of the local cluster, >= 1 "
                   "(default: cores)")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask scheduler, tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    w.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosim", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build the FMUs (cached; rebuilt when sources change)")
    b.add_argument("fmus", nargs="*", help="track, vehicle, contact, vehicle3d and/or track3d (default: all)")
    b.add_argument("-o", "--output", help="write the FMUs here instead of the cache")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    b.set_defaults(func=_cmd_build)
    r = sub.add_parser("run", help="run a scenario (default: the embedded default scenario)")
    r.add_argument("scenario", nargs="?", help="scenario TOML file")
    r.add_argument("-o", "--output", help="results directory (default: output.directory)")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario key, e.g. --set simulation.scheme=lagged or "
                   "--set irregularity.random[0].seed=3 (0-based; merged into tables; repeatable)")
    r.add_argument("--resume", action="store_true",
                   help="continue from the checkpoint in the output folder (output.checkpoint_every,"
                        " or written when a run is stopped by SIGINT/SIGTERM)")
    r.set_defaults(func=_cmd_run)
    v = sub.add_parser("validate", help="check a scenario without running it")
    v.add_argument("scenario", nargs="?", help="scenario TOML file")
    v.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario key (as for run)")
    v.set_defaults(func=_cmd_validate)
    _add_sweep_parser(sub)
    c = sub.add_parser("check", help="does an FMU honour a vehicle or track interface contract (2D or 3D)?")
    c.add_argument("fmu", help="FMU file")
    c.add_argument("--role", choices=("vehicle", "track", "vehicle3d", "track3d"), required=True,
                   help="the contract: vehicle, track (2D, v1) or vehicle3d, track3d (3D, v2)")
    c.add_argument("--map", action="append", metavar="CONTRACT=NAME",
                   help="name map, e.g. 'wheel[{i}].F=F_contact_{i}' (repeatable)")
    c.set_defaults(func=_cmd_check)
    e = sub.add_parser("export", help="export a scenario for another co-simulation tool")
    e.add_argument("format", choices=("osp",), help="osp: OspSystemStructure.xml for OSP libcosim")
    e.add_argument("scenario", nargs="?", help="scenario TOML file (default: the embedded default)")
    e.add_argument("-o", "--output", required=True, help="directory to write (FMUs are copied into it)")
    e.set_defaults(func=_cmd_export)
    return p


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return args.func(args)
    except CosimError as e:
        print(f"cosim: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        return 0
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

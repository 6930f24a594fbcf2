"""Train-track interaction dynamics as FMI co-simulation: `cosim run`, `validate`, `build`, `sweep`,
`check`, `export`."""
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
        failed = s.get("write_errors") or {}
        if failed and not str(outcome.error).startswith("writing the results failed"):
            # the run's own error (a checkpoint on a full disk) must not hide the files lost
            print("cosim: error: writing the results failed: " + "; ".join(
                f"{k}: {v}" for k, v in failed.items()), file=sys.stderr)
        print(f"cosim: the {'other ' if failed else ''}results up to that point were written",
              file=sys.stderr)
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
            print(f"{car} carbody centre: {wz}W_b RMS {c['Wb_rms_m_s2']:.3f} m/s² (ISO 2631-4, "
                  f"EN 12299 C_Cz max {c['Cz_max_m_s2']:.3f} m/s²), W_k RMS "
                  f"{c['Wk_rms_m_s2']:.3f} m/s² (ISO 2631-1)")
    for n in s.get("notes") or []:  # how the plan read the scenario (e.g. [contact] G in 3D)
        print(f"cosim: note: {n}", file=sys.stderr)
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
    from .osp import STABLE_DT, export_osp, stable_step

    plan = prepare(args.scenario)
    dt = plan.scenario["simulation"]["dt"]
    step = args.dt if args.dt is not None else stable_step(dt)
    if args.dt is not None and args.dt > STABLE_DT:
        raise CosimError(f"--dt {args.dt:g}: libcosim's explicit exchange rings above {STABLE_DT:g} s "
                         f"(docs/fmi-tools.md); use --dt {stable_step(args.dt):g} or less")
    if step != dt:
        if args.dt is None:
            print(f"cosim: libcosim step {step:g} s: simulation.dt = {dt:g} s rings in libcosim's "
                  f"explicit exchange (stable up to {STABLE_DT:g} s, docs/fmi-tools.md)",
                  file=sys.stderr)
        plan = prepare(args.scenario, {"simulation": {"dt": step}})
    path = export_osp(plan, Path(args.output))
    print(f"{plan.scenario.source}: exported for OSP libcosim ({plan.n_steps} steps of "
          f"{plan.scenario['simulation']['dt']:g} s) -> {path}")
    print(f"run it with libcosim: python -m cosim.osp {args.output}  (needs `pip install libcosimpy`)")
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


def _cmd_compare(args) -> int:
    from .compare import compare, format_report

    report = compare(args.results, args.measured, args.channel, bands=args.band or [],
                     quantile=args.quantile, align=args.align, shift=args.shift, kind=args.kind)
    print(format_report(report))
    return 0


def _add_compare_parser(sub) -> None:
    m = sub.add_parser("compare", help="a simulated channel beside a field measurement (time "
                       "history or one-third-octave spectrum), raw and in bands")
    m.add_argument("results", help="results directory of `cosim run`")
    m.add_argument("measured", help="CSV: time [s], value  (or centre [Hz], level [dB])")
    m.add_argument("--channel", required=True, help="channel, e.g. monitor[1].rail.a")
    m.add_argument("--band", nargs=2, type=float, action="append", metavar=("LOW", "HIGH"),
                   help="frequency band [Hz] for the statistics (repeatable)")
    m.add_argument("--quantile", type=float, default=0.99, help="quantile of |x| (default 0.99)")
    m.add_argument("--align", choices=("time", "position"), default="time",
                   help="time (shifted, see --shift) or position of the train past the monitor")
    m.add_argument("--shift", default="auto", help="seconds added to the measured times, or "
                   "auto (largest cross-correlation; default)")
    m.add_argument("--kind", choices=("auto", "time", "spectrum"), default="auto",
                   help="what the measured file holds (auto: a header naming Hz is a spectrum)")
    m.set_defaults(func=_cmd_compare)


def _add_sweep_parser(sub) -> None:
    w = sub.add_parser("sweep", help="run a parameter sweep or Monte Carlo study on Dask")
    w.add_argument("sweep", help="sweep TOML file (base scenario, [vary], samples)")
    w.add_argument("-o", "--output", required=True,
                   help="study directory (locked while the sweep runs; a rerun reuses the cases "
                        "whose scenario and FMUs are unchanged)")
    w.add_argument("--workers", type=int, help="worker processes of the local cluster, 1 to 4 x cores "
                   "(default: cores)")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask scheduler, tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786")
    w.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)


_EPILOG = """examples:
  cosim run                                  the embedded default scenario into results/
  cosim run examples/ride_comfort.toml       ride comfort (Sperling, EN 12299, ISO 2631)
  cosim validate my.toml --set train.speed=83.3
  cosim build                                build (or reuse) every FMU in the cache
  cosim export osp -o osp_out && python -m cosim.osp osp_out
  cosim compare results field.csv --channel monitor[1].rail.a --band 0.5 200

`cosim COMMAND --help` describes a command's options; docs/scenario.md lists every scenario key."""


def _add_build_parser(sub) -> None:
    b = sub.add_parser("build", help="build the FMUs (cached; rebuilt when their sources change)",
                       description="Build the FMUs with pythonfmu (tens of seconds each when cold; "
                       "then reused from the cache $COSIM_CACHE, else $XDG_CACHE_HOME/tti-cosim, "
                       "else ~/.cache/tti-cosim). Prints one line per FMU: name and path.")
    b.add_argument("fmus", nargs="*", metavar="NAME",
                   help="track, vehicle, contact, vehicle3d and/or track3d (default: all five)")
    b.add_argument("-o", "--output", metavar="DIR",
                   help="write each FMU into DIR/NAME/ instead of the cache (relative to the "
                        "current folder; created if missing)")
    b.add_argument("--force", action="store_true", help="rebuild even if the cached FMU is up to date")
    b.set_defaults(func=_cmd_build)


def _add_run_parser(sub) -> None:
    r = sub.add_parser("run", help="run a scenario (default: the embedded default scenario)",
                       description="Run a scenario and write timeseries.csv, timeseries.h5, "
                       "summary.json and plots/ into the results folder. Exit status 0 when "
                       "done, 2 for a bad scenario, 3 when the run stopped early (the results up "
                       "to then are written).")
    r.add_argument("scenario", nargs="?", help="scenario TOML file (default: the embedded default: "
                   "one CRH3-type car at 350 km/h over 200 m of slab track)")
    r.add_argument("-o", "--output", metavar="DIR",
                   help="results folder (default: the scenario's output.directory, 'results')")
    r.add_argument("-q", "--quiet", action="store_true",
                   help="no progress (a bar on a terminal, a line every 10 %% otherwise)")
    r.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario key with a TOML value, SI units, e.g. --set "
                        "simulation.dt=2.5e-5 (s) or --set irregularity.random[0].seed=3 "
                        "(0-based; merged into tables; repeatable)")
    r.add_argument("--resume", action="store_true",
                   help="continue from the checkpoint in the output folder (output.checkpoint_every,"
                        " or written when a run is stopped by SIGINT/SIGTERM)")
    r.set_defaults(func=_cmd_run)


def _add_validate_parser(sub) -> None:
    v = sub.add_parser("validate", help="check a scenario without running it",
                       description="Check a scenario: every problem is listed with its key path, "
                       "value and rule (exit status 2), else one line with wheels and steps (0).")
    v.add_argument("scenario", nargs="?", help="scenario TOML file (default: the embedded default)")
    v.add_argument("--set", action="append", metavar="KEY.PATH=VALUE",
                   help="override a scenario key (as for run; repeatable)")
    v.set_defaults(func=_cmd_validate)


def _add_check_parser(sub) -> None:
    c = sub.add_parser("check", help="does an FMU honour a vehicle or track interface contract (2D or 3D)?",
                       description="Check an FMU against the interface contract of a role "
                       "(docs/interface.md): names, causality, units, capabilities. Exit status "
                       "0 when it conforms, 1 with the list of problems.")
    c.add_argument("fmu", help="the .fmu file to check")
    c.add_argument("--role", choices=("vehicle", "track", "vehicle3d", "track3d"), required=True,
                   help="the contract: vehicle, track (2D, v1) or vehicle3d, track3d (3D, v2)")
    c.add_argument("--map", action="append", metavar="CONTRACT=NAME",
                   help="name map, e.g. 'wheel[{i}].F=F_contact_{i}' (repeatable)")
    c.set_defaults(func=_cmd_check)


def _add_export_parser(sub) -> None:
    e = sub.add_parser("export", help="export a scenario for another co-simulation tool",
                       description="Write OspSystemStructure.xml, the FMUs (vehicle, track, one "
                       "Hertz contact FMU per car), the irregularity table and export.json into "
                       "DIR; run it with `python -m cosim.osp DIR`. libcosim's fixed-step "
                       "exchange is explicit: the export uses the scenario's step when it is "
                       "stable there, else the largest stable step (halvings of it), and says so.")
    e.add_argument("format", choices=("osp",), help="osp: OspSystemStructure.xml for OSP libcosim")
    e.add_argument("scenario", nargs="?", help="scenario TOML file (default: the embedded default)")
    e.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder to write (created; the FMUs are copied into it)")
    e.add_argument("--dt", type=float, metavar="SECONDS",
                   help="libcosim's step [s] (default: the scenario's simulation.dt if stable in "
                        "libcosim, else the largest stable halving of it); refused above the "
                        "stable step")
    e.set_defaults(func=_cmd_export)


def make_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = argparse.ArgumentParser(prog="cosim", description=__doc__, epilog=_EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                   help="print the package version and exit")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for add in (_add_run_parser, _add_validate_parser, _add_build_parser, _add_sweep_parser,
                _add_check_parser, _add_export_parser, _add_compare_parser):
        add(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # `cosim` alone: the help, as `cosim --help` (exit status 0)
        parser.print_help()
        return 0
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

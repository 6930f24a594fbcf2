"""`cosim check`: does an FMU honour the vehicle or track interface contract?

The contract is the table in `cosim.interface` (roles vehicle, track: version 1, 2D;
vehicle3d, track3d: version 2, 3D). A contract name with a numbered placeholder (`{i}`,
`{k}`, `{j}`) is a slot (`wheel[{i}].z`, `contact[{k}].{s}.F`); the number of slots is
detected from the FMU (the highest index found among the slot variables, at least 1), so a
2-axle vehicle or a track with 64 contact slots is checked for exactly its own slots. `{s}`
is the side, `left` and `right`: every slotted variable is checked on both.

A third-party FMU with other names is checked through a `name_map` from contract names to
its names, written either per slot (`{"wheel[{i}].F": "F_contact_{i}"}`,
`{"wheel[{i}].{s}.z_init": "z0_{s}_{i}"}`) or per concrete name (`{"speed": "velocity"}`);
concrete entries win.

For every contract variable the FMU has (and every required one it lacks) the check
reports: missing, wrong type, causality, variability, unit, and direct feedthrough of
inputs to contract outputs (or, for the exact-coupling predictions of a 3D track, feedthrough
from other inputs than the load positions); two contract variables sharing a value
reference; the capability flags the coupling needs; and every problem `fmpy validate` finds (prefixed "fmpy
validate:"), since the contract requires a valid model description.

Then the FMU is opened (archive limits, extraction) and *run*, in a child process so that a
crashing binary cannot take the checker with it: instantiated, initialized and stepped once
(a vehicle at 10 m/s from x_start = 50 m must report wheel (3D: wheelset) 1 at 50 m, the
others behind it, and every one 1 mm further after 1e-4 s; a track with a load on it (3D: on
contact[1].left) must report finite rail responses, and with canGetAndSetFMUstate a restored state must repeat the step
exactly). The result is a list of problems; empty means the FMU honours the contract;
`verified` (a list passed in) receives what was checked.
"""
from __future__ import annotations

import re
from pathlib import Path
from string import Formatter

from .errors import FMUError
from .interface import N_WHEELS, PLACEHOLDERS, ROLES, SIDES, SLOT_KEYS, Var, bindings

DEFAULT_SLOTS = {"vehicle": N_WHEELS, "track": 1, "vehicle3d": N_WHEELS, "track3d": 1}
"""Slots assumed when none can be detected (then every slot variable is reported missing)."""

_VARIABILITY = {
    "parameter": {"fixed", "tunable"},
    "calculatedParameter": {"fixed", "tunable"},
    "input": {"continuous", "discrete"},
    "output": {"continuous", "discrete"},
}

# Flags the master relies on, per role: the iterative scheme repeats the track step from a
# saved state; the vehicle is stepped once per macro step and needs no rollback.
REQUIRED_FLAGS = {"vehicle": (), "track": ("canGetAndSetFMUstate",),
                  "vehicle3d": (), "track3d": ("canGetAndSetFMUstate",)}


def fmu_name(contract_name: str, i: int | dict | None, name_map: dict[str, str] | None) -> str:
    """The FMU's name for a contract variable (a pattern) at slot i, or at a binding of its
    placeholders ({"i": 2, "s": "left"})."""
    binding = {"i": i} if isinstance(i, int) else (i or {})
    concrete = contract_name.format(**binding)
    name_map = name_map or {}
    if concrete in name_map:
        return name_map[concrete]
    return name_map.get(contract_name, contract_name).format(**binding)


def _slot_regex(pattern: str) -> re.Pattern | None:
    """A regex of a name pattern: one group per numbered placeholder (None without any)."""
    parts = re.split(r"(\{(?:" + "|".join(PLACEHOLDERS) + r")\})", pattern)
    if not any(p[1:-1] in SLOT_KEYS for p in parts[1::2]):
        return None
    out = []
    for j, part in enumerate(parts):
        if j % 2 == 0:
            out.append(re.escape(part))
        elif part[1:-1] == "s":
            out.append("(?:" + "|".join(SIDES) + ")")
        else:
            out.append("([1-9][0-9]*)")
    return re.compile("".join(out))


def detect_slots(names: set[str], contract: list[Var], name_map: dict[str, str] | None) -> int:
    """Highest slot index any contract slot variable has in the FMU (0 if none)."""
    n = 0
    for var in contract:
        regex = _slot_regex((name_map or {}).get(var.name, var.name))
        if _slot_regex(var.name) is None or regex is None:
            continue
        for name in names:
            m = regex.fullmatch(name)
            if m:
                n = max(n, *map(int, m.groups()))
    for concrete in name_map or {}:  # slots named only concretely, e.g. {"wheel[3].z": "zw3"}
        for var in contract:
            regex = _slot_regex(var.name)
            m = regex.fullmatch(concrete) if regex else None
            if m and name_map[concrete] in names:
                n = max(n, *map(int, m.groups()))
    return n


def check_fmu(path: Path, role: str, name_map: dict[str, str] | None = None,
              verified: list[str] | None = None, run: bool = True) -> list[str]:
    """Problems that keep the FMU at `path` from honouring the `role` contract ([] = none).

    verified: receives one line per thing checked; run: also instantiate and step it.
    """
    from .fmufile import inspect_fmu

    if role not in ROLES:
        raise FMUError(f"unknown role {role!r}; known: {', '.join(ROLES)}")
    from fmpy.validation import validate_fmu

    verified = [] if verified is None else verified
    if bad_map := map_problems(name_map):
        return bad_map
    try:
        md, _ = inspect_fmu(Path(path), validate=False)  # lenient: report, don't refuse
    except FMUError as e:
        return [str(e)]
    verified.append("archive: safe member paths and sizes within the limits, FMI 2.0 "
                    "co-simulation, a binary for this platform")
    problems = check_model_description(md, role, name_map)
    verified.append(f"model description: every {role} contract variable (name, type, causality, "
                    "variability, unit, no direct feedthrough, distinct value references)")
    try:
        found = validate_fmu(str(path))
    except Exception as e:  # noqa: BLE001 - fmpy's validator on an untrusted archive
        found = [f"the validator failed: {e.__class__.__name__}: {e}"]
    problems += [f"fmpy validate: {p}" for p in found]
    verified.append("fmpy validate: the XML schema and fmpy's rules")
    if run and not problems:
        problems += run_probe(Path(path), role, name_map, verified)
    return problems


def _fields(pattern: str) -> list[str] | str:
    """The placeholder names of a name pattern, or why it is not one."""
    try:
        parsed = [(f, spec, conv) for _, f, spec, conv in Formatter().parse(pattern) if f is not None]
    except ValueError as e:
        return f"is not a valid name pattern ({e}; write a literal brace as {{{{ or }}}})"
    if any(spec or conv for _, spec, conv in parsed):
        return "a placeholder takes no format spec or conversion (write {i}, not {i:02d})"
    return [f for f, _, _ in parsed]


def map_problems(name_map: dict[str, str] | None) -> list[str]:
    """Problems of a name map: every FMU name pattern may use only the placeholders its contract
    name has ({i}, {k}, {j}, {s}); a concrete contract name maps to a concrete FMU name."""
    out = []
    for contract, fmu in (name_map or {}).items():
        own = _fields(contract)
        if isinstance(own, str):
            out.append(f"map: {contract!r}: {own}")
            continue
        if bad := [f for f in own if f not in PLACEHOLDERS]:
            out.append(f"map: {contract!r}: unknown placeholder {{{bad[0]}}} (the contract's "
                       f"are {', '.join('{' + p + '}' for p in PLACEHOLDERS)})")
            continue
        theirs = _fields(fmu)
        if isinstance(theirs, str):
            out.append(f"map: {contract!r} = {fmu!r}: {theirs}")
        elif bad := [f for f in theirs if f not in own]:
            allowed = ", ".join("{" + f + "}" for f in own) or "none (a concrete name)"
            out.append(f"map: {contract!r} = {fmu!r}: placeholder {{{bad[0]}}} is not in the "
                       f"contract name (allowed: {allowed})")
    return out


PROBE_TIMEOUT = 120.0  # s: instantiating, initializing and stepping once; more is a hang


def run_probe(path: Path, role: str, name_map, verified: list[str]) -> list[str]:
    """`probe` in a child process: a crash or a hang of the FMU is a problem, not ours."""
    import json
    import subprocess
    import sys

    args = json.dumps({"path": str(path), "role": role, "map": name_map or {}})
    try:
        r = subprocess.run([sys.executable, "-c", "import sys; from cosim.check import _probe_main; "
                            "sys.exit(_probe_main())", args], capture_output=True, text=True,
                           timeout=PROBE_TIMEOUT)
    except subprocess.TimeoutExpired:
        return [f"running it: no answer within {PROBE_TIMEOUT:g} s (instantiate, initialize, "
                "one step): it hangs"]
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not lines:
        why = f"signal {-r.returncode}" if r.returncode < 0 else f"exit status {r.returncode}"
        tail = (r.stderr.strip().splitlines() or [""])[-1][:300]
        return [f"running it: the FMU crashed the process ({why}){': ' + tail if tail else ''}"]
    result = json.loads(lines[-1])
    verified += result["verified"]
    return result["problems"]


def _probe_main() -> int:
    import json
    import sys

    a = json.loads(sys.argv[1])
    verified: list[str] = []
    problems = probe(Path(a["path"]), a["role"], a["map"] or None, verified)
    print(json.dumps({"problems": problems, "verified": verified}))
    sys.stdout.flush()
    from .fmufile import release_pythonfmu_globals

    release_pythonfmu_globals()
    import os

    os._exit(0)  # no native destructors of the FMU's binary (docs/fmi-tools.md)


def probe(path: Path, role: str, name_map, verified: list[str]) -> list[str]:
    """Open, instantiate, initialize and step the FMU; problems of its behaviour."""
    import numpy as np

    from .errors import CosimError
    from .fmufile import open_fmu
    from .slave import Slave

    try:
        fmu = open_fmu(path, validate=False)
    except CosimError as e:
        return [f"opening it: {e}"]
    verified.append("opened: extracted within the archive limits")
    md = fmu.model_description
    n = detect_slots({v.name for v in md.modelVariables}, ROLES[role], name_map) or DEFAULT_SLOTS[role]

    def name(contract: str, i=None) -> str:
        return fmu_name(contract, i, name_map)

    try:
        with Slave(fmu, "check") as s:
            verified.append("instantiated")
            if role in ("vehicle", "vehicle3d"):
                return _probe_vehicle(s, n, name, verified, np, *_PROBED[role])
            return _probe_track(s, n, name, verified, np, md, *_PROBED[role])
    except CosimError as e:
        return [f"running it: {e}"]
    except Exception as e:  # noqa: BLE001 - an untrusted binary: whatever it raises is its problem
        return [f"running it: {e.__class__.__name__}: {e}"]


# per role: what the probe reads (the position pattern / the loaded slot first, then outputs)
_PROBED = {
    "vehicle": ("wheel", "wheel[{i}].x", ("wheel[{i}].z", "wheel[{i}].v")),
    "vehicle3d": ("wheelset", "wheelset[{i}].x",
                  tuple(f"wheelset[{{i}}].{q}" for q in ("y", "z", "roll", "yaw", "vy", "vz",
                                                         "vroll", "vyaw", "vpitch"))),
    "track": ("contact[{i}].x", "contact[{i}].F", ("contact[{i}].z", "contact[{i}].v")),
    "track3d": ("contact[{k}].{s}.x", "contact[{k}].{s}.F",
                tuple(f"contact[{{k}}].{{s}}.{q}" for q in ("z", "v", "y", "vy", "roll", "vroll"))),
}


def _slotted(name, patterns, n) -> list[str]:
    """The FMU's names of the patterns at every binding, pattern by pattern."""
    return [name(p, b) for p in patterns for b in bindings(p, n)]


def _probe_vehicle(s, n, name, verified, np, noun, position, outputs) -> list[str]:
    V, x0, dt = 10.0, 50.0, 1e-4
    s.set_values({name("speed"): V, name("x_start"): x0})
    s.setup(0.0)
    s.enter_initialization()
    s.exit_initialization()
    verified.append("initialized (speed = 10 m/s, x_start = 50 m)")
    xs = _slotted(name, [position], n)
    outs = xs + _slotted(name, outputs, n)
    before = s.get_real(xs)
    s.do_step(0.0, dt)
    after, values = s.get_real(xs), s.get_real(outs)
    problems = []
    if not np.all(np.isfinite(values)):
        problems.append(f"after one step some {noun} outputs are not finite: " + ", ".join(
            o for o, v in zip(outs, values) if not np.isfinite(v)))
    if abs(before[0] - x0) > 1e-6:
        problems.append(f"{noun}[1].x = {before[0]:g} m at t = 0, the contract needs x_start = "
                        f"{x0:g} m (are value references swapped?)")
    if n > 1 and not np.all(np.diff(before) < 0):
        problems.append(f"{noun} positions at t = 0 {before.tolist()}: {noun} 1 must lead and "
                        f"every next {noun} be behind it")
    moved = after - before
    if not np.allclose(moved, V * dt, rtol=1e-6, atol=1e-9):
        problems.append(f"{noun}s moved {moved.tolist()} m in {dt:g} s at {V:g} m/s, expected "
                        f"{V * dt:g} m (is speed a parameter in m/s, are references swapped?)")
    verified.append(f"stepped once: {noun} 1 at x_start, the others behind, all moving at the "
                    "speed, finite outputs")
    return problems


def _probe_track(s, n, name, verified, np, md, position, load, outputs) -> list[str]:
    from .errors import CosimError

    names = {v.name for v in md.modelVariables}
    length = float(s.get_real(["length"])[0]) if "length" in names else None
    x = 0.5 * length if length else 0.0
    F = 1e5 if length else 0.0
    inputs = dict.fromkeys(_slotted(name, [position], n), x)
    inputs[name(load, bindings(load, 1)[0])] = F   # slot 1 (the left rail in 3D)
    s.set_values(inputs)
    s.setup(0.0)
    s.enter_initialization()
    s.exit_initialization()
    verified.append("initialized" + (f" with 100 kN at x = {x:g} m" if F else " unloaded"))
    outs = _slotted(name, outputs, n)
    problems = []
    dt = 1e-4
    if s.can_rollback:
        s.save_state()
    s.do_step(0.0, dt)
    first = s.get_real(outs).copy()
    if not np.all(np.isfinite(first)):
        problems.append("after one step some contact outputs are not finite: " + ", ".join(
            o for o, v in zip(outs, first) if not np.isfinite(v)))
    if F and not first[0] > 0:
        problems.append(f"{outs[0]} = {first[0]:g} m under a 100 kN load: the rail must move "
                        "down (z positive downward; are value references swapped?)")
    verified.append("stepped once: finite rail responses" + (", loaded rail moves down" if F else ""))
    if s.can_rollback:
        try:
            s.restore_state()
            s.do_step(0.0, dt)
            again = s.get_real(outs)
        except CosimError as e:
            return problems + [f"canGetAndSetFMUstate: the step after restoring a saved state "
                               f"failed (the state is not really restored): {e}"]
        if not np.array_equal(first, again):
            problems.append("canGetAndSetFMUstate: a restored state does not repeat the step "
                            f"({outs[0]}: {first[0]:.9g} then {again[0]:.9g}); the iterative "
                            "scheme needs an exact rollback")
        verified.append("state restored and the step repeated exactly")
    return problems


def check_model_description(md, role: str, name_map: dict[str, str] | None = None) -> list[str]:
    """`check_fmu` on an already-read fmpy ModelDescription."""
    contract = ROLES[role]
    variables = {v.name: v for v in md.modelVariables}
    outputs = {id(u.variable): u for u in md.outputs}
    n = detect_slots(set(variables), contract, name_map) or DEFAULT_SLOTS[role]
    problems = []
    for var in contract:
        allowed = {fmu_name(p, b, name_map) for p in var.feedthrough for b in bindings(p, n)}
        for b in var.bindings(n):
            contract_name = var.name.format(**b)
            name = fmu_name(var.name, b, name_map)
            label = contract_name if name == contract_name else f"{contract_name} (as {name!r})"
            v = variables.get(name)
            if v is None:
                if var.required:
                    problems.append(f"missing {var.causality} {label} [{var.unit}]: {var.meaning}")
                continue
            problems += _check_variable(v, var, label, md)
            if var.causality == "output":
                problems += _check_feedthrough(v, label, outputs, allowed)
    problems += _shared_references(contract, n, name_map, variables)
    cs = md.coSimulation
    for flag in REQUIRED_FLAGS[role]:
        if cs is not None and not getattr(cs, flag, False):
            problems.append(f'capability {flag}="false": the iterative coupling scheme needs it '
                            "(and the FMU must really restore its whole state)")
    return problems


def _shared_references(contract, n, name_map, variables) -> list[str]:
    """Two contract variables of one type with one value reference would read each other."""
    seen: dict[tuple, str] = {}
    problems = []
    for var in contract:
        for b in var.bindings(n):
            v = variables.get(fmu_name(var.name, b, name_map))
            if v is None:
                continue
            key = (v.type, v.valueReference)
            if key in seen and seen[key] != v.name:
                problems.append(f"{v.name} and {seen[key]} share value reference "
                                f"{v.valueReference}: they would read and write each other")
            seen.setdefault(key, v.name)
    return problems


def _check_variable(v, var: Var, label: str, md) -> list[str]:
    problems = []
    if v.type != "Real":
        problems.append(f"{label} is {v.type}, the contract needs Real")
    if v.causality != var.causality:
        problems.append(f'{label} has causality="{v.causality}", the contract needs "{var.causality}"')
    if v.variability not in _VARIABILITY[var.causality]:
        allowed = " or ".join(sorted(_VARIABILITY[var.causality]))
        problems.append(f'{label} has variability="{v.variability}", the contract needs {allowed}')
    unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
    if unit is None:
        problems.append(f"{label} has no unit, the contract needs [{var.unit}]")
    elif not _same_unit(unit, var.unit, md):
        problems.append(f"{label} has unit [{unit}], the contract needs [{var.unit}]")
    return problems


def _same_unit(unit: str, wanted: str, md) -> bool:
    """Same name, or a unit definition with the same SI exponents and no factor/offset."""
    if unit == wanted:
        return True
    from .modeldescription import BASE_UNITS

    for u in md.unitDefinitions:
        if u.name == unit and u.baseUnit is not None and wanted in BASE_UNITS:
            b = u.baseUnit
            exps = {k: int(getattr(b, k) or 0) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
            want = {k: BASE_UNITS[wanted].get(k, 0) for k in exps}
            factor = float(b.factor if b.factor is not None else 1.0)
            offset = float(b.offset if b.offset is not None else 0.0)
            return exps == want and factor == 1.0 and offset == 0.0
    return False


def _check_feedthrough(v, label: str, outputs: dict, allowed: set[str] = frozenset()) -> list[str]:
    """The coupling needs outputs that do not depend directly on inputs of the same step
    (`allowed`: the inputs a prediction output may depend on; it must declare them)."""
    unknown = outputs.get(id(v))
    if unknown is None:
        return [f"{label} is not listed in ModelStructure/Outputs"]
    if allowed:
        if unknown.dependencies is None:
            return [f"{label}: ModelStructure/Outputs declares no dependencies (= may depend on "
                    "every input); the contract allows direct feedthrough from the load "
                    "positions only and needs it declared"]
        other = [d.name for d in unknown.dependencies
                 if d.causality == "input" and d.name not in allowed]
        if other:
            return [f"{label} depends directly on input(s) {', '.join(other)}; the contract "
                    "allows direct feedthrough from the load positions (.x, .e) only"]
        return []
    if unknown.dependencies is None:
        return [f'{label}: ModelStructure/Outputs declares no dependencies (= may depend on every '
                'input); the contract needs no direct feedthrough: dependencies=""']
    inputs = [d.name for d in unknown.dependencies if d.causality == "input"]
    if inputs:
        return [f"{label} depends directly on input(s) {', '.join(inputs)}; the contract needs "
                "no direct feedthrough"]
    return []


def format_report(problems: list[str], title: str | None = None,
                  verified: list[str] | None = None) -> str:
    """Human-readable verdict: 'OK' line, or one line per problem; then what was verified."""
    head = f"{title}: " if title else ""
    if not problems:
        lines = [f"{head}OK, honours the interface contract"]
    else:
        lines = [f"{head}{len(problems)} problem(s):"] + [f"  - {p}" for p in problems]
    if verified:
        lines += ["verified:"] + [f"  + {v}" for v in verified]
    return "\n".join(lines)

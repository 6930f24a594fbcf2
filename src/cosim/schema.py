"""The one schema engine: every scenario table is declared with `Key`s and checked here.

A schema is a tree of types (`Number`, `Integer`, `Text`, `Choice`, `Flag`, `Array`, `Pair`,
`Table`, `Tables`, `Either`, `Scalar`). `Type.check(value, path, report, ctx)` returns the
cleaned value (defaults filled in, numbers as float) or `INVALID`, and appends every problem
to `report` in the project's one shape:

    "<key path> = <value>: <rule>"    a value breaks a rule
    "<key path>: <rule>"              a key is unknown or missing

Checking never stops at the first problem: a bad value is replaced by its key's default so
that later rules (and later stages: the FMU probes) still run and add theirs. A table's
cross-key rules (`Table.checks`) see which keys were bad and skip rules that use them.

Adding a key is one `Key(...)` line in its table; the docs (docs/scenario.md) are generated
from the same objects by `markdown`. Tables whose contents another component validates in
depth (e.g. a layout the track FMU checks) are declared as a `Table` with `extra=` (open keys
of a checked value type): they are type-checked here and passed through.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable


class _Sentinel:
    def __init__(self, name):
        self.name = name

    def __repr__(self):
        return self.name


REQUIRED = _Sentinel("REQUIRED")  # a Key default: the key must be given
INVALID = _Sentinel("INVALID")  # a check's result: the value broke a rule (reported)
MAX_DEPTH = 32  # nesting of arrays/tables in a scenario value: deeper is refused, not recursed
_REPR_MAX = 80  # characters of a value shown in a message (binary junk, huge arrays)


def show(value) -> str:
    """repr of a value for a message, shortened."""
    try:
        text = repr(value)
    except RecursionError:  # pragma: no cover - TOML values cannot be self-referential
        text = f"<{type(value).__name__}>"
    if len(text) <= _REPR_MAX:
        return text
    close = {"[": "]", "{": "}", "(": ")"}.get(text[0], "")  # a dict shortened ends in "}"
    return text[: _REPR_MAX - 5] + " ..." + close


def problem(path: str, value, rule: str) -> str:
    """The one message shape: key path, value and rule."""
    return f"{path} = {show(value)}: {rule}"


def join(path: str, key) -> str:
    """Key path of `key` inside `path`; ints are array indices; odd names are quoted (TOML)."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    name = key if re.fullmatch(r"[A-Za-z0-9_-]+", str(key)) else '"' + str(key).replace('"', '\\"') + '"'
    return f"{path}.{name}" if path else name


@dataclass
class Report:
    """Problems (the scenario cannot run) and warnings (it can, but something looks wrong)."""

    problems: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def bad(self, path: str, value, rule: str) -> _Sentinel:
        self.problems.append(problem(path, value, rule))
        return INVALID

    def key(self, path: str, rule: str) -> None:
        self.problems.append(f"{path}: {rule}")

    def warn(self, path: str, value, rule: str) -> None:
        self.warnings.append(problem(path, value, rule))


# --- rules: (predicate, text); text is what the value must satisfy -------------------------
@dataclass(frozen=True)
class Rule:
    ok: Callable[[Any], bool]
    text: str


def gt(a):
    return Rule(lambda v: v > a, f"must be > {a:g}")


def ge(a):
    return Rule(lambda v: v >= a, f"must be >= {a:g}")


def le(a):
    return Rule(lambda v: v <= a, f"must be <= {a:g}")


def between(a, b, text=None):
    return Rule(lambda v: a <= v <= b, text or f"must be in [{a:g}, {b:g}]")


positive, non_negative, at_least_one = gt(0), ge(0), ge(1)
unit_interval = Rule(lambda v: 0 < v <= 1, "must be in (0, 1]")


# --- types -----------------------------------------------------------------------------------
class Type:
    """A value type: `check` cleans and validates, `name` is how the docs call it."""

    name = "a value"

    def check(self, value, path: str, report: Report, ctx=None):  # pragma: no cover - abstract
        raise NotImplementedError

    def doc_extra(self) -> str:
        return ""


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit and unit != "1" else ""


@dataclass
class Number(Type):
    """A finite real number (an integer is accepted and becomes a float)."""

    unit: str = ""
    rules: tuple = ()
    warn: tuple = ()  # plausibility: a value breaking one is used, with a warning
    name = "a number"

    def check(self, value, path, report, ctx=None):
        if not _is_number(value):
            first = " " + self.rules[0].text.removeprefix("must be ") if self.rules else ""
            return report.bad(path, value, f"must be a number{first}{_unit(self.unit)}")
        try:
            v = float(value)
        except OverflowError:  # a huge TOML integer
            return report.bad(path, value, "must be a finite number")
        if not math.isfinite(v):
            return report.bad(path, value, "must be finite")
        for r in self.rules:
            if not r.ok(v):
                return report.bad(path, value, r.text + _unit(self.unit))
        for r in self.warn:
            if not r.ok(v):
                report.warn(path, value, r.text)
        return v


@dataclass
class Integer(Type):
    """An integer (not a bool, not 2.0)."""

    rules: tuple = ()
    name = "an integer"

    def check(self, value, path, report, ctx=None):
        is_int = isinstance(value, int) and not isinstance(value, bool)
        for r in self.rules if is_int else ():
            if not r.ok(value):
                return report.bad(path, value, r.text.replace("must be", "must be an integer", 1))
        if not is_int:
            return report.bad(path, value, "must be an integer" + (
                " " + self.rules[0].text.removeprefix("must be ") if self.rules else ""))
        return value


@dataclass
class Text(Type):
    """A string; `non_empty` refuses ""."""

    non_empty: bool = False
    what: str = ""
    name = "a string"

    def check(self, value, path, report, ctx=None):
        if not isinstance(value, str) or (self.non_empty and not value):
            return report.bad(path, value, "must be a non-empty string" if self.non_empty
                              else "must be a string" + (f" ({self.what})" if self.what else ""))
        if "\x00" in value:
            return report.bad(path, value, "must not contain a NUL character")
        return value


@dataclass
class Choice(Type):
    """One of a fixed set of strings."""

    options: tuple
    text: str = ""
    name = "a string"

    def check(self, value, path, report, ctx=None):
        if not isinstance(value, str) or value not in self.options:
            return report.bad(path, value, f"must be one of {self.text or ', '.join(self.options)}")
        return value

    def doc_extra(self):
        return f" (one of {self.text or ', '.join(self.options)})"


@dataclass
class Flag(Type):
    name = "true or false"

    def check(self, value, path, report, ctx=None):
        if not isinstance(value, bool):
            return report.bad(path, value, "must be true or false")
        return value


@dataclass
class Scalar(Type):
    """A number, integer, bool or string (an FMU parameter value); kept as given."""

    name = "a number, string or true/false"

    def check(self, value, path, report, ctx=None):
        if isinstance(value, float) and not math.isfinite(value):
            return report.bad(path, value, "must be finite")
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 2**31:
            return report.bad(path, value, "an integer must fit in 32 bits (FMI Integer)")
        if isinstance(value, str):
            return Text().check(value, path, report)
        if not isinstance(value, (bool, int, float)):
            return report.bad(path, value, "must be a number, a string or true/false")
        return value


@dataclass
class Array(Type):
    """An array whose items have one type; `max_len` guards against absurd sizes."""

    item: Type
    max_len: int | None = None
    min_len: int = 0
    name = "an array"

    def check(self, value, path, report, ctx=None):
        if not isinstance(value, list) or len(value) < self.min_len:
            return report.bad(path, value, f"must be an array of {_plural(self.item)}"
                              + (f" (at least {self.min_len})" if self.min_len else ""))
        if self.max_len is not None and len(value) > self.max_len:
            return report.bad(path, f"<{len(value)} items>", f"at most {self.max_len} items")
        out, ok = [], True
        for i, v in enumerate(value):
            c = self.item.check(v, join(path, i), report, ctx)
            ok &= c is not INVALID
            out.append(c)
        return out if ok else INVALID


def _plural(t: Type) -> str:
    return {"a number": "numbers", "an integer": "integers", "a string": "strings",
            "a table": "tables"}.get(t.name, "values")


@dataclass
class Pair(Type):
    """[min, max] with min < max (a range, e.g. of positions or wavelengths)."""

    unit: str = ""
    min_positive: bool = False
    name = "an array [min, max]"

    def check(self, value, path, report, ctx=None):
        ok = (isinstance(value, list) and len(value) == 2 and all(_is_number(a) for a in value)
              and all(math.isfinite(float(a)) for a in value) and value[0] < value[1]
              and (not self.min_positive or value[0] > 0))
        if not ok:
            return report.bad(path, value, "must be [min, max] with min < max"
                              + (" and min > 0" if self.min_positive else "") + _unit(self.unit))
        return [float(value[0]), float(value[1])]


@dataclass
class Either(Type):
    """The first of `types` the value satisfies; one problem (`text`) if none."""

    types: tuple
    text: str
    name: str = "a value"

    def check(self, value, path, report, ctx=None):
        for t in self.types:
            trial = Report()
            v = t.check(value, path, trial, ctx)
            if v is not INVALID and not trial.problems:  # a table reports, then returns defaults
                return v
        return report.bad(path, value, self.text)


@dataclass(frozen=True)
class Key:
    """One key of a table: type, default (REQUIRED = must be given, None = optional), docs."""

    name: str
    type: Type
    default: Any = None
    unit: str = ""
    doc: str = ""


@dataclass
class Table(Type):
    """A table with known `keys`; `extra` (a Type) admits any other key of that value type.

    checks: functions of a `Checked` table for rules across keys (and rules that need `ctx`).
    noun: how the docs and messages call a key ("section" at the top level).
    key_check: extra rule for the names of open keys (returns the rule broken or None).
    """

    keys: list[Key] = field(default_factory=list)
    extra: Type | None = None
    checks: tuple = ()
    noun: str = "key"
    key_check: Callable[[str], str | None] | None = None
    name = "a table"

    def __post_init__(self):
        self.by_name = {k.name: k for k in self.keys}

    def check(self, value, path, report, ctx=None):
        if not isinstance(value, dict):
            return report.bad(path or "scenario", value, "must be a table")
        out, bad = {}, set()
        for name, v in value.items():
            if name in self.by_name:
                continue
            if self.extra is None:
                known = ", ".join(self.by_name) or "none"
                report.key(join(path, name), f"unknown {self.noun} (known: {known})")
                continue
            if self.key_check and (rule := self.key_check(name)):
                report.key(join(path, name), rule)
                continue
            if _depth(v) > MAX_DEPTH:
                report.bad(join(path, name), "<deeply nested>", f"nested deeper than {MAX_DEPTH}")
                continue
            c = self.extra.check(v, join(path, name), report, ctx)
            if c is not INVALID:
                out[name] = c
        for k in self.keys:
            p = join(path, k.name)
            if value.get(k.name) is None:  # absent (None: the Python API's "not given")
                if k.default is REQUIRED:
                    report.key(p, "missing (required)")
                    bad.add(k.name)
                out[k.name] = _default(k)
                continue
            v = value[k.name]
            if _depth(v) > MAX_DEPTH:
                c = report.bad(p, "<deeply nested>", f"nested deeper than {MAX_DEPTH}")
            else:
                c = k.type.check(v, p, report, ctx)
            if c is INVALID:
                bad.add(k.name)
                out[k.name] = _default(k)
            else:
                out[k.name] = c
        if self.checks:
            c = Checked(out, set(value), bad, path, report, ctx)
            for rule in self.checks:
                rule(c)
        return out


@dataclass
class Checked:
    """A table after its keys were checked, as its cross-key rules see it.

    values: every key's value (defaults filled in; a bad key has its default);
    given: the names the table wrote; bad: the names that failed their own check.
    """

    values: dict
    given: set
    bad: set
    path: str
    report: Report
    ctx: Any = None

    def __getitem__(self, name):
        return self.values[name]

    def ok(self, *names) -> bool:
        """Every named key passed its own check (a rule using it can run)."""
        return not any(n in self.bad for n in names)

    def fail(self, name: str, value, rule: str) -> None:
        self.bad.add(name)
        self.report.bad(join(self.path, name), value, rule)

    def fail_key(self, name: str, rule: str) -> None:
        self.bad.add(name)
        self.report.key(join(self.path, name), rule)

    def warn(self, name: str, value, rule: str) -> None:
        self.report.warn(join(self.path, name), value, rule)


@dataclass
class Tables(Type):
    """An array of tables (`[[name]]`); a single table is accepted as a one-entry array."""

    table: Table
    max_len: int | None = None
    name = "an array of tables"

    def check(self, value, path, report, ctx=None):
        items = [(path, value)] if isinstance(value, dict) else \
            [(join(path, i), v) for i, v in enumerate(value)] if isinstance(value, list) else None
        if items is None:
            return report.bad(path, value, f"must be an array of tables ([[{path}]])")
        if self.max_len is not None and len(items) > self.max_len:
            return report.bad(path, f"<{len(items)} tables>", f"at most {self.max_len} entries")
        out = []
        for p, v in items:
            n0 = len(report.problems)
            c = self.table.check(v, p, report, ctx)
            out.append((p, c, len(report.problems) == n0 and c is not INVALID))
        return out


def _default(k: Key):
    """A key's default as a fresh value (a table's default with its own defaults filled in)."""
    if k.default is REQUIRED:
        return None
    if isinstance(k.type, Table) and isinstance(k.default, dict):
        return k.type.check(k.default, k.name, Report())
    v = k.default
    return dict(v) if isinstance(v, dict) else list(v) if isinstance(v, list) else v


def _depth(v, limit=MAX_DEPTH + 1) -> int:
    """Nesting depth of arrays/tables (stops counting past `limit`; iterative, no recursion)."""
    stack, deepest = [(v, 0)], 0
    while stack:
        x, d = stack.pop()
        if d > limit:
            return d
        deepest = max(deepest, d)
        if isinstance(x, dict):
            stack.extend((y, d + 1) for y in x.values())
        elif isinstance(x, list):
            stack.extend((y, d + 1) for y in x)
    return deepest


# --- docs ------------------------------------------------------------------------------------
def markdown(table: Table, prefix: str = "", skip: tuple = ()) -> str:
    """Markdown key tables of `table`'s sections (each a Table or Tables); nested tables follow."""
    lines: list[str] = []
    for k in table.keys:
        if k.name in skip:
            continue
        t = k.type
        inner, head = (t.table, f"[[{prefix}{k.name}]]") if isinstance(t, Tables) else \
            (t, f"[{prefix}{k.name}]") if isinstance(t, Table) and t.keys else (None, None)
        if inner is None:
            continue
        lines += [f"### `{head}`", "", "| key | type | default | unit | meaning |",
                  "|---|---|---|---|---|"]
        for sub in inner.keys:
            if sub.default is REQUIRED:
                default = "required"
            else:
                default = "—" if sub.default is None else f"`{sub.default!r}`".replace("|", "\\|")
            lines.append(f"| `{sub.name}` | {sub.type.name} | {default} | {sub.unit or '—'} "
                         f"| {sub.doc}{sub.type.doc_extra()} |")
        lines.append("")
        nested = markdown(inner, f"{prefix}{k.name}.")
        if nested:
            lines.append(nested)
    return "\n".join(lines)

"""Post-process pythonfmu's modelDescription.xml so the FMU passes `fmpy validate`.

pythonfmu writes a model description that is incomplete for FMI 2.0: no
`ModelStructure/InitialUnknowns`, no `dependencies`, no units. `postprocess` rewrites it
in place inside the `.fmu`:

- every Real variable gets the `unit` written at the end of its description in square
  brackets ("rail displacement under the load [m]"), and `UnitDefinitions` declare each
  unit used with its SI base-unit exponents (BASE_UNITS);
- `ModelStructure/Outputs` lists every output with `dependencies=""`: the project's FMUs
  compute outputs at the end of a step, so no output depends directly on an input. An FMU
  with direct feedthrough (the contact FMU) declares its outputs' dependencies itself (its
  facade writes them into pythonfmu's `Outputs`); declared dependencies are kept;
- `ModelStructure/InitialUnknowns` lists the outputs and calculated parameters FMI
  requires there. They carry no `dependencies` attribute (= "may depend on every known"):
  an initial output such as `wheel[1].z` really depends on parameters and on `z_init`;
- a `DefaultExperiment` with a step size (1e-4 s unless the FMU already declares one);
- `initial`/`start`/`variability` combinations FMI forbids but pythonfmu lets through are
  repaired (see `_repair_variable`); what cannot be repaired is an error.

The result is validated with fmpy; any remaining problem is an FMUError, so a built FMU
either validates or the build fails. With `role` the FMU is also checked against the
interface contract (`cosim.check`).
"""
from __future__ import annotations

import os
import re
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .errors import FMUError

DEFAULT_STEP_SIZE = 1e-4  # [s], the project's usual macro step

# SI base-unit exponents of every unit string the project uses (COMMON/DESIGN conventions).
BASE_UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "m": {"m": 1},
    "m2": {"m": 2},
    "m3": {"m": 3},
    "m4": {"m": 4},
    "1/m": {"m": -1},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1},
    "kg/m": {"kg": 1, "m": -1},
    "kg/m3": {"kg": 1, "m": -3},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "N/m": {"kg": 1, "s": -2},
    "m/N": {"kg": -1, "s": 2},
    "N.s/m": {"kg": 1, "s": -1},
    "N/m2": {"kg": 1, "m": -1, "s": -2},
    "N.s/m2": {"kg": 1, "m": -1, "s": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
}

_UNIT_AT_END = re.compile(r"\[([^\[\]]+)\]\s*$")
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
# Order of the children of <fmiModelDescription> required by the FMI 2.0 schema.
_ROOT_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
               "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables",
               "ModelStructure")


def unit_of(description: str | None) -> str | None:
    """The unit written in square brackets at the end of a description, else None."""
    m = _UNIT_AT_END.search(description or "")
    return m.group(1).strip() if m else None


def postprocess(fmu: Path, role: str | None = None) -> None:
    """Rewrite `fmu`'s modelDescription.xml in place (idempotent); FMUError on problems."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    rewrite(root, fmu.name)
    xml = _serialize(root)
    _replace_member(fmu, "modelDescription.xml", xml)

    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    if problems:
        raise FMUError(f"{fmu.name}: model description still invalid after post-processing:\n"
                       + "\n".join(f"  - {p}" for p in problems))
    if role is not None:
        from .check import check_fmu

        problems = check_fmu(fmu, role)
        if problems:
            raise FMUError(f"{fmu.name} does not honour the {role} contract:\n"
                           + "\n".join(f"  - {p}" for p in problems))


def rewrite(root: ET.Element, fmu_name: str = "FMU") -> None:
    """Apply every fix to the parsed <fmiModelDescription> element (in place)."""
    variables = root.find("ModelVariables")
    if variables is None:
        raise FMUError(f"{fmu_name}: modelDescription.xml has no ModelVariables")
    svs = list(variables.findall("ScalarVariable"))
    problems: list[str] = []
    units_used: list[str] = []
    for sv in svs:
        problems += _repair_variable(sv)
        unit = _assign_unit(sv, problems)
        if unit and unit not in units_used:
            units_used.append(unit)
    if problems:
        raise FMUError(f"{fmu_name}: cannot post-process the model description:\n"
                       + "\n".join(f"  - {p}" for p in problems))
    _set_unit_definitions(root, units_used)
    _set_default_experiment(root)
    _set_model_structure(root, svs)
    _set_capabilities(root)
    _order_children(root)


def _value_element(sv: ET.Element) -> ET.Element:
    for child in sv:
        if child.tag in _TYPES:
            return child
    raise FMUError(f"variable {sv.get('name')!r} has no type element")


def _repair_variable(sv: ET.Element) -> list[str]:
    """Fix the causality/variability/initial/start combinations pythonfmu gets wrong."""
    name = sv.get("name")
    value = _value_element(sv)
    causality = sv.get("causality", "local")
    variability = sv.get("variability")
    initial = sv.get("initial")
    # FMI 2.0 defaults variability to "continuous", which only Real variables may have.
    if value.tag != "Real" and variability in (None, "continuous"):
        sv.set("variability", "discrete" if causality in ("input", "output", "local") else "fixed")
    if causality == "calculatedParameter":
        if initial == "exact":  # illegal for a calculated parameter; "approx" keeps the guess
            sv.set("initial", "approx")
        elif initial in (None, "calculated"):
            value.attrib.pop("start", None)  # initial="calculated" must not carry a start
    if causality == "output" and initial in (None, "calculated"):
        value.attrib.pop("start", None)
    problems = []
    if causality == "output" and sv.get("variability") in ("fixed", "tunable"):
        problems.append(f'{name}: an output cannot have variability="{sv.get("variability")}" '
                        '(use causality="calculatedParameter")')
    if causality == "parameter" and value.get("start") is None:
        problems.append(f"{name}: a parameter needs a start value")
    return problems


def _assign_unit(sv: ET.Element, problems: list[str]) -> str | None:
    value = _value_element(sv)
    if value.tag != "Real":
        return None
    name, description = sv.get("name"), sv.get("description")
    unit = unit_of(description)
    if unit is None:
        problems.append(f"{name}: Real variable without a unit; its description must end with "
                        f"the unit in square brackets, e.g. '... [m]' (description: {description!r})")
        return None
    if unit not in BASE_UNITS:
        problems.append(f"{name}: unknown unit {unit!r}; known: {', '.join(BASE_UNITS)}")
        return None
    value.set("unit", unit)
    return unit


def _set_unit_definitions(root: ET.Element, units: list[str]) -> None:
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if not units:
        return
    defs = ET.SubElement(root, "UnitDefinitions")
    for unit in sorted(units):
        u = ET.SubElement(defs, "Unit", name=unit)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in BASE_UNITS[unit].items()})


def _set_default_experiment(root: ET.Element) -> None:
    exp = root.find("DefaultExperiment")
    if exp is None:
        exp = ET.SubElement(root, "DefaultExperiment")
    if exp.get("stepSize") is None:
        exp.set("stepSize", repr(DEFAULT_STEP_SIZE))
    exp.attrib.setdefault("startTime", "0.0")


def _set_model_structure(root: ET.Element, svs: list[ET.Element]) -> None:
    declared = {}  # output index -> dependencies the FMU's facade declared (direct feedthrough)
    for old in root.findall("ModelStructure"):
        for unknown in old.findall("Outputs/Unknown"):
            if unknown.get("dependencies") is not None:
                declared[unknown.get("index")] = unknown.get("dependencies")
        root.remove(old)
    structure = ET.SubElement(root, "ModelStructure")
    outputs, initial_unknowns = [], []
    for index, sv in enumerate(svs, start=1):
        causality = sv.get("causality", "local")
        initial = sv.get("initial")
        if causality == "output":
            outputs.append(index)
            if initial in (None, "approx", "calculated"):
                initial_unknowns.append(index)
        elif causality == "calculatedParameter":
            initial_unknowns.append(index)
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for index in outputs:
            ET.SubElement(node, "Unknown", index=str(index),
                          dependencies=declared.get(str(index), ""))
    if initial_unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for index in initial_unknowns:
            ET.SubElement(node, "Unknown", index=str(index))


def _set_capabilities(root: ET.Element) -> None:
    """Declare what the pythonfmu runtime really does (see docs/fmi-tools.md)."""
    cs = root.find("CoSimulation")
    if cs is None:
        raise FMUError("the model description has no CoSimulation element")
    # The FMU is Python code run by an installed Python interpreter: an external tool.
    cs.set("needsExecutionTool", "true")
    # Inputs are held constant over a step; no input derivatives are used.
    cs.set("canInterpolateInputs", "false")
    cs.set("maxOutputDerivativeOrder", "0")
    cs.set("canRunAsynchronuously", "false")
    cs.attrib.setdefault("canHandleVariableCommunicationStepSize", "true")
    cs.set("providesDirectionalDerivative", "false")


def _order_children(root: ET.Element) -> None:
    children = list(root)
    for child in children:
        root.remove(child)
    rank = {tag: i for i, tag in enumerate(_ROOT_ORDER)}
    for child in sorted(children, key=lambda c: rank.get(c.tag, len(rank))):
        root.append(child)


def _serialize(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _replace_member(fmu: Path, member: str, data: bytes) -> None:
    """Rewrite the zip with `member` replaced, atomically (temp file + rename)."""
    fd, tmp = tempfile.mkstemp(suffix=".fmu", dir=fmu.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
            for info in src.infolist():
                dst.writestr(info, data if info.filename == member else src.read(info))
        os.replace(tmp, fmu)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise

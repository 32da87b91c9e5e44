"""Post-processing of the `modelDescription.xml` that pythonfmu writes (ERRATA F1).

pythonfmu 0.7.0 writes neither units, bounds nor `InitialUnknowns`. The variable table of the
FMU (its `interface.py`) is the single source of those; this module writes them into the XML.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Sequence

from fmus.common.interface import UNITS, Variable, by_name

_BASE_UNIT_KEYS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")


def _fmt(x: float) -> str:
    return f"{x:.16g}"


def annotate(xml_text: bytes, variables: Sequence[Variable], model_description: str) -> bytes:
    """Return the model description with units, bounds, descriptions and InitialUnknowns."""
    root = ET.fromstring(xml_text)
    root.set("description", model_description)
    table = by_name(variables)

    scalars = root.find("ModelVariables").findall("ScalarVariable")
    names = [sv.get("name") for sv in scalars]
    if names != [v.name for v in variables]:
        missing = set(table) ^ set(names)
        raise ValueError(f"model description and variable table disagree: {sorted(missing)}")

    used_units = []
    for sv in scalars:
        v = table[sv.get("name")]
        sv.set("description", v.description)
        typed = sv[0]
        if v.kind == "Real" and v.unit:
            typed.set("unit", v.unit)
            if v.unit not in used_units:
                used_units.append(v.unit)
        lo = v.min if v.min is not None or v.limit is None else -v.limit
        hi = v.max if v.max is not None or v.limit is None else v.limit
        if lo is not None:
            typed.set("min", _fmt(lo) if v.kind == "Real" else str(int(lo)))
        if hi is not None:
            typed.set("max", _fmt(hi) if v.kind == "Real" else str(int(hi)))

    _insert_unit_definitions(root, used_units)
    _write_initial_unknowns(root, scalars)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _insert_unit_definitions(root: ET.Element, units: list[str]) -> None:
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if not units:
        return
    defs = ET.Element("UnitDefinitions")
    for name in units:
        unit = ET.SubElement(defs, "Unit", name=name)
        exps = UNITS[name]
        base = {k: (_fmt(exps[k]) if k in ("factor", "offset") else str(int(exps[k])))
                for k in _BASE_UNIT_KEYS if k in exps}
        ET.SubElement(unit, "BaseUnit", base)
    # FMI 2.0 schema order: ModelExchange?, CoSimulation?, UnitDefinitions?, TypeDefinitions?, ...
    position = max(i for i, child in enumerate(root) if child.tag in ("ModelExchange", "CoSimulation"))
    root.insert(position + 1, defs)


def _write_initial_unknowns(root: ET.Element, scalars: list[ET.Element]) -> None:
    """Outputs (initial = calculated by default) are the initial unknowns of a co-simulation FMU."""
    structure = root.find("ModelStructure")
    for old in structure.findall("InitialUnknowns"):
        structure.remove(old)
    outputs = [str(i + 1) for i, sv in enumerate(scalars) if sv.get("causality") == "output"]
    if outputs:
        unknowns = ET.SubElement(structure, "InitialUnknowns")
        for index in outputs:
            ET.SubElement(unknowns, "Unknown", index=index)

"""Scenario files: a system of FMUs as data (TOML), read into typed records and checked.

Checking happens before anything runs and against the FMUs' own model descriptions, so a typo in
a variable name, an input connected twice or a unit mismatch is a one-line error naming the file
and the key, with a did-you-mean where one fits.
"""
from __future__ import annotations

import difflib
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from cosim.signals import Reference

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"
TOP_KEYS = {"base", "name", "description", "stop_time", "seed", "fmus", "init_order", "connections",
            "references", "events", "cases", "record", "analysis", "scheme"}
SCHEMES = ("gauss-seidel", "jacobi")
SIGNALS_MODEL = "Signals"   # its outputs take the unit of the input they drive
INSTANCE_KEYS = {"fmu", "step", "parameters"}


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the file and the key."""


@dataclass(frozen=True)
class Instance:
    name: str
    fmu: str          # a model name of this project (e.g. "RigidBody") or a path to an .fmu
    step: float       # communication step, s
    parameters: dict


@dataclass(frozen=True)
class Event:
    time: float
    target: str       # "instance.variable" (an unconnected input)
    value: float


@dataclass(frozen=True)
class Case:
    name: str
    description: str
    parameters: dict  # "instance.variable" -> value


@dataclass
class Scenario:
    name: str
    path: Path
    description: str
    stop_time: float
    seed: int | None
    instances: list[Instance]
    connections: list[tuple[str, str]]
    references: list[Reference]
    events: list[Event]
    cases: list[Case]
    record: list[str] = field(default_factory=list)
    record_step: float | None = None
    analysis: dict = field(default_factory=dict)
    init_order: list[str] = field(default_factory=list)  # default: the order of [fmus]
    scheme: str = "gauss-seidel"

    def instance(self, name: str) -> Instance:
        return next(i for i in self.instances if i.name == name)

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise ScenarioError(f"{self.path}: no case {name!r}{_suggest(name, [c.name for c in self.cases])}; "
                            f"cases: {', '.join(c.name for c in self.cases)}")


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def resolve_path(name_or_path: str | Path) -> Path:
    """A shipped scenario name (`paper_simulation`) or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"{p}: scenario file does not exist")
        return p
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if shipped.is_file():
        return shipped
    names = sorted(x.stem for x in SCENARIO_DIR.glob("*.toml"))
    raise ScenarioError(f"no scenario {str(name_or_path)!r}{_suggest(str(name_or_path), names)}; "
                        f"shipped: {', '.join(names)}; or give a path to a .toml file")


def shipped_names() -> list[str]:
    return sorted(x.stem for x in SCENARIO_DIR.glob("*.toml"))


def load(name_or_path: str | Path) -> Scenario:
    """Read a scenario file (TOML, or an SSP archive: cosim.ssp) into a `Scenario` (structure
    only; see `check` for the FMU side)."""
    if Path(name_or_path).suffix == ".ssp":
        if not Path(name_or_path).is_file():
            raise ScenarioError(f"{name_or_path}: SSP file does not exist")
        from cosim.ssp import load_ssp
        return load_ssp(Path(name_or_path))
    path = resolve_path(name_or_path)
    return parse(_read_with_base(path, []), path)


def _read_with_base(path: Path, seen: list[Path]) -> dict:
    """The file's tables merged over those of its `base` scenario (tables merge key by key;
    values, lists included, replace; a reference signal replaces the base's signal for the
    same target whole). The base's cases and events are kept unless replaced."""
    if path in seen:
        raise ScenarioError(f"{path}: base: circular ({' -> '.join(map(str, seen + [path]))})")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    _inline_parameter_files(path, data)
    base = data.pop("base", None)
    if base is None:
        return data
    base_path = (path.parent / f"{base}.toml") if (path.parent / f"{base}.toml").exists() \
        else resolve_path(base)
    return _merge(_read_with_base(base_path, seen + [path]), data)


def _inline_parameter_files(path: Path, data: dict) -> None:
    """A case's `parameters_file` (relative to the file that names it) becomes parameters
    under the case's own: what a run uses, and what a campaign's digest sees, are the values."""
    from cosim.param_file import read_parameters
    for name, table in (data.get("cases") or {}).items():
        if isinstance(table, dict) and "parameters_file" in table:
            ref = table.pop("parameters_file")
            if not isinstance(ref, str):
                raise ScenarioError(f"{path}: cases.{name}.parameters_file = {ref!r}; allowed: "
                                    "a path (relative to this file) of a [parameters] file")
            given = _table(path, table.get("parameters", {}), f"cases.{name}.parameters")
            table["parameters"] = {**read_parameters(path.parent / ref), **given}


def _merge(base: dict, over: dict, where: tuple = ()) -> dict:
    out = dict(base)
    for key, value in over.items():
        whole = where == ("references",)  # a signal is one thing: square -> constant drops period
        if isinstance(value, dict) and isinstance(out.get(key), dict) and not whole:
            out[key] = _merge(out[key], value, where + (key,))
        else:
            out[key] = value
    return out


def _number(path, key, value, positive=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{path}: {key} = {value!r}; allowed: a finite number")
    if positive and not value > 0:
        raise ScenarioError(f"{path}: {key} = {value!r}; allowed: > 0")
    return float(value)


def _table(path, value, key: str) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{path}: {key} = {value!r}; allowed: a table (key = value pairs)")
    return dict(value)


def _require(path, table: dict, key: str, where: str):
    if key not in table:
        raise ScenarioError(f"{path}: {where}{key}: missing (required)")
    return table[key]


def _unknown_keys(path, table: dict, allowed: set, where: str) -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{path}: {where}{key}: unknown key{_suggest(key, allowed)}; "
                                f"allowed: {', '.join(sorted(allowed))}")


def check_seed(seed, n_instances: int, key: str = "seed") -> int:
    """Each instance gets seed + 1000 k (master.case_parameters), which must stay a 32-bit FMI
    Integer. Returns the seed."""
    seed_max = 2**31 - 1 - 1000 * n_instances
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= seed_max:
        raise ScenarioError(f"{key} = {seed!r}; allowed: an integer from 0 to {seed_max}")
    return seed


def parse(data: dict, path: Path) -> Scenario:
    _unknown_keys(path, data, TOP_KEYS, "")
    stop_time = _number(path, "stop_time", _require(path, data, "stop_time", ""), positive=True)
    fmus = _require(path, data, "fmus", "")
    if not isinstance(fmus, dict) or not fmus:
        raise ScenarioError(f"{path}: fmus: needs at least one [fmus.<instance>] table")
    instances = []
    for name, table in fmus.items():
        where = f"fmus.{name}."
        _unknown_keys(path, table, INSTANCE_KEYS, where)
        fmu = _require(path, table, "fmu", where)
        step = _number(path, where + "step", _require(path, table, "step", where), positive=True)
        instances.append(Instance(name, str(fmu), step,
                                  _table(path, table.get("parameters", {}), where + "parameters")))

    connections = []
    for k, pair in enumerate(data.get("connections", [])):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(x, str) for x in pair)):
            raise ScenarioError(f"{path}: connections[{k}] = {pair!r}; allowed: "
                                "[\"source.output\", \"target.input\"]")
        connections.append((pair[0], pair[1]))

    references = []
    for target, table in data.get("references", {}).items():
        try:
            references.append(Reference.from_table(target, table))
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"{path}: references.{target}: {exc}") from None

    events = []
    for k, ev in enumerate(data.get("events", [])):
        where = f"events[{k}]."
        _unknown_keys(path, ev, {"time", "set"}, where)
        t = _number(path, where + "time", _require(path, ev, "time", where))
        for target, value in _table(path, _require(path, ev, "set", where), where + "set").items():
            events.append(Event(t, target, _number(path, f"{where}set.{target}", value)))
    events.sort(key=lambda e: e.time)

    cases = []
    for name, table in (data.get("cases") or {"default": {}}).items():
        _unknown_keys(path, table, {"description", "parameters"}, f"cases.{name}.")
        cases.append(Case(name, str(table.get("description", "")),
                          _table(path, table.get("parameters", {}), f"cases.{name}.parameters")))

    record = _table(path, data.get("record", {}), "record")
    _unknown_keys(path, record, {"variables", "step"}, "record.")
    variables = record.get("variables", [])
    if not (isinstance(variables, list) and all(isinstance(v, str) for v in variables)):
        raise ScenarioError(f"{path}: record.variables = {variables!r}; allowed: a list of "
                            "\"instance.variable\" names")
    record_step = record.get("step")
    if record_step is not None:
        record_step = _number(path, "record.step", record_step, positive=True)
    seed = data.get("seed")
    if seed is not None:
        check_seed(seed, len(instances), f"{path}: seed")
    init_order = list(data.get("init_order", []))
    names = [i.name for i in instances]
    if init_order and sorted(init_order) != sorted(names):
        raise ScenarioError(f"{path}: init_order = {init_order}; allowed: each of "
                            f"{', '.join(names)} exactly once")
    scheme = data.get("scheme", "gauss-seidel")
    if scheme not in SCHEMES:
        raise ScenarioError(f"{path}: scheme = {scheme!r}; allowed: {', '.join(SCHEMES)}")
    return Scenario(str(data.get("name", path.stem)), path, str(data.get("description", "")),
                    stop_time, seed, instances, connections, references, events, cases,
                    list(record.get("variables", [])), record_step, dict(data.get("analysis", {})),
                    init_order, scheme)


# -- checks against the model descriptions --------------------------------------------------------
def _check_value(path, key: str, name: str, variable, value) -> None:
    """A number for a Real, a whole number for an Integer (no silent truncation), within the
    variable's min and max of its model description."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{path}: {key}: {name} = {value!r}; allowed: a finite number")
    if variable.type == "Integer" and value != int(value):
        raise ScenarioError(f"{path}: {key}: {name} = {value!r}; allowed: a whole number "
                            "(Integer variable)")
    problem = bound_problem(variable, value)
    if problem:
        raise ScenarioError(f"{path}: {key}: {name} = {value!r}; allowed: {problem}")


def bound_problem(variable, value: float) -> str | None:
    """`">= 0 kg.m2"`-style text of the bound `value` breaks (fmpy keeps min/max as text)."""
    unit = f" {variable.unit}" if getattr(variable, "unit", None) else ""
    lo, hi = getattr(variable, "min", None), getattr(variable, "max", None)
    lo = float(lo) if lo not in (None, "") else None
    hi = float(hi) if hi not in (None, "") else None
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        if lo is not None and hi is not None:
            return f"{lo:g} to {hi:g}{unit} (model description min, max)"
        return (f">= {lo:g}{unit} (model description min)" if lo is not None
                else f"<= {hi:g}{unit} (model description max)")
    return None

def is_multiple(step: float, base: float, tolerance: float = 1e-9) -> bool:
    """True if `step` is a whole number (>= 1) of `base` steps, to a relative tolerance."""
    n = round(step / base)
    return n >= 1 and abs(n * base - step) <= tolerance * max(step, base)


_INDEX = re.compile(r"^(.*)\[(\d+)\]$")


@dataclass
class Resolved:
    """A scenario checked against its FMUs: every name is a scalar variable of one instance."""

    scenario: Scenario
    connections: list[tuple[str, str]]   # scalar "inst.var" pairs
    recorded: list[str]                  # scalar "inst.var" names written to results.csv
    variables: dict                      # instance -> {variable name: fmpy ModelVariable}
    aliases: dict = field(default_factory=dict)   # recorded connected input -> its source

    def expand(self, name: str) -> list[str]:
        """Scalar names of "inst.var" (a vector base gives its elements)."""
        return _expand(self.scenario.path, name, name, self.variables)


def _split(path, key: str, name: str, instances: dict) -> tuple[str, str]:
    if "." not in name:
        raise ScenarioError(f"{path}: {key}: {name!r} is not 'instance.variable'")
    inst, var = name.split(".", 1)
    if inst not in instances:
        raise ScenarioError(f"{path}: {key}: no FMU instance {inst!r}{_suggest(inst, instances)}; "
                            f"instances: {', '.join(instances)}")
    return inst, var


def _expand(path, key: str, name: str, variables: dict) -> list[str]:
    """`motor_prop.thrust` -> `[motor_prop.thrust[1], ...]`; a scalar name -> itself."""
    inst, var = name.split(".", 1)
    mv = variables[inst]
    if var in mv:
        return [name]
    indexed = sorted((int(m.group(2)), n) for n in mv if (m := _INDEX.match(n)) and m.group(1) == var)
    if indexed:
        return [f"{inst}.{n}" for _, n in indexed]
    candidates = set(mv) | {m.group(1) for n in mv if (m := _INDEX.match(n))}
    raise ScenarioError(f"{path}: {key}: {inst} has no variable {var!r}{_suggest(var, candidates)}")


def check(scenario: Scenario, descriptions: dict, overrides: dict | None = None,
          stop_time: float | None = None) -> Resolved:
    """Check names, causalities, units, values and wiring against `{instance: fmpy
    ModelDescription}`, with the command line's `--set` overrides and `--stop-time`."""
    path = scenario.path
    variables = {inst: {v.name: v for v in md.modelVariables} for inst, md in descriptions.items()}
    instances = {i.name: i for i in scenario.instances}

    def var_of(scalar_name):
        inst, var = scalar_name.split(".", 1)
        return variables[inst][var]

    def expand(key, name):
        _split(path, key, name, instances)
        return _expand(path, key, name, variables)

    connections, driven = [], {}
    for k, (src, dst) in enumerate(scenario.connections):
        key = f"connections[{k}]"
        srcs, dsts = expand(key, src), expand(key, dst)
        if len(srcs) != len(dsts):
            raise ScenarioError(f"{path}: {key}: {src} has {len(srcs)} elements, {dst} {len(dsts)}")
        for s, d in zip(srcs, dsts):
            vs, vd = var_of(s), var_of(d)
            if vs.causality != "output":
                raise ScenarioError(f"{path}: {key}: source {s} is a {vs.causality}, not an output")
            if vd.causality != "input":
                raise ScenarioError(f"{path}: {key}: target {d} is a {vd.causality}, not an input"
                                    + (" (output to output)" if vd.causality == "output" else ""))
            if d in driven:
                raise ScenarioError(f"{path}: {key}: input {d} is already connected "
                                    f"(from {driven[d]})")
            us, ud = getattr(vs, "unit", None) or "", getattr(vd, "unit", None) or ""
            if us != ud and not (us == "" and
                                 descriptions[s.split(".", 1)[0]].modelName == SIGNALS_MODEL):
                raise ScenarioError(f"{path}: {key}: unit mismatch {s} [{us or '1'}] -> "
                                    f"{d} [{ud or '1'}]")
            driven[d] = s
            connections.append((s, d))

    referenced = {}
    for ref in scenario.references:
        names = expand(f"references.{ref.target}", ref.target)
        if len(names) != 1:
            raise ScenarioError(f"{path}: references.{ref.target}: name one scalar input")
        referenced[names[0]] = ref

    def settable(key, name, allow_parameter=True, value=None):
        names = expand(key, name)
        values = value if isinstance(value, list) else [value]
        if value is not None and len(values) != len(names):
            raise ScenarioError(f"{path}: {key}: {len(values)} value(s) for {len(names)} "
                                f"variable(s) ({', '.join(names)})")
        for n, x in zip(names, values):
            v = var_of(n)
            if value is not None:
                _check_value(path, key, n, v, x)
            allowed = ("parameter", "input") if allow_parameter else ("input",)
            if v.causality not in allowed:
                raise ScenarioError(f"{path}: {key}: {n} is a {v.causality}; allowed: "
                                    f"{' or '.join(allowed)}")
            if v.causality == "input" and n in driven:
                raise ScenarioError(f"{path}: {key}: input {n} is connected (from {driven[n]}); "
                                    "it cannot also be set")
            if value is not None and n in referenced:
                raise ScenarioError(f"{path}: {key}: input {n} follows the reference signal "
                                    f"references.{referenced[n].target}; change the reference "
                                    "(e.g. kind = \"constant\") instead")
        return names

    for inst in scenario.instances:
        for var, value in inst.parameters.items():
            settable(f"fmus.{inst.name}.parameters.{var}", f"{inst.name}.{var}", value=value)
    for case in scenario.cases:
        for name, value in case.parameters.items():
            settable(f"cases.{case.name}.parameters.{name}", name, value=value)
    for name, value in (overrides or {}).items():
        try:
            settable(f"--set {name}", name, value=value)
        except ScenarioError as exc:   # a command-line problem: name the option, not the file
            raise ScenarioError(str(exc).replace(f"{path}: ", "", 1)) from None
    for name, ref in referenced.items():
        settable(f"references.{ref.target}", ref.target, allow_parameter=False)
        for value in ref.extremes():
            problem = bound_problem(var_of(name), value)
            if problem:
                raise ScenarioError(f"{path}: references.{ref.target}: reaches {value!r}; "
                                    f"allowed: {problem} (angles in degrees take the _deg "
                                    "suffix, e.g. amplitude_deg)")
    for ev in scenario.events:
        settable(f"events.{ev.target}", ev.target, allow_parameter=False, value=ev.value)
        if not 0.0 <= ev.time <= scenario.stop_time:
            raise ScenarioError(f"{path}: events: time {ev.time} s is outside [0, "
                                f"{scenario.stop_time}] s")

    base = min(i.step for i in scenario.instances)
    steps = [(f"fmus.{i.name}.step", i.step) for i in scenario.instances]
    steps += [("stop_time", scenario.stop_time)]
    if stop_time is not None:
        if not (math.isfinite(stop_time) and stop_time > 0):
            raise ScenarioError(f"--stop-time = {stop_time!r} s; allowed: a finite number > 0")
        steps.append(("--stop-time", stop_time))
    if scenario.record_step:
        steps.append(("record.step", scenario.record_step))
    for key, step in steps:
        if not is_multiple(step, base):
            where = "" if key.startswith("--") else f"{path}: "
            raise ScenarioError(f"{where}{key} = {step!r} s is not a whole multiple of the "
                                f"smallest step {base!r} s")
    # every FMU must end on the stop time, not step past the stopTime it was set up with
    stop = stop_time if stop_time is not None else scenario.stop_time
    for inst in scenario.instances:
        if not is_multiple(stop, inst.step):
            raise ScenarioError(f"{path}: {'--stop-time' if stop_time is not None else 'stop_time'}"
                                f" = {stop!r} s is not a whole multiple of fmus.{inst.name}.step "
                                f"= {inst.step!r} s")

    recorded, aliases = [], {}
    for _, d in connections:
        recorded.append(driven[d])
    recorded += [r.target for r in scenario.references]
    for k, name in enumerate(scenario.record):
        for n in expand(f"record.variables[{k}]", name):
            if var_of(n).causality == "input" and n in driven:
                aliases[n] = driven[n]        # the value its connection delivers
            elif n not in referenced and var_of(n).causality != "output":
                raise ScenarioError(f"{path}: record.variables[{k}]: {n} is a "
                                    f"{var_of(n).causality}; allowed: an output, or an input "
                                    "that is connected or follows a reference")
            recorded.append(n)
    recorded = list(dict.fromkeys(recorded))  # keep order, drop repeats
    return Resolved(scenario, connections, recorded, variables, aliases)

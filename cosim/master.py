"""The co-simulation master: a fixed-step, multi-rate loop over `FmuInstance`s.

Time is counted in integer ticks of the smallest communication step, so that which FMU is due at
which instant never depends on floating-point accumulation. Each tick, the FMUs that are due are
stepped one after another in the scenario's order (Gauss-Seidel): before its step an FMU gets the
latest values of the outputs it is connected to (held since they were produced: zero-order hold)
and its reference signals at the tick's time. Events fire at the first tick at or after their
time, before any FMU steps. Rows are written to `results.csv` as they are made; if an FMU fails,
the loop stops at that step and what was written stays on disk.
"""
from __future__ import annotations

import math
import sys
import time as wallclock
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path
from typing import Callable

from cosim.fmu_instance import FmuError, FmuInstance
from cosim.results import CsvRecorder, versions, write_json
from cosim.scenario import Resolved, ScenarioError, is_multiple

_TICK_TOLERANCE = 1e-9


@dataclass
class RunOutcome:
    case: str
    status: str            # "completed" or "failed"
    message: str
    end_time: float        # simulated time of the last good row, s
    wall_time: float       # s
    rows: int
    case_dir: Path

    @property
    def ok(self) -> bool:
        return self.status == "completed"


@dataclass
class _Wired:
    """One instance in the loop, with its value references resolved once."""

    inst: FmuInstance                       # or anything with its interface (cosim.direct)
    every: int                              # steps every `every` ticks
    step: float
    in_refs: list[int] = field(default_factory=list)
    in_sources: list[int] = field(default_factory=list)   # indices into the signal table
    ref_refs: list[int] = field(default_factory=list)
    ref_funcs: list[Callable[[float], float]] = field(default_factory=list)
    ref_slots: list[int] = field(default_factory=list)
    ref_timed: list[tuple[Callable[[float], float], int]] = field(default_factory=list)
    out_refs: list[int] = field(default_factory=list)
    out_slots: list[int] = field(default_factory=list)


def ticks_of(step: float, base: float, what: str) -> int:
    if not is_multiple(step, base, _TICK_TOLERANCE):
        raise ScenarioError(f"{what} = {step!r} s is not a whole multiple of the smallest step "
                            f"{base!r} s")
    return round(step / base)


def check_seed(seed, n_instances: int) -> int:
    """A seed override as the scenario's own is checked: instance k gets seed + 1000 k, which
    must stay a 32-bit FMI Integer."""
    top = 2**31 - 1 - 1000 * n_instances
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= top:
        raise ScenarioError(f"seed = {seed!r}; allowed: an integer from 0 to {top}")
    return seed


def expand_value(names: list[str], value, key: str) -> list[tuple[str, float]]:
    """Pair scalar names with a value: a number for one name, a list of matching length."""
    values = value if isinstance(value, list) else [value]
    if len(values) != len(names):
        raise ScenarioError(f"{key}: {len(values)} value(s) for {len(names)} variable(s) "
                            f"({', '.join(names)})")
    return list(zip(names, values))


def run_case(resolved: Resolved, case_name: str, fmu_files: dict[str, Path], out_dir: Path,
             parameter_names: Callable[[str], list[str]], overrides: dict | None = None,
             stop_time: float | None = None, progress: Callable[[float], None] | None = None,
             instance_factory: Callable | None = None, seed: int | None = None) -> RunOutcome:
    """Run one case of a checked scenario into `out_dir/<case>/`.

    `fmu_files` maps instance name to .fmu; `parameter_names(name)` expands "inst.var" to its
    scalar names (vector bases to their elements). `instance_factory(instance, path)` makes
    the object an instance is stepped through: by default an `FmuInstance` of the .fmu;
    `cosim.direct.direct_factory()` runs the same slave classes in this process without FMI.
    `seed`, if given, replaces the scenario's seed (`cosim run --seed`, campaigns).
    """
    sc = resolved.scenario
    seed = sc.seed if seed is None else check_seed(seed, len(sc.instances))
    case = sc.case(case_name)
    stop = stop_time if stop_time is not None else sc.stop_time
    case_dir = Path(out_dir) / case.name
    case_dir.mkdir(parents=True, exist_ok=True)
    started = wallclock.perf_counter()
    meta = {"scenario": sc.name, "scenario_file": str(sc.path), "case": case.name,
            "description": case.description, "seed": seed, "stop_time": stop,
            "versions": versions(), "fmus": {k: str(v) for k, v in fmu_files.items()},
            "status": "running"}
    write_json(case_dir / "run.json", meta)

    # Parameter values per instance: scenario, then case, then command-line overrides.
    params: dict[str, dict[str, float]] = {i.name: {} for i in sc.instances}

    def assign(full_name: str, value, key: str):
        names = parameter_names(full_name)
        for scalar, v in expand_value(names, value, key):
            inst, var = scalar.split(".", 1)
            params[inst][var] = int(v) if isinstance(v, bool) else v

    for k, inst in enumerate(sc.instances):
        if seed is not None and "seed" in _variable_names(resolved, inst.name):
            # one stream per instance, all from the scenario's seed
            params[inst.name]["seed"] = seed + 1000 * k
        for var, value in inst.parameters.items():
            assign(f"{inst.name}.{var}", value, f"fmus.{inst.name}.parameters.{var}")
    for name, value in case.parameters.items():
        assign(name, value, f"cases.{case.name}.parameters.{name}")
    for name, value in (overrides or {}).items():
        assign(name, value, f"--set {name}")
    meta["parameters"] = params

    base = min(i.step for i in sc.instances)
    n_ticks = ticks_of(stop, base, "stop_time")
    record_every = ticks_of(sc.record_step, base, "record.step") if sc.record_step else 1

    # The signal table: each instance's recorded outputs in one block (read with one slice
    # assignment per step), then the reference signals; `row_of` picks the CSV's column order.
    layout: list[str] = []
    blocks: dict[str, tuple[int, int]] = {}
    for inst in sc.instances:
        mine = sorted((v.valueReference, f"{inst.name}.{var}") for var, v in
                      resolved.variables[inst.name].items()
                      if v.causality == "output" and f"{inst.name}.{var}" in resolved.recorded)
        blocks[inst.name] = (len(layout), len(layout) + len(mine))
        layout += [name for _, name in mine]
    in_blocks = set(layout)
    layout += [n for n in resolved.recorded if n not in in_blocks]   # reference targets
    signal_index = {name: k for k, name in enumerate(layout)}
    signals = [0.0] * len(layout)
    row_of = _picker([signal_index[n] for n in resolved.recorded])
    sources = {dst: src for src, dst in resolved.connections}
    make = instance_factory or _fmu_factory(fmu_files)

    wired: list[_Wired] = []
    recorder = None
    rows_time = 0.0
    status, message = "completed", ""
    try:
        for inst in sc.instances:
            fi = make(inst, fmu_files.get(inst.name))
            w = _Wired(fi, ticks_of(inst.step, base, f"fmus.{inst.name}.step"), inst.step)
            wired.append(w)
            for dst, src in sources.items():
                if dst.startswith(inst.name + "."):
                    w.in_refs += fi.refs([dst.split(".", 1)[1]])
                    w.in_sources.append(signal_index[src])
            for ref in sc.references:
                if ref.target.startswith(inst.name + "."):
                    w.ref_refs += fi.refs([ref.target.split(".", 1)[1]])
                    w.ref_funcs.append(ref.value)
                    w.ref_slots.append(signal_index[ref.target])
                    if ref.kind != "constant":       # constants are written once, below
                        w.ref_timed.append((ref.value, signal_index[ref.target]))
            lo, hi = blocks[inst.name]
            w.out_refs = [fi.variable(name.split(".", 1)[1]).valueReference
                          for name in layout[lo:hi]]
            w.out_slots = list(range(lo, hi))

        # Initialise in the scenario's init order; each FMU sees the outputs of those before it.
        by_name = {w.inst.name: w for w in wired}
        for name in sc.init_order or [i.name for i in sc.instances]:
            w = by_name[name]
            _feed(w, signals, 0.0)
            w.inst.initialize(0.0, {**params[name], **_input_values(w, signals, 0.0)}, stop)
            _read(w, signals)
        for w in wired:  # every input now sees every initial output
            _feed(w, signals, 0.0)

        recorder = CsvRecorder(case_dir / "results.csv", ["time", *resolved.recorded])
        recorder.write_row(0.0, row_of(signals))
        events = list(sc.events)
        pending = 0
        report_every = max(1, n_ticks // 200)
        event_margin = _TICK_TOLERANCE * base
        next_event = events[0].time if events else math.inf
        plan = [_plan(w, blocks[w.inst.name]) for w in wired]
        write_row = recorder.write_row
        for k in range(n_ticks):
            t = k * base
            if next_event <= t + event_margin:
                while pending < len(events) and events[pending].time <= t + event_margin:
                    ev = events[pending]
                    inst_name, var = ev.target.split(".", 1)
                    for scalar, v in expand_value(parameter_names(ev.target), ev.value, "event"):
                        by_name[inst_name].inst.set(scalar.split(".", 1)[1], v)
                    pending += 1
                next_event = events[pending].time if pending < len(events) else math.inf
            for every, h, timed, put, gather, step, get, lo, hi in plan:
                if every == 1 or k % every == 0:
                    for f, slot in timed:
                        signals[slot] = f(t)
                    if put is not None:
                        put(gather(signals))
                    step(t, h)
                    if get is not None:
                        signals[lo:hi] = get()
            if (k + 1) % record_every == 0:
                rows_time = (k + 1) * base
                write_row(rows_time, row_of(signals))
            if progress and k % report_every == 0:
                progress((k + 1) / n_ticks)
        if progress:
            progress(1.0)
    except FmuError as exc:
        status, message = "failed", str(exc)
    except KeyboardInterrupt:
        status, message = "failed", "interrupted by the user"
    except BaseException as exc:   # a bug or a bad value: run.json must not say "completed"
        status, message = "failed", f"{type(exc).__name__}: {exc}"
        raise
    finally:
        if recorder:
            recorder.close()
        for w in wired:
            w.inst.close()
        meta.update(status=status, message=message, end_time=rows_time,
                    rows=recorder.rows if recorder else 0,
                    wall_time=wallclock.perf_counter() - started)
        write_json(case_dir / "run.json", meta)
    return RunOutcome(case.name, status, message, rows_time, meta["wall_time"], meta["rows"],
                      case_dir)


def _fmu_factory(fmu_files: dict[str, Path]):
    def make(instance, path):
        return FmuInstance(fmu_files[instance.name], instance.name)
    return make


def _picker(indices: list[int]) -> Callable[[list], tuple]:
    """`values -> tuple(values[i] for i in indices)`, at C speed."""
    if len(indices) >= 2:
        return itemgetter(*indices)
    if indices:
        i = indices[0]
        return lambda values: (values[i],)
    return lambda values: ()


def _plan(w: _Wired, block: tuple[int, int]) -> tuple:
    """What the loop needs of one instance, with its FMI calls bound (arrays allocated once).
    Inputs are set in value-reference order (connected and referenced together)."""
    pairs = sorted(zip(w.in_refs + w.ref_refs, w.in_sources + w.ref_slots))
    put, step, get = w.inst.bind([r for r, _ in pairs], w.out_refs)
    gather = _picker([s for _, s in pairs]) if pairs else None
    return (w.every, w.step, tuple(w.ref_timed), put, gather, step, get, *block)


def _variable_names(resolved: Resolved, instance: str) -> set[str]:
    return set(resolved.variables.get(instance, ()))


def _input_values(w: _Wired, signals: list, t: float) -> dict:
    """Connected and referenced inputs as name -> value, to set in initialisation mode."""
    names = {v.valueReference: v.name for v in w.inst.variables.values()}
    values = {names[r]: signals[s] for r, s in zip(w.in_refs, w.in_sources)}
    values.update({names[r]: f(t) for r, f in zip(w.ref_refs, w.ref_funcs)})
    return values


def _feed(w: _Wired, signals: list, t: float) -> None:
    if w.ref_funcs:
        for f, slot in zip(w.ref_funcs, w.ref_slots):
            signals[slot] = f(t)
    if not w.inst._initialized:
        return
    refs = w.in_refs + w.ref_refs
    if refs:
        values = [signals[s] for s in w.in_sources] + [signals[s] for s in w.ref_slots]
        w.inst.set_reals(refs, values)


def _read(w: _Wired, signals: list) -> None:
    if w.out_refs:
        for slot, value in zip(w.out_slots, w.inst.get_reals(w.out_refs)):
            signals[slot] = value


def terminal_progress(label: str) -> Callable[[float], None] | None:
    """A one-line progress bar on a terminal; None (quiet) when stderr is a pipe or file."""
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        filled = int(30 * fraction)
        sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (30 - filled)}] {100 * fraction:5.1f} %")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show

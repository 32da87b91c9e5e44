"""Run a scenario end to end: build what is stale, check, run each case, analyse, plot."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from fmpy import read_model_description

from cosim import scenario as scenario_mod
from cosim.build import DEFAULT_OUT, MODEL_NAMES, build_fmus
from cosim.fmu_instance import FmuError
from cosim.master import RunOutcome, run_case, terminal_progress
from cosim.scenario import Resolved, ScenarioError


@dataclass
class RunOptions:
    """What `cosim run` was asked for (a small typed record instead of many keywords)."""

    scenario: str = "paper_simulation"
    out_dir: Path | None = None          # default results/<scenario name>
    cases: list[str] = field(default_factory=list)   # empty: all cases
    overrides: dict = field(default_factory=dict)    # "inst.var" -> value
    stop_time: float | None = None
    seed: int | None = None              # replaces the scenario's seed
    fmu_dir: Path = DEFAULT_OUT
    plots: bool = True
    progress: bool = True


def fmu_files_for(sc, fmu_dir: Path, log=None) -> dict[str, Path]:
    """Instance -> .fmu: project model names are built (if stale) into `fmu_dir`; paths as given."""
    by_model = {m: n for n, m in MODEL_NAMES.items()}
    needed = sorted({by_model[i.fmu] for i in sc.instances if i.fmu in by_model})
    built = build_fmus(fmu_dir, names=needed, log=log) if needed else {}
    files = {}
    for inst in sc.instances:
        if inst.fmu in by_model:
            files[inst.name] = built[by_model[inst.fmu]]
        else:
            p = Path(inst.fmu)
            if not p.is_absolute():
                p = (sc.path.parent / p).resolve()
            if not p.is_file():
                raise ScenarioError(f"{sc.path}: fmus.{inst.name}.fmu = {inst.fmu!r}: neither a "
                                    f"model of this project ({', '.join(sorted(by_model))}) nor "
                                    "an existing .fmu file"
                                    + scenario_mod._suggest(inst.fmu, by_model))
            files[inst.name] = p
    return files


def prepare(sc, fmu_dir: Path, log=None, overrides: dict | None = None,
            stop_time: float | None = None) -> tuple[Resolved, dict[str, Path]]:
    files = fmu_files_for(sc, fmu_dir, log)
    descriptions = {}
    for name, path in files.items():
        try:
            descriptions[name] = read_model_description(str(path))
        except Exception as exc:
            raise FmuError(f"{name}: cannot read the model description of {path}: {exc}", name)
    return scenario_mod.check(sc, descriptions, overrides, stop_time), files


def run(options: RunOptions, log: Callable[[str], None] = print) -> list[RunOutcome]:
    sc = scenario_mod.load(options.scenario)
    out_dir = Path(options.out_dir or Path("results") / sc.name)
    resolved, files = prepare(sc, Path(options.fmu_dir), log, options.overrides,
                              options.stop_time)
    cases = [sc.case(c) for c in options.cases] if options.cases else sc.cases
    outcomes = []
    for case in cases:
        progress = terminal_progress(f"{sc.name}/{case.name}") if options.progress else None
        outcome = run_case(resolved, case.name, files, out_dir, resolved.expand,
                           options.overrides, options.stop_time, progress, seed=options.seed)
        log(f"{case.name}: {outcome.status}, {outcome.end_time:g} s simulated in "
            f"{outcome.wall_time:.2f} s wall ({outcome.end_time / max(outcome.wall_time, 1e-9):.1f}x "
            f"real time) -> {outcome.case_dir}")
        outcomes.append(outcome)
        if not outcome.ok:
            break
    if options.plots and any(o.rows > 1 for o in outcomes):
        from cosim import report  # matplotlib only when plotting
        report.write_report(sc, out_dir, [o for o in outcomes if o.rows > 1], log)
    return outcomes

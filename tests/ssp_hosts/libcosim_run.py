"""Run an SSP archive in libcosim (DNV's Open Simulation Platform master, `libcosimpy`) and
write every observed variable, step by step, as JSON: `{"time": [...], "inst.var": [...]}`.

    python libcosim_run.py SYSTEM.ssp STOP_TIME OUT.json inst.var [inst.var ...]

Run it in a child process: a crash inside libcosim or an FMU then ends only this script.
Steps 1..N are written (libcosimpy's sample read-back drops the sample of step 0).
"""
import json
import sys

from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver


def main(ssp: str, stop: float, out: str, names: list[str]) -> None:
    execution = CosimExecution.from_ssp_file(ssp)
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    refs = {}
    for name in names:
        inst, var = name.split(".", 1)
        index = slaves[inst]
        by_name = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        refs[name] = (index, by_name[var])
    base = None
    steps = None
    observer = CosimObserver.create_time_series(buffer_size=1_000_000)
    execution.add_observer(observer)
    for index, ref in refs.values():
        observer.start_time_series(index, ref, CosimVariableType.REAL)
    if not execution.simulate_until(round(stop * 1e9)):
        raise SystemExit(f"libcosim: simulation failed: {execution.status()}")
    result = {}
    for name, (index, ref) in refs.items():
        times, step_numbers, values = observer.time_series_real_samples(index, ref, 1, 10**6)
        if steps is None:
            steps, base = step_numbers, [t / 1e9 for t in times]   # ns -> s, rounded once
        result[name] = list(values)
    result["time"] = base
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]), sys.argv[3], sys.argv[4:])

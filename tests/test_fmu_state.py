"""FMU state round trips through fmpy (FMI 2.0 section 2.1.8, issue 16).

For each FMU, mid-run, with its inputs varying every step and wind and noise on (DrydenWind
turbulence, RigidBody sensor noise, MotorProp wind input): `fmi2GetFMUstate` at t1, run to t2,
`fmi2SetFMUstate` back, run to t2 again: the same outputs at every step, bit for bit; and the
state serialized at t1 (`fmi2SerializeFMUstate`), deserialized into a fresh instance that was
never initialised, run to t2: the same again.
"""
from __future__ import annotations

import math

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.build import FMU_NAMES

# wind and noise on; the rest at their defaults
PARAMETERS = {"dryden_wind": {"W20": 15.0},
              "rigid_body": {"attitude_noise_std": 1e-3, "rate_noise_std": 1e-2},
              "motor_prop": {}, "ftadrc_controller": {}}
H, K1, K2 = 1e-3, 100, 200


@pytest.mark.parametrize("name", FMU_NAMES)
def test_state_set_back_and_deserialized_into_a_fresh_instance_repeats_the_run(
        fmu_paths, tmp_path, name):
    md = read_model_description(str(fmu_paths[name]))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    unzip = extract(str(fmu_paths[name]), unzipdir=str(tmp_path / "fmu"))
    by_name = {v.name: v for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables
               if v.causality == "output" and v.type == "Real"]
    inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]

    def instance(label):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=label)
        fmu.instantiate()
        return fmu

    def run(fmu, k0, k1):
        """Steps k0..k1-1; inputs = start + 0.01 sin(7 t + j); outputs after each step."""
        rows = []
        for k in range(k0, k1):
            t = k * H
            if inputs:
                fmu.setReal([v.valueReference for v in inputs],
                            [float(v.start) + 0.01 * math.sin(7 * t + j)
                             for j, v in enumerate(inputs)])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
            rows.append(fmu.getReal(outputs))
        return rows

    a = instance("original")
    a.setupExperiment(startTime=0.0)
    a.enterInitializationMode()
    for key, value in PARAMETERS[name].items():
        a.setReal([by_name[key].valueReference], [value])
    a.exitInitializationMode()
    run(a, 0, K1)
    state = a.getFMUstate()
    serialized = a.serializeFMUstate(state)
    first = run(a, K1, K2)
    a.setFMUstate(state)
    again = run(a, K1, K2)
    a.setFMUstate(state)                     # a state can be set more than once
    third = run(a, K1, K2)

    b = instance("fresh")
    restored = b.deSerializeFMUstate(serialized)
    b.setFMUstate(restored)
    fresh = run(b, K1, K2)
    for fmu, s in ((a, state), (b, restored)):
        fmu.freeFMUstate(s)
        fmu.terminate()
        fmu.freeInstance()

    assert first[0] != first[-1]             # the outputs move: the comparisons mean something
    assert again == first
    assert third == first
    assert fresh == first


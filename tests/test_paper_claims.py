"""The paper's claims, checked by the metrics of full runs of the shipped scenarios.

Section 5.1: FTADRC tracks the attitude more accurately than conventional ADRC under the
Dryden wind and estimates the disturbance more precisely (Figs. 11-16). Section 5.2 / 6: the
same ordering with an eccentric mass, a 30 % motor fault and a damaged propeller in wind. The
numbers asserted are what this implementation measures (README, "Results"); a regression in
either controller, the plant or the master moves them.
"""
from __future__ import annotations

import pytest

from cosim import analysis, scenario
from cosim.results import Results
from cosim.runner import RunOptions, run


@pytest.fixture(scope="module")
def metrics(fmu_paths, tmp_path_factory):
    fmu_dir = next(iter(fmu_paths.values())).parent
    out = {}

    def get(name, cases=("ftadrc", "adrc")):
        key = (name, tuple(cases))
        if key not in out:
            d = tmp_path_factory.mktemp(name)
            outcomes = run(RunOptions(scenario=name, out_dir=d, fmu_dir=fmu_dir, plots=False,
                                      progress=False, cases=list(cases)), log=lambda *_: None)
            assert [o.status for o in outcomes] == ["completed"] * len(cases)
            sc = scenario.load(name)
            out[key] = {o.case: analysis.case_metrics(o.case, Results(o.case_dir), sc.analysis).values
                        for o in outcomes}
        return out[key]
    return get


def test_paper_simulation_ftadrc_holds_attitude_better_in_wind(metrics):
    m = metrics("paper_simulation")
    f, a = m["ftadrc"], m["adrc"]
    for axis in ("roll", "pitch", "yaw"):
        key = f"rms_{axis}_hold_err_deg_after"
        assert f[key] < 0.5 * a[key], key            # measured ratios 0.08 / 0.10 / 0.12
    assert f["rms_roll_hold_err_deg_after"] < 0.1       # deg, measured 0.036
    # before the wind both hold 20 deg well; FTADRC much better
    assert f["rms_roll_hold_err_deg_before"] < 0.05 and a["rms_roll_hold_err_deg_before"] < 0.5


def test_paper_simulation_fteso_estimates_roll_and_pitch_disturbance_better(metrics):
    m = metrics("paper_simulation")
    f, a = m["ftadrc"], m["adrc"]
    assert f["rms_obs_err_x_Nm_after"] < 0.5 * a["rms_obs_err_x_Nm_after"]   # 0.037 vs 0.103
    assert f["rms_obs_err_y_Nm_after"] < 0.6 * a["rms_obs_err_y_Nm_after"]   # 0.009 vs 0.021
    # yaw: not better here (the FTESO's yaw channel is kept gentle, docs/deviations.md#e3): about equal
    assert f["rms_obs_err_z_Nm_after"] == pytest.approx(a["rms_obs_err_z_Nm_after"], rel=0.25)


@pytest.mark.parametrize("name, window", [("eccentric_mass", "before"), ("motor_fault", "after"),
                                          ("wind_damaged_prop", "before")])
def test_experiments_ftadrc_rejects_disturbance_better(metrics, name, window):
    """Experiments 1-3: the peak roll and pitch error of FTADRC is below ADRC's."""
    m = metrics(name)
    for axis in ("roll", "pitch"):
        key = f"max_{axis}_err_deg_{window}"
        assert m["ftadrc"][key] < 0.8 * m["adrc"][key], key
    assert m["ftadrc"]["peak_duty"] <= 1.0

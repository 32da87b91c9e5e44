"""Metrics and the observer truth (cosim/analysis.py) on synthetic results."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import analysis
from fmus.common import mrp


class FakeResults:
    def __init__(self, columns):
        self.columns = columns

    time = property(lambda self: self.columns["time"])
    __getitem__ = lambda self, k: self.columns[k]
    __contains__ = lambda self, k: k in self.columns

    def vector(self, base, n=3):
        return np.column_stack([self.columns[f"{base}[{i}]"] for i in range(1, n + 1)])


def test_e_bar_inverse_closed_form_matches_matrix_inverse():
    """docs/deviations.md#m4: E^-1 = 4 diag(I) B^T / (1 + s)^2 with E = B(rho) diag(1/I) / 4 (Eq. 18)."""
    rng = np.random.default_rng(3)
    inertia = np.array([0.05, 0.05, 0.5])
    rho = rng.uniform(-1, 1, (20, 3)) * 0.57
    v = rng.normal(size=(20, 3))
    got = analysis.e_bar_inverse_apply(rho, v, inertia)
    for r, x, g in zip(rho, v, got):
        e = mrp.b_matrix(r) @ np.diag(1.0 / inertia) / 4.0
        assert np.allclose(g, np.linalg.solve(e, x), rtol=1e-12, atol=1e-12)


def test_yaw_error_wraps_the_short_way():
    assert math.degrees(analysis.wrap_angle(np.radians(np.array([179.0 - (-179.0)])))[0]) == pytest.approx(-2.0)


def test_metrics_hold_window_and_split():
    """A 1 deg error everywhere except 0.5 s after each reference step, where it is 30 deg."""
    t = np.arange(0, 10.0001, 0.01)
    ref = np.where((t % 4) < 2, 0.2, -0.2)
    err = np.where((t - np.floor(t / 2) * 2) < 0.5, math.radians(30), math.radians(1))
    cols = {"time": t}
    for i in (1, 2, 3):
        cols[f"ftadrc_controller.euler_ref[{i}]"] = ref if i == 1 else 0 * t
        cols[f"rigid_body.euler[{i}]"] = (ref + err) if i == 1 else 0 * t
    m = analysis.case_metrics("x", FakeResults(cols), {"split_time": 5.0, "hold_after_step": 0.6})
    assert m.values["rms_roll_hold_err_deg_before"] == pytest.approx(1.0, rel=1e-9)
    assert m.values["max_roll_err_deg_after"] == pytest.approx(30.0, rel=1e-9)
    assert m.values["rms_roll_err_deg_before"] > 10
    assert m.values["rms_pitch_err_deg_after"] == 0.0

"""Multivariable fixed-time second-order sliding-mode law (paper Eq. 37-48, docs/deviations.md L1-L5).

    sigma = C (xi1 - xi1_d) + (xi2 - xi2_d)                                   (Eq. 37)
    mu    = xi2_d_dot - C (xi2 - xi2_d)
            - k1 sigma / max(||sigma||, sigma_bl)^p1 - k2 sigma ||sigma||^p2 - xi3_hat   (L1, L4)
    u_c   = E_bar^-1 (mu - phi_bar)                                           (L2, Eq. 48 fixed)

- L1: the printed Eq. 38-39 drop the reference acceleration `xi2_d_dot` (the TD's `fhan`).
- L3: at `sigma = 0` the `k1` term is `0 * inf` in floating point; it is 0 there.
- L4: sampled with a zero-order hold, the `k1` term chatters with amplitude about
  `(h K k1 / 2)^(1/p1)`; the boundary layer `max(||sigma||, sigma_bl)` in the `k1` term only
  removes it. docs/deviations.md#e3 sizes it from the actuator bandwidth `omega_a` instead, so that the law's
  gain inside the layer, `k1 sigma_bl^-p1`, equals `omega_a`: `sigma_bl = (k1 / omega_a)^(1/p1)`.
- L5: with `p1 = p2 = p` the closed loop `sigma_dot = -k1 sigma ||sigma||^-p - k2 sigma ||sigma||^p`
  (Eq. 40) reaches 0 from `||sigma0||` in exactly
  `T = atan(sqrt(k2/k1) ||sigma0||^p) / (p sqrt(k1 k2))`, at most `pi / (2 p sqrt(k1 k2))`
  (Eq. 45-47's `1/(k1 p1) + 1/(k2 p2)` is valid but about twice that).
"""
from __future__ import annotations

import math


def reaching_time(sigma0: float, k1: float, k2: float, p: float, sigma_end: float = 0.0) -> float:
    """Exact time for `||sigma||` to fall from `sigma0` to `sigma_end` under Eq. 40 with
    p1 = p2 = p (docs/deviations.md#l5)."""
    c = math.sqrt(k2 / k1)
    return (math.atan(c * sigma0 ** p) - math.atan(c * sigma_end ** p)) / (p * math.sqrt(k1 * k2))


def fixed_time_bound(k1: float, k2: float, p: float) -> float:
    """Supremum over all initial conditions of `reaching_time` (L5): `pi / (2 p sqrt(k1 k2))`."""
    return math.pi / (2.0 * p * math.sqrt(k1 * k2))


def paper_time_bound(k1: float, k2: float, p1: float, p2: float) -> float:
    """Eq. 45 + Eq. 47: `1/(k2 p2) + 1/(k1 p1)`."""
    return 1.0 / (k2 * p2) + 1.0 / (k1 * p1)


def boundary_layer_for_bandwidth(k1: float, p1: float, omega_a: float) -> float:
    """`sigma_bl` giving the `k1` term a gain `omega_a` inside the layer (docs/deviations.md#e3)."""
    return (k1 / omega_a) ** (1.0 / p1)


def hosm_mu(e1, e2, acc_d, xi3_hat, c, k1: float, k2: float, p1: float, p2: float,
            sigma_bl: float):
    """Auxiliary input `mu` (L1, L4) from the tracking errors `e1 = xi1 - xi1_d`,
    `e2 = xi2 - xi2_d` (3-tuples), the reference acceleration, the disturbance estimate and the
    gains. Returns `(mu, sigma, ||sigma||)`."""
    s1 = c[0] * e1[0] + e2[0]
    s2 = c[1] * e1[1] + e2[1]
    s3 = c[2] * e1[2] + e2[2]
    n = math.sqrt(s1 * s1 + s2 * s2 + s3 * s3)
    m = n if n > sigma_bl else sigma_bl
    g = (k1 * m ** -p1 if m > 0.0 else 0.0) + k2 * n ** p2      # L3: sigma = 0 -> 0
    mu = (acc_d[0] - c[0] * e2[0] - g * s1 - xi3_hat[0],
          acc_d[1] - c[1] * e2[1] - g * s2 - xi3_hat[1],
          acc_d[2] - c[2] * e2[2] - g * s3 - xi3_hat[2])
    return mu, (s1, s2, s3), n

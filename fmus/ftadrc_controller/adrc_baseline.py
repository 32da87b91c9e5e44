"""The conventional ADRC the paper compares against (Section 3, Fig. 6; docs/deviations.md#b1).

Han (2009): tracking differentiator (the same TD as FTADRC, `tracking_differentiator`), an
extended state observer and a nonlinear state-error feedback (NLSEF). Here:

- ESO: Gao's linear ESO per axis with observer bandwidth `omega_o` (all three poles at
  `-omega_o`), injections `(3 w, 3 w^2, w^3) e`, advanced with the same exact-ZOH chain update
  as the FTESO (`fteso.chain_update`), so the comparison isolates the observer law;
- NLSEF: `u0 = -fhan(v1 - z1, c (v2 - z2), r1, h1) = fhan(e1, c e2, r1, h1)` with
  `e1 = xi1 - v1`, `e2 = xi2 - v2` (fhan is odd), which near the origin is a PD with
  `kp = 1/h1^2`, `kd = 2 c / h1`; no reference-acceleration feedforward (Han's form);
- the same feedback-linearised plant view as FTADRC (`b0` from the nominal inertia):
  `mu = u0 - z3`, `u_c = E_bar^-1 (mu - phi_bar)`.

As in FTADRC the feedback uses the measured `xi1 = rho` and `xi2 = T(rho) omega` (the gyro
measures `omega`); the ESO runs from `xi1` and `mu` only.
"""
from __future__ import annotations

from fmus.ftadrc_controller.tracking_differentiator import fhan


def nlsef_mu(e1, e2, xi3_hat, c, h1, r1):
    """`mu = fhan(e1, c e2, r1, h1) - xi3_hat` per axis (3-tuples in, 3-tuple out)."""
    return (fhan(e1[0], c[0] * e2[0], r1[0], h1[0]) - xi3_hat[0],
            fhan(e1[1], c[1] * e2[1], r1[1], h1[1]) - xi3_hat[1],
            fhan(e1[2], c[2] * e2[2], r1[2], h1[2]) - xi3_hat[2])


def pd_equivalent(c: float, h1: float) -> tuple[float, float]:
    """`(kp, kd)` of the NLSEF's linear zone: `(1/h1^2, 2 c / h1)`."""
    return 1.0 / (h1 * h1), 2.0 * c / h1

"""Han's tracking differentiator on MRPs with shadow handling (paper Eq. 35-37, docs/deviations.md T1-T2).

`fhan` is Han's (2009) time-optimal synthesis function for the discrete double integrator
(docs/deviations.md T1, with the `sign(y)` that circulating code drops). The discrete TD is

    z1(k+1) = z1(k) + h z2(k),   z2(k+1) = z2(k) + h fhan(z1(k) - v, z2(k), r, h0)

with `r` the acceleration bound (1/s^2 in MRP units) and `h0` the filter factor (s, >= h).

Shadow handling (docs/deviations.md T2, replacing the two-TD scheme of Eq. 36-37, which is singular at
`rho_d = 0` and can turn the long way round): a single TD on one continuous branch, fed each
sample whichever of `rho_d`, `rho_d^S` is nearer to its position `z1`, so it heads for the nearer
image of the target attitude and a 170 deg -> -170 deg yaw command turns 20 deg through 180 deg.
The TD's state is brought back to the short branch `|z1| <= 1` (position by Eq. 5, velocity by
the Jacobian `J`, docs/deviations.md#m5) once it is past `|z1| = 1` *and at rest* (`|z2| <= TD_REST_RATE`),
or unconditionally past `|z1|^2 = TD_FORCE_NORM2` (225 deg). Switching in mid-manoeuvre would be
exact for position and velocity but not for the reference acceleration: `fhan` restarts its
bang-bang decision in the new coordinates, where the mapped trajectory has the extra curvature
term `J_dot z2`, and the feedforward (hence the torque) would jump by `4 I J_dot z2`, about
0.8 N m in yaw for a 1 rad/s turn through 180 deg.
"""
from __future__ import annotations

import math

from fmus.ftadrc_controller.feedback_linearization import shadow_jacobian_apply


def fhan(x1: float, x2: float, r: float, h0: float) -> float:
    """Han's `fhan(x1, x2, r, h0)` (docs/deviations.md#t1): drives `x1 -> 0` with `x1'' = fhan`, |fhan| <= r."""
    d = r * h0 * h0
    a0 = h0 * x2
    y = x1 + a0
    ay = abs(y)
    if ay <= d:                          # fsg(y, d) = 1 (1/2 at |y| = d gives the same a)
        a = a0 + y
    else:
        a1 = math.sqrt(d * (d + 8.0 * ay))
        a = a0 + (0.5 * (a1 - d) if y > 0.0 else -0.5 * (a1 - d))
    if abs(a) <= d:                              # fsg(a, d) = 1
        return -r * a / d
    return -r if a > 0.0 else r


def fhan_reference(x1: float, x2: float, r: float, h0: float) -> float:
    """`fhan` written literally with `sign` and `fsg` as in docs/deviations.md#t1 (for tests)."""
    def sign(x):
        return (x > 0.0) - (x < 0.0)

    def fsg(x, dd):
        return (sign(x + dd) - sign(x - dd)) / 2.0

    d = r * h0 * h0
    a0 = h0 * x2
    y = x1 + a0
    a1 = math.sqrt(d * (d + 8.0 * abs(y)))
    a2 = a0 + sign(y) * (a1 - d) / 2.0
    a = (a0 + y) * fsg(y, d) + a2 * (1.0 - fsg(y, d))
    return -r * (a / d) * fsg(a, d) - r * sign(a) * (1.0 - fsg(a, d))


TD_REST_RATE = 1e-2       # 1/s, |z2| below which the TD may switch branch (J_dot z2 ~ 1e-4 1/s^2)
TD_FORCE_NORM2 = 2.25     # |z1|^2 beyond which it switches anyway (|z1| = 1.5, 225 deg)


def td_target(z1, rho_d):
    """The member of `{rho_d, rho_d^S}` nearer (Euclidean) to the TD position `z1` (T2)."""
    d1, d2, d3 = rho_d
    s = d1 * d1 + d2 * d2 + d3 * d3
    if s < 1e-12:
        return rho_d
    e1, e2, e3 = z1[0] - d1, z1[1] - d2, z1[2] - d3
    f1, f2, f3 = z1[0] + d1 / s, z1[1] + d2 / s, z1[2] + d3 / s
    if f1 * f1 + f2 * f2 + f3 * f3 < e1 * e1 + e2 * e2 + e3 * e3:
        return (-d1 / s, -d2 / s, -d3 / s)
    return rho_d


def td_step(z1, z2, v, r, h0: float, h: float):
    """One sample of the MRP TD toward target `v` (already the nearer image, see `td_target`).

    Returns `(acc, n1, n2, switched)`: the acceleration `fhan` at this instant and the state at
    the next instant, mapped to the short branch (`switched`) when it is past `|z1| = 1` and at
    rest, or past `TD_FORCE_NORM2`.
    """
    acc = (fhan(z1[0] - v[0], z2[0], r[0], h0),
           fhan(z1[1] - v[1], z2[1], r[1], h0),
           fhan(z1[2] - v[2], z2[2], r[2], h0))
    a1, a2, a3 = z1[0] + h * z2[0], z1[1] + h * z2[1], z1[2] + h * z2[2]
    b1, b2, b3 = z2[0] + h * acc[0], z2[1] + h * acc[1], z2[2] + h * acc[2]
    s = a1 * a1 + a2 * a2 + a3 * a3
    if s > 1.0 and (b1 * b1 + b2 * b2 + b3 * b3 <= TD_REST_RATE * TD_REST_RATE
                    or s > TD_FORCE_NORM2):      # back to the short branch (M5 mapping)
        return acc, (-a1 / s, -a2 / s, -a3 / s), shadow_jacobian_apply(a1, a2, a3, b1, b2, b3), True
    return acc, (a1, a2, a3), (b1, b2, b3), False


class MrpTrackingDifferentiator:
    """One TD per MRP axis (Eq. 35) on the short branch, with the T2 shadow handling.

    `r` may differ per axis (3-tuple); `h0` is common. A thin stateful wrapper around
    `td_target` / `td_step` (which the sampled controller calls directly).
    """

    def __init__(self, r, h0: float, h: float):
        self.r = tuple(float(x) for x in r)
        self.h0 = float(h0)
        self.h = float(h)
        self.z1 = (0.0, 0.0, 0.0)
        self.z2 = (0.0, 0.0, 0.0)
        self.switches = 0          # number of shadow switches of the TD state (diagnostic)

    def reset(self, rho, rate=(0.0, 0.0, 0.0)) -> None:
        """Start at attitude `rho` with MRP rate `rate` (mapped to the short branch)."""
        r1, r2, r3 = (float(x) for x in rho)
        s = r1 * r1 + r2 * r2 + r3 * r3
        if s > 1.0:
            rate = shadow_jacobian_apply(r1, r2, r3, *rate)
            r1, r2, r3 = -r1 / s, -r2 / s, -r3 / s
        self.z1 = (r1, r2, r3)
        self.z2 = tuple(float(x) for x in rate)

    def step(self, rho_d):
        """One sample: returns `(z1, z2, z2_dot)` at this instant and advances the state."""
        v = td_target(self.z1, tuple(rho_d))
        acc, n1, n2, switched = td_step(self.z1, self.z2, v, self.r, self.h0, self.h)
        out = (self.z1, self.z2, acc)
        self.z1, self.z2 = n1, n2
        self.switches += switched
        return out

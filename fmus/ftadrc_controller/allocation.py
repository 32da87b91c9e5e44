"""Control allocation, paper Eq. 49-50 with clipping (docs/deviations.md#a1).

Rotor thrusts from torque and collective thrust, `a = l / sqrt(2)`, `kappa = lambda_Q / lambda_T`:

    tau_x = a (-T1 + T2 + T3 - T4),  tau_y = a (T1 + T2 - T3 - T4),
    tau_z = kappa (T1 - T2 + T3 - T4),  F = T1 + T2 + T3 + T4

inverted as `T_i = F/4 + (-+ tau_x +- tau_y) / (4 a) +- tau_z / (4 kappa)`; the duty is
`r_i = sqrt(T_i / lambda_T)` (Eq. 49, the speed governor makes `T = lambda_T r^2` hold).

Each `T_i` must lie in `[0, T_max]`, `T_max = lambda_T` (duty 1). When the request does not fit,
the priority is (documented choice; the shape of PX4's multirotor mixer):
1. roll and pitch torque, exactly; if they do not fit around `F/4` the collective is moved to the
   nearest value where they do; if their spread alone exceeds `T_max` they are scaled down
   together (direction kept) to fill `[0, T_max]`;
2. yaw torque: in full if it fits by moving the collective by at most `collective_margin * F`
   (beyond the roll/pitch move of item 1), otherwise scaled down by the largest factor that fits,
   with the collective at the best place inside that window. The controller's default is 1.0
   (attitude before collective: the simulated vehicle's position is held, so the collective has
   no effect, and the paper's 30 % motor fault is only recoverable this way on this airframe);
   PX4's mixer uses 0.15 for a flying vehicle;
3. the collective thrust takes what is left.
The torque actually delivered (`tau_alloc`) follows from the clipped thrusts by the forward map.
"""
from __future__ import annotations

import math


def forward(thrusts, arm: float, kappa: float):
    """`(tau_x, tau_y, tau_z, F)` of the rotor thrusts (Eq. 49 forward map)."""
    t1, t2, t3, t4 = thrusts
    a = arm / math.sqrt(2.0)
    return (a * (-t1 + t2 + t3 - t4), a * (t1 + t2 - t3 - t4), kappa * (t1 - t2 + t3 - t4),
            t1 + t2 + t3 + t4)


def _yaw_scale(base: float, rp, yw, t_max: float) -> float:
    """Largest `s` in [0, 1] with `0 <= base + rp_i + s yw_i <= t_max` for all i (assumes s = 0
    fits)."""
    s = 1.0
    for r, y in zip(rp, yw):
        t = base + r
        if y > 0.0:
            lim = (t_max - t) / y
        elif y < 0.0:
            lim = -t / y
        else:
            continue
        if lim < s:
            s = lim
    return s if s > 0.0 else 0.0


def allocate(tau_x: float, tau_y: float, tau_z: float, thrust: float, arm: float,
             lambda_t: float, lambda_q: float, collective_margin: float = 1.0):
    """Duties for torque `(tau_x, tau_y, tau_z)` (N m) and collective `thrust` (N).

    Returns `(duty, thrusts, tau_alloc, saturated)`: duties in [0, 1] (4-tuple), the rotor
    thrusts they give, the torque those thrusts deliver (3-tuple) and whether anything was
    clipped or moved.
    """
    t_max = lambda_t
    a4 = 4.0 * arm / math.sqrt(2.0)
    kappa = lambda_q / lambda_t
    x = tau_x / a4
    y = tau_y / a4
    z = tau_z / (4.0 * kappa)
    base = 0.25 * thrust
    t1, t2, t3, t4 = base - x + y + z, base + x + y - z, base + x - y + z, base - x - y - z
    if (0.0 <= t1 <= t_max and 0.0 <= t2 <= t_max and 0.0 <= t3 <= t_max
            and 0.0 <= t4 <= t_max):                      # the usual case: nothing to clip
        duty = (math.sqrt(t1 / lambda_t), math.sqrt(t2 / lambda_t), math.sqrt(t3 / lambda_t),
                math.sqrt(t4 / lambda_t))
        return duty, (t1, t2, t3, t4), (tau_x, tau_y, tau_z), False
    rp = (-x + y, x + y, x - y, -x - y)
    yw = (z, -z, z, -z)
    lo = -min(rp)                                # collective range where roll/pitch fit
    hi = t_max - max(rp)
    if lo <= hi:
        b0 = lo if base < lo else (hi if base > hi else base)        # roll/pitch first
        m = collective_margin * abs(thrust) * 0.25
        w_lo, w_hi = max(lo, b0 - m), min(hi, b0 + m)              # window for yaw
        y_lo = max(-(r + v) for r, v in zip(rp, yw))                 # full yaw fits in
        y_hi = min(t_max - r - v for r, v in zip(rp, yw))            # [y_lo, y_hi]
        c_lo, c_hi = max(w_lo, y_lo), min(w_hi, y_hi)
        if c_lo <= c_hi:
            b = c_lo if b0 < c_lo else (c_hi if b0 > c_hi else b0)
            s = 1.0
        else:                                    # best partial yaw inside the window
            best = None
            for b in (w_lo, w_hi, b0):
                sc = _yaw_scale(b, rp, yw, t_max)
                if best is None or sc > best[0] + 1e-15:
                    best = (sc, b)
            s, b = best
        t = [b + rp[i] + s * yw[i] for i in range(4)]
    else:                                        # roll/pitch alone exceed the thrust range
        k = t_max / (max(rp) - min(rp))
        rps = [k * r for r in rp]
        b = -min(rps)
        t = [b + r for r in rps]
    t = [0.0 if v < 0.0 else (t_max if v > t_max else v) for v in t]   # rounding at the bounds
    duty = tuple(math.sqrt(v / lambda_t) for v in t)
    ta = forward(t, arm, kappa)
    return duty, tuple(t), ta[:3], True

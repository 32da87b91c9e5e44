"""Fixed-time extended state observer (FTESO), paper Eq. 27-30, with docs/deviations.md O1-O5.

Per axis `i` the observer estimates `xi1 = rho_i`, `xi2 = rho_dot_i` and the lumped disturbance
`xi3 = Delta_mu_i` of `xi1_dot = xi2`, `xi2_dot = xi3 + mu`, `xi3_dot = zeta`, `|zeta| <= L`
(Eq. 27-28), from the measured `xi1` and the applied auxiliary input `mu` only.

With `e = xi1_hat - xi1` and `e_bar = e / delta` the injections of Eq. 29 are

    |e| <= delta (Levant, theta = 1):   g1 = alpha1 [e_bar]^(2/3),  g2 = alpha2/delta [e_bar]^(1/3),
                                        g3 = alpha3/delta^2 sign(e)
    |e| >  delta (uniform, theta = 0):  g1 = beta1 [e_bar]^(1+eps),
                                        g2 = beta2/delta [e_bar]^(1+2eps),
                                        g3 = beta3/delta^2 [e_bar]^(1+3eps)

and `xi1_hat_dot = xi2_hat - g1`, `xi2_hat_dot = xi3_hat + mu - g2`, `xi3_hat_dot = -g3`.

- O1: the switch uses `|e|`, not the signed `e` printed in Eq. 29.
- O2: `alpha = (2 L'^(1/3), 2.12 L'^(2/3), 1.1 L')` with `L' = delta^2 L` (the bound of the
  time-scaled system Eq. 34). In real time the Levant branch is then Levant's non-recursive
  second-order differentiator with bound `L` whatever `delta` (`g1 = 2 L^(1/3) |e|^(2/3) sign e`,
  `g2 = 2.12 L^(2/3) |e|^(1/3) sign e`, `g3 = 1.1 L sign e`); `delta` sets the switching level and
  the speed of the uniform branch, whose linear part has characteristic polynomial
  `s^3 + 2 w0 s^2 + 2.12 w0^2 s + 1.1 w0^3`, `w0 = (L / delta)^(1/3)` (poles at
  `w0 * (-0.982, -0.509 +- 0.928j)`, largest modulus `1.0585 w0`). Settling time in real time is
  `delta T`, T that of Eq. 34.
- O3: `beta = alpha`, Hurwitz (`beta1 beta2 = 4.24 L'> 1.1 L' = beta3`) and continuous at
  `|e| = delta`.
- O4: the uniform branch's poles grow like `|e_bar|^eps`; that growth factor is capped so that
  `h * (largest pole) <= hpole_max` (0.5 by default), otherwise explicit sampling diverges for
  large errors. The state is advanced by the exact zero-order-hold solution of the integrator
  chain with the injections and `mu` held over the sample (third order in `h` for `xi1_hat`,
  better than Euler). The sign term moves `xi3_hat` by `1.1 L h` per sample: the chatter floor.
- Small errors (same idea as O4, at the other end): sampled, Levant's branch has unbounded gain
  as `e -> 0` (`|e|^(2/3)`, `|e|^(1/3)`, `sign e`) and settles into a two-sample cycle whose
  centre is *arbitrary* within `+-1.1 L h / 2`: a constant estimation bias (0.055 1/s^2 for
  L = 100 at 1 kHz, i.e. up to 0.6 deg of steady attitude error through the law's gain). Below
  `e_lin = L / w^3` the injections are therefore replaced by their secants at `e_lin`
  (continuous there): a linear observer with the Levant polynomial's poles times `w`
  (`s^3 + 2 w s^2 + 2.12 w^2 s + 1.1 w^3`), `w` at most `hpole_max / (1.0585 h)` (472 rad/s at
  1 kHz, `e_lin = 1e-6` for L = 100; a `lin_bandwidth` above that is capped with a warning,
  `lin_bandwidth_capped`). The sampled observer then converges to the exact value
  instead of cycling; its xi3 error for a disturbance ramping at the bound L is `1.93 L / w`.
  This is also the observer's largest small-signal bandwidth, which the loop must tolerate:
  the yaw channel, whose rotors' reaction torque acts as a lead (high-frequency gain about 11
  with the nominal inertia), is unstable with a linear observer above about 150 rad/s, so yaw
  gets `lin_bandwidth = 80 rad/s`.
- O5: Theorem 1 rests on Angulo-Moreno-Fridman (2013), whose switch is triggered by time; the
  error-triggered switch used here (the paper's) converges in the tests but that proof does not
  cover it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

LEVANT_LAMBDA = (2.0, 2.12, 1.1)      # non-recursive Levant gains for 1, 2/3, 1/3 powers (O2)
POLE_MODULUS = 1.0585                 # largest |root| of s^3 + 2 s^2 + 2.12 s + 1.1


@dataclass(frozen=True)
class FtesoAxisGains:
    """Precomputed real-time coefficients for one axis (see module docstring)."""

    delta: float      # switching level on |e| (MRP, dimensionless)
    epsilon: float    # exponent offset of the uniform branch
    a1: float         # Levant: 2 L^(1/3)
    a2: float         # Levant: 2.12 L^(2/3)
    a3: float         # Levant: 1.1 L
    u1: float         # uniform branch, linear part acting on e: 2 w0
    u2: float         # 2.12 w0^2
    u3: float         # 1.1 w0^3
    f_cap: float      # cap on the growth factor |e/delta|^eps
    e_lin: float = 0.0  # below this |e| Levant's branch is replaced by its secant (linear) form

    @classmethod
    def design(cls, bound_l: float, delta: float, epsilon: float, h: float,
               hpole_max: float = 0.5, lin_bandwidth: float = math.inf) -> "FtesoAxisGains":
        """Gains from the disturbance-derivative bound `L` (1/s^3), `delta`, `epsilon`, sample `h`.

        `lin_bandwidth` (rad/s) sets the small-error linear zone `e_lin = L / w^3` with
        `w = min(lin_bandwidth, hpole_max / (1.0585 h))`; 0 disables it (plain Levant branch).
        Raises ValueError if even the uncapped linear part is too fast for the sample period
        (`1.0585 (L/delta)^(1/3) h > hpole_max`).
        """
        if not bound_l > 0.0:
            raise ValueError(f"L = {bound_l!r} 1/s3; allowed: > 0")
        if not delta > 0.0:
            raise ValueError(f"delta = {delta!r}; allowed: > 0")
        if not epsilon >= 0.0:
            raise ValueError(f"epsilon = {epsilon!r}; allowed: >= 0")
        l1, l2, l3 = LEVANT_LAMBDA
        w0 = (bound_l / delta) ** (1.0 / 3.0)
        hp = POLE_MODULUS * w0 * h
        if hp > hpole_max:
            raise ValueError(
                f"FTESO too fast for the sample period: 1.0585 (L/delta)^(1/3) h = {hp:.3g} "
                f"(L = {bound_l:g}, delta = {delta:g}, h = {h:g} s); allowed: <= {hpole_max:g}; "
                "lower L or raise delta")
        # Levant's branch linearised below e_lin, where its secant gains make a linear observer
        # with poles of modulus 1.0585 w (at most hpole_max / h)
        w_lin = min(lin_bandwidth, lin_bandwidth_cap(h, hpole_max))
        w3 = w_lin ** 3                  # 0.0 for a tiny w_lin: the zone is then capped at delta
        e_lin = (bound_l / w3 if w3 > 0.0 else math.inf) if w_lin > 0.0 else 0.0
        return cls(delta=delta, epsilon=epsilon,
                   a1=l1 * bound_l ** (1.0 / 3.0), a2=l2 * bound_l ** (2.0 / 3.0), a3=l3 * bound_l,
                   u1=l1 * w0, u2=l2 * w0 * w0, u3=l3 * w0 ** 3,
                   f_cap=hpole_max / hp, e_lin=min(e_lin, delta))

    def __post_init__(self):
        # the secant gains of the linear zone, `a_i e_lin^((3-i)/3) / e_lin` (the same products,
        # in the same order, as evaluating them per sample)
        if self.e_lin > 0.0:
            k = 1.0 / self.e_lin
            c = self.e_lin ** (1.0 / 3.0)
            lin = (self.a1 * c * c * k, self.a2 * c * k, self.a3 * k)
        else:
            lin = (0.0, 0.0, 0.0)
        object.__setattr__(self, "lin", lin)

    @property
    def w0(self) -> float:
        return self.u1 / LEVANT_LAMBDA[0]

    @property
    def w_lin(self) -> float:
        """Bandwidth (rad/s) of the linear zone as designed: `(L / e_lin)^(1/3)`, 0 without one
        (larger than asked only where `e_lin` was limited to `delta`)."""
        return (self.a3 / LEVANT_LAMBDA[2] / self.e_lin) ** (1.0 / 3.0) if self.e_lin > 0 else 0.0


def lin_bandwidth_cap(h: float, hpole_max: float = 0.5) -> float:
    """Largest linear-zone bandwidth (rad/s) the sample period `h` allows:
    `hpole_max / (1.0585 h)`, so that `h * (largest pole) <= hpole_max` (module doc)."""
    return hpole_max / (POLE_MODULUS * h)


def lin_bandwidth_capped(axis: int, asked: float, h: float, hpole_max: float) -> str | None:
    """One line saying that `lin_bandwidth[axis]` = `asked` is above the cap and what is used
    instead, or None if it is not (the FMU logs it as a warning, docs/deviations.md#o6)."""
    cap = lin_bandwidth_cap(h, hpole_max)
    if not asked > cap:
        return None
    return (f"lin_bandwidth[{axis}] = {asked:g} rad/s capped at {cap:.4g} rad/s = hpole_max / "
            f"(1.0585 sample_period) with hpole_max {hpole_max:g}, sample_period {h:g} s: the cap "
            "keeps the sampled observer stable")


def injection(e: float, g: FtesoAxisGains) -> tuple[float, float, float, bool]:
    """Injections `(g1, g2, g3)` of Eq. 29 for error `e = xi1_hat - xi1`, and whether Levant's
    branch is active (`theta = 1`)."""
    ae = abs(e)
    if ae <= g.delta:                       # theta = 1 (O1: on |e|)
        if ae < g.e_lin:                    # sampled-gain cap at small errors (see module doc)
            l1, l2, l3 = g.lin
            return l1 * e, l2 * e, l3 * e, True
        c = ae ** (1.0 / 3.0)               # |e|^(1/3)
        sg = 1.0 if e > 0.0 else -1.0
        return g.a1 * c * c * sg, g.a2 * c * sg, g.a3 * sg, True
    f = (ae / g.delta) ** g.epsilon          # growth factor |e_bar|^eps (> 1 here)
    if f > g.f_cap:                          # O4 cap
        f = g.f_cap
    return g.u1 * f * e, g.u2 * f * f * e, g.u3 * f * f * f * e, False


def chain_steps(h: float) -> tuple[float, float, float]:
    """`(h, h^2/2, h^3/6)`: the sample period's powers that `chain_update` takes."""
    return h, 0.5 * h * h, h * h * h / 6.0


def chain_update(z1: float, z2: float, z3: float, g1: float, g2: float, g3: float,
                 mu: float, steps: tuple[float, float, float]) -> tuple[float, float, float]:
    """Exact ZOH solution over `h` of `z1' = z2 - g1, z2' = z3 + mu - g2, z3' = -g3` with the
    injections and `mu` held (O4's higher-order update); `steps = chain_steps(h)`."""
    h, h2, h3 = steps
    a2 = z3 + mu - g2
    return (z1 + h * (z2 - g1) + h2 * a2 - h3 * g3,
            z2 + h * a2 - h2 * g3,
            z3 - h * g3)


def linear_eso_injection(e: float, omega_o: float) -> tuple[float, float, float]:
    """Gao's linear ESO injections for bandwidth `omega_o` (all poles at `-omega_o`):
    `(3 w e, 3 w^2 e, w^3 e)`. Used by the conventional ADRC baseline (docs/deviations.md#b1)."""
    return 3.0 * omega_o * e, 3.0 * omega_o * omega_o * e, omega_o * omega_o * omega_o * e

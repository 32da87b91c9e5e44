"""The free parameters `cosim tune` may move, per algorithm, with their search ranges.

Declared here, beside the variable table (`interface.py`), so that a new parameter gets its
range where it is defined. Each entry is one dimension of the search: a scalar parameter, or a
group of elements of a vector parameter that take one value (roll and pitch share one: the
airframe is symmetric about them; yaw has its own). Ranges span about a decade either side of
the default, on a log scale (gains and bandwidths act by ratios). `per_sample_max` bounds
`value * sample_period` where the sampled observer has a stability limit, so the search never
proposes what the FMU would refuse (ADRC: omega_o h <= 0.5) or silently cap (FTESO linear zone:
w h <= hpole_max / 1.0585 with the default hpole_max 0.5). docs/tuning.md explains the choice.
"""
from __future__ import annotations

from dataclasses import dataclass

ALGORITHMS = {0: "ftadrc", 1: "adrc"}       # the `algorithm` parameter's values


@dataclass(frozen=True)
class Tunable:
    name: str                        # the FMU parameter
    elements: tuple[int, ...]        # 1-based elements sharing this value; () for a scalar
    low: float
    high: float
    log: bool = True
    per_sample_max: float | None = None   # value * sample_period <= this

    @property
    def label(self) -> str:
        """`L[1,2]`, `k1`: how history.csv and the CLI's --params name the dimension."""
        if not self.elements:
            return self.name
        return f"{self.name}[{','.join(map(str, self.elements))}]"

    def variables(self) -> list[str]:
        """The FMU variable names this dimension sets."""
        return [self.name] if not self.elements else [f"{self.name}[{i}]" for i in self.elements]


RP, YAW = (1, 2), (3,)
FTESO_LINEAR_LIMIT = 0.5 / 1.0585   # hpole_max / POLE_MODULUS (fteso.py), default hpole_max

TUNABLE: dict[str, tuple[Tunable, ...]] = {
    "ftadrc": (
        Tunable("L", RP, 10.0, 5000.0),
        Tunable("L", YAW, 0.5, 500.0),
        Tunable("k1", (), 7.0, 700.0),
        Tunable("k2", (), 1.0, 100.0),
        Tunable("C", RP, 0.5, 50.0),
        Tunable("C", YAW, 3.0, 300.0),
        Tunable("td_r", RP, 0.1, 10.0),
        Tunable("td_r", YAW, 0.05, 5.0),
        Tunable("lin_bandwidth", RP, 20.0, 470.0, per_sample_max=FTESO_LINEAR_LIMIT),
        Tunable("lin_bandwidth", YAW, 10.0, 150.0, per_sample_max=FTESO_LINEAR_LIMIT),
    ),
    "adrc": (
        Tunable("adrc_omega_o", RP, 5.0, 470.0, per_sample_max=0.5),
        Tunable("adrc_omega_o", YAW, 2.0, 150.0, per_sample_max=0.5),
        Tunable("adrc_c", RP, 0.1, 10.0),
        Tunable("adrc_c", YAW, 0.1, 10.0),
        Tunable("adrc_h1", RP, 0.005, 1.0),
        Tunable("adrc_h1", YAW, 0.005, 1.0),
        Tunable("adrc_r1", RP, 10.0, 1000.0),
        Tunable("adrc_r1", YAW, 10.0, 1000.0),
    ),
}

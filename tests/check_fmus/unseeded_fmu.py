"""Broken on purpose: measurement noise from an unseeded generator, different every run."""
import math
import random

from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from pythonfmu.enums import Fmi2Status


class Unseeded(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.rng = random.Random()      # seeded from the operating system: not reproducible
        self.u = 1.0
        self.x = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="rate"))
        self.register_variable(Real("x", causality=Fmi2Causality.output, description="integral"))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    description="x with measurement noise"))

    def do_step(self, t, h):
        if not math.isfinite(self.u):
            self.log(f"u = {self.u} at t = {t}", Fmi2Status.error)
            return False
        self.x += self.u * h
        self.y = self.x + 1e-3 * self.rng.gauss(0.0, 1.0)
        return True

"""Broken on purpose: its output counts doStep calls, so it depends on the importer's step."""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from pythonfmu.enums import Fmi2Status


class StepCounter(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 1.0
        self.x = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="rate"))
        self.register_variable(Real("x", causality=Fmi2Causality.output,
                                    description="u times the number of steps (wrong)"))

    def do_step(self, t, h):
        if not math.isfinite(self.u):
            self.log(f"u = {self.u} at t = {t}", Fmi2Status.error)
            return False
        self.x += self.u * 1e-3        # per step instead of per second
        return True

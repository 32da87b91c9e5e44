"""A well-behaved plain pythonfmu FMU: x' = u, a NaN or inf input refused with fmi2Discard."""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from pythonfmu.enums import Fmi2Status


class Integrator(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 1.0
        self.x = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="rate"))
        self.register_variable(Real("x", causality=Fmi2Causality.output, description="integral"))

    def do_step(self, t, h):
        if not math.isfinite(self.u):
            self.log(f"u = {self.u} at t = {t}", Fmi2Status.error)
            return False
        self.x += self.u * h
        return True

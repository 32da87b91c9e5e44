"""Broken on purpose: a NaN or inf input aborts the process that hosts it."""
import math
import os

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class NanAbort(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 1.0
        self.x = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input, description="rate"))
        self.register_variable(Real("x", causality=Fmi2Causality.output, description="integral"))

    def do_step(self, t, h):
        if not math.isfinite(self.u):
            os.abort()
        self.x += self.u * h
        return True

"""A user's replacement for the project's MotorProp FMU: four first-order motors, thrust k w^2.

Plain pythonfmu, no project code inside. Each rotor's speed follows its command
w_cmd = effectiveness * duty * rotor_speed_max with time constant tau, solved exactly over the
step (so the result does not depend on the importer's step size):
    w(t + h) = w_cmd + (w(t) - w_cmd) exp(-h / tau)
thrust T = k_thrust w^2, drag torque Q = k_torque w^2, motor torque = Q + J dw/dt, current =
motor torque / torque_constant. The defaults match the shipped controller's lambda_T = k w_max^2
and lambda_Q, so paper_simulation flies with this motor unchanged.
Build: python examples/user_motor/build.py
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

SIGNALS = [  # name, causality, size, start, description  (units: build.py)
    ("duty", "input", 4, 0.85947, "ESC command in [0, 1]"),
    ("effectiveness", "input", 4, 1.0, "actuator effectiveness multiplying the duty"),
    ("wind_ned", "input", 3, 0.0, "wind velocity, earth NED (ignored by this model)"),
    ("rho", "input", 3, 0.0, "attitude MRP (ignored by this model)"),
    ("omega", "input", 3, 0.0, "body rate (ignored by this model)"),
    ("thrust", "output", 4, 0.0, "rotor thrust k_thrust w^2"),
    ("drag_torque", "output", 4, 0.0, "rotor drag torque k_torque w^2"),
    ("motor_torque", "output", 4, 0.0, "motor torque on the rotor, Q + J dw/dt"),
    ("rotor_speed", "output", 4, 0.0, "rotor speed w"),
    ("current", "output", 4, 0.0, "motor current, motor torque / torque_constant"),
]
PARAMETERS = [  # name, start, description
    ("time_constant", 1 / 30, "time constant tau of the rotor speed"),
    ("rotor_speed_max", 551.234, "rotor speed at duty 1"),
    ("k_thrust", 8.7413e-5, "thrust coefficient k_thrust"),
    ("k_torque", 2.6486e-6, "drag torque coefficient k_torque"),
    ("rotor_inertia", 4e-4, "rotor inertia J"),
    ("torque_constant", 0.0239, "motor torque constant"),
]


class UserMotor(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = "first-order motors with thrust k w^2 (examples/user_motor)"
        self.v = {}
        for base, causality, n, start, text in SIGNALS:
            for i in range(1, n + 1):
                self._add(f"{base}[{i}]", causality, start, f"{text} ({i})")
        for name, start, text in PARAMETERS:
            self._add(name, "parameter", start, text)

    def _add(self, name, causality, start, text):
        self.v[name] = float(start)
        self.register_variable(Real(
            name, causality=getattr(Fmi2Causality, causality), description=text,
            variability=Fmi2Variability.fixed if causality == "parameter" else None,
            getter=lambda: self.v[name],
            setter=None if causality == "output" else lambda x: self.v.__setitem__(name, x)))

    def command(self, i):
        clip = lambda x: min(max(x, 0.0), 1.0)  # noqa: E731
        return clip(self.v[f"effectiveness[{i}]"]) * clip(self.v[f"duty[{i}]"]) \
            * self.v["rotor_speed_max"]

    def exit_initialization_mode(self):
        for i in range(1, 5):             # start in steady state at the start duty
            self.publish(i, self.command(i), 0.0)

    def do_step(self, t, h):
        bad = [n for n, x in self.v.items() if not math.isfinite(x)]
        if bad:                           # refuse the step, keep the state (fmi2Discard)
            self.log(f"UserMotor: {bad[0]} = {self.v[bad[0]]} at t = {t:g} s; allowed: a "
                     "finite number", Fmi2Status.error)
            return False
        decay = math.exp(-h / self.v["time_constant"])
        for i in range(1, 5):
            w_cmd = self.command(i)
            w = w_cmd + (self.v[f"rotor_speed[{i}]"] - w_cmd) * decay
            self.publish(i, w, (w_cmd - w) / self.v["time_constant"])
        return True

    def publish(self, i, w, w_dot):
        v = self.v
        v[f"rotor_speed[{i}]"] = w
        v[f"thrust[{i}]"] = v["k_thrust"] * w * w
        v[f"drag_torque[{i}]"] = v["k_torque"] * w * w
        v[f"motor_torque[{i}]"] = v[f"drag_torque[{i}]"] + v["rotor_inertia"] * w_dot
        v[f"current[{i}]"] = v[f"motor_torque[{i}]"] / v["torque_constant"]

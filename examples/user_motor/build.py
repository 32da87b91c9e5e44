"""Build UserMotor.fmu beside this file: `python examples/user_motor/build.py`.

pythonfmu writes no units; `build_fmu` adds them (a vector base name covers its elements)."""
from pathlib import Path

from cosim.testing import build_fmu

UNITS = {"duty": "", "effectiveness": "", "wind_ned": "m/s", "rho": "", "omega": "rad/s",
         "thrust": "N", "drag_torque": "N.m", "motor_torque": "N.m", "rotor_speed": "rad/s",
         "current": "A", "time_constant": "s", "rotor_speed_max": "rad/s", "k_thrust": "N.s2",
         "k_torque": "N.m.s2", "rotor_inertia": "kg.m2", "torque_constant": "N.m/A"}

if __name__ == "__main__":
    here = Path(__file__).resolve().parent
    print(build_fmu(here / "user_motor_fmu.py", here, units=UNITS))

"""Load case of a transient run (MODEL.md section 5): inflation, deflection ramp, hold."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import ParameterError

INFLATIONS = ("equilibrium", "step")


@dataclass(frozen=True)
class Scenario:
    """Road deflection d(t): 0 until ``ramp_start``, a C2-smooth ramp (quintic smoothstep) to
    ``deflection`` over ``ramp_time``, then held for ``hold_time``. Times in s, lengths in m.

    ``inflation``: "equilibrium" starts from the inflated equilibrium (MODEL.md 5.1 [decision]);
    "step" starts undeformed with the inflation load applied as a step at t = 0 and ramps the road
    after ``inflation_time``. ``drop_velocity`` (m/s, towards the road) starts the belt moving as a
    rigid body: a drop test.
    """

    deflection: float
    ramp_time: float = 0.05
    hold_time: float = 0.15
    inflation: str = "equilibrium"
    inflation_time: float = 0.02
    drop_velocity: float = 0.0

    def __post_init__(self):
        for name in ("ramp_time", "hold_time", "inflation_time"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)) or value < 0 or value > 100:
                raise ParameterError(f"{name} = {value!r} s is out of range; valid range is [0, 100] s")
        if self.ramp_time <= 0:
            raise ParameterError(f"ramp_time = {self.ramp_time!r} s is out of range; valid range is (0, 100] s")
        if not (isinstance(self.drop_velocity, (int, float)) and abs(self.drop_velocity) <= 100):
            raise ParameterError(f"drop_velocity = {self.drop_velocity!r} m/s is out of range; valid range is [-100, 100]")
        if self.inflation not in INFLATIONS:
            raise ParameterError(f"inflation must be one of {INFLATIONS}, got {self.inflation!r}")

    @property
    def ramp_start(self) -> float:
        return self.inflation_time if self.inflation == "step" else 0.0

    @property
    def end_time(self) -> float:
        return self.ramp_start + self.ramp_time + self.hold_time

    def deflection_at(self, t, target=None, ramp_time=None, ramp_start=None):
        """(d, dd/dt) at time t; works on floats, numpy arrays and CasADi expressions."""
        return ramp(t, self.deflection if target is None else target,
                    self.ramp_time if ramp_time is None else ramp_time,
                    self.ramp_start if ramp_start is None else ramp_start)


def ramp(t, D, T, t0):
    """(d, dd/dt) of the C2-smooth ramp (quintic smoothstep) from 0 at t0 to D at t0 + T; floats,
    numpy arrays or CasADi expressions."""
    symbolic = any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in (t, D, T, t0))
    clip = (lambda v: ca.fmin(ca.fmax(v, 0), 1)) if symbolic else (lambda v: np.clip(v, 0.0, 1.0))
    x = clip((t - t0) / T)
    shape = x**3 * (10 - 15 * x + 6 * x**2)
    rate = 30 * x**2 * (1 - x) ** 2 / T
    return D * shape, D * rate

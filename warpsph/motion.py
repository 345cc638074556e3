"""Forced tank motion x_tank(t) and its derivatives, on the host in float64 (no Warp).

``TankMotion.state(t)`` gives (x, v, a): displacement [m], velocity [m/s], acceleration [m/s^2].
A sine may start smoothly: x = r(t) A sin(w t + phase) with r the quintic smoothstep
10 s^3 - 15 s^4 + 6 s^5 of s = t / ramp (1 after the ramp): x, v and a stay continuous, and the
velocity and acceleration differentiate r too.
"""

from __future__ import annotations

import math

import numpy as np


class TankMotion:
    """From the case's [motion] table."""

    def __init__(self, motion):
        self.kind = motion.kind
        self.frame = motion.frame
        self.amplitude, self.period, self.phase, self.ramp = motion.amplitude, motion.period, motion.phase, motion.ramp
        if self.kind == "table":
            data = np.loadtxt(motion.table, delimiter=",", comments="#", ndmin=2)
            self.t_tab, self.x_tab = data[:, 0], data[:, 1]
            self.v_tab = np.gradient(self.x_tab, self.t_tab)
            self.a_tab = np.gradient(self.v_tab, self.t_tab)

    @property
    def moving(self) -> bool:
        return self.kind != "none"

    def _ramp(self, t: float) -> tuple[float, float, float]:
        """r, r', r'' of the smooth start (C2: r' and r'' vanish at both ends)."""
        if self.ramp <= 0.0 or t >= self.ramp:
            return 1.0, 0.0, 0.0
        u, k = t / self.ramp, 1.0 / self.ramp
        r = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
        dr = 30.0 * u * u * (1.0 - u) ** 2 * k
        ddr = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) * k * k
        return r, dr, ddr

    def state(self, t: float) -> tuple[float, float, float]:
        """(x [m], v [m/s], a [m/s^2]) of the tank at time t [s]."""
        if self.kind == "none":
            return 0.0, 0.0, 0.0
        if self.kind == "table":
            return (float(np.interp(t, self.t_tab, self.x_tab)), float(np.interp(t, self.t_tab, self.v_tab)),
                    float(np.interp(t, self.t_tab, self.a_tab)))
        w = 2.0 * math.pi / self.period
        s, c = math.sin(w * t + self.phase), math.cos(w * t + self.phase)
        f, df, ddf = self.amplitude * s, self.amplitude * w * c, -self.amplitude * w * w * s
        r, dr, ddr = self._ramp(t)
        return r * f, dr * f + r * df, ddr * f + 2.0 * dr * df + r * ddf

"""How well the fluid keeps its volume: two measures the runner reports (host reads between steps).

- ``area_drift`` [-]: the area the fluid fills against its area at t = 0, from the inner particles'
  kernel sums s_i = sum_j V_j W_ij (number density times V): A / A_0 - 1 = <s>_0 / <s> - 1. An
  incompressible fluid keeps it at 0; a projection that lets the particles spread or crowd does not.
- ``level_drift`` [-]: the mean free-surface height over wave-gauge stations across the tank (every
  two spacings, at most 64 of them, the probes' kernel-sum crossing of 1/2, dry stations left out), minus its value at
  t = 0, over the initial mean depth. It also moves with the flow (a wave's mean over the stations is
  not exactly the still level; spray lifts it; a lid caps it): read it in still water, or averaged
  over periods of a steady slosh.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .kernels import diagnostics
from .kernels import probes as kp
from .kernels.neighbors import Sight, sight_struct
from .probes import surface_height


class VolumeMonitor:
    """Measures of the fluid's volume for a Simulation's model and solver (see module docstring)."""

    def __init__(self, model, solver):
        self.model, self.solver = model, solver
        d, m = model.device, model
        self.sums = wp.zeros(2, dtype=float, device=d)
        n_st = min(64, max(1, int(m.tank_length / (2.0 * m.dx))))  # every 2 dx, at most 64: a mean level
        xs = (np.arange(n_st) + 0.5) * (m.tank_length / n_st)
        self.station_x = wp.array(xs.astype(np.float32), dtype=float, device=d)
        self.dy = m.dx / 4.0
        top = m.tank_height + 0.5 * m.tank_length
        self.points = int(math.ceil(top / self.dy)) + 1
        self.fraction = wp.zeros((n_st, self.points), dtype=float, device=d)
        self.stations = kp.GaugeLines()  # the level's vertical lines
        self.stations.x, self.stations.y0, self.stations.dy = self.station_x, 0.0, self.dy
        self.s0 = None
        self.level0 = None

    def sight(self, offset: float) -> Sight:
        """The solver's grid and the model's thin plates, the tank displaced by offset [m] along x."""
        m = self.model
        return sight_struct(self.solver.grid.id, m.side_tag, m.thin_plate_array, wp.vec2(offset, 0.0))

    def mean_inner_sum(self, state, offset: float = 0.0) -> float:
        """<s_i> over the inner fluid rows (row types of the last step; the solver's grid must hold state.x;
        offset: the tank's displacement [m], for the thin plates' sight lines)."""
        m, so = self.model, self.solver
        self.sums.zero_()
        wp.launch(diagnostics.sum_inner_kernel_sums, dim=m.n_fluid,
                  inputs=[self.sight(offset), so.particles(state), m.params],
                  outputs=[self.sums], device=m.device)
        sums = self.sums.numpy()
        s, n = sums[diagnostics.SUM_KERNEL_SUMS], sums[diagnostics.SUM_ROWS]
        return float(s / n) if n > 0 else math.nan

    def mean_level(self, state, offset: float = 0.0) -> float:
        """Mean surface height [m] over the stations (tank frame); the solver's grid must hold state.x."""
        m = self.model
        wp.launch(kp.sample_fluid_fraction, dim=self.fraction.shape,
                  inputs=[self.sight(offset), state.x, self.stations, m.params],
                  outputs=[self.fraction], device=m.device)
        levels = np.array([surface_height(f, self.dy) for f in self.fraction.numpy()])
        return float(np.nanmean(levels)) if np.isfinite(levels).any() else math.nan

    def measure(self, state, offset: float = 0.0) -> dict:
        """{"area_drift", "level_drift", "mean_level" [m]}; the first call sets the reference (t = 0)."""
        s, level = self.mean_inner_sum(state, offset), self.mean_level(state, offset)
        if self.s0 is None:
            self.s0, self.level0 = s, level
        return {"area_drift": self.s0 / s - 1.0 if s > 0 else math.nan,
                "level_drift": (level - self.level0) / self.level0 if self.level0 else math.nan,
                "mean_level": level}

    def reference(self) -> dict:
        """The t = 0 values (a checkpoint keeps them, so a resumed run measures from the same start)."""
        return {"s0": self.s0, "level0": self.level0}

    def restore(self, ref: dict) -> None:
        if ref.get("s0") is not None:
            self.s0, self.level0 = float(ref["s0"]), float(ref["level0"])

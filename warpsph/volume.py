"""How well the fluid keeps its volume: measures the runner reports (host reads between steps).

- ``area_drift`` [-]: the area the fluid fills against its area at t = 0, A / A_0 - 1. A is the area
  of the region where the fluid's kernel sum f(q) = sum_j V_j W(q - x_j) is at least 1/2, integrated
  over vertical lines across the tank (the level's stations, points every dx/4, the crossings
  interpolated): 1/2 is where f crosses the surface of a flat fluid and a wall's face, so A is the
  fluid's own area, whatever the surface's shape (overturning, a wave, spray: a lone drop's f stays
  under 0.35). It does not read the particles' order: inside the water f is about 1, ordered or not.
- ``kernel_sum_drift`` [-]: <s>_0 / <s> - 1 from the inner particles' kernel sums s_i = sum_j V_j W_ij.
  It reads a fluid that spread or crowded, but also disorder: with the kernel's support of 2.6
  spacings a lattice jittered by +-0.2 to 0.3 spacings at the same density has a mean kernel sum
  1.4 to 3.5 % above the lattice's (docs/volume.md), so a flow that loses its start lattice reads
  1-3 % "compressed". The packing's measure, not the volume's.
- ``level_drift`` [-]: the mean free-surface height over the same stations (the crossing of 1/2,
  dry stations left out), minus its value at t = 0, over the initial mean depth. It also moves with
  the flow (a wave's mean over the stations is not exactly the still level; spray lifts it; a lid
  caps it): read it in still water, or averaged over periods of a steady slosh.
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
        xs = station_lines(m.tank_length, n_st, m.baffle_rectangles, m.dx)
        self.station_x = wp.array(xs.astype(np.float32), dtype=float, device=d)
        self.dy = m.dx / 4.0
        top = m.tank_height + 0.5 * m.tank_length
        self.points = int(math.ceil(top / self.dy)) + 1
        self.fraction = wp.zeros((n_st, self.points), dtype=float, device=d)
        self.stations = kp.GaugeLines()  # the level's vertical lines
        self.stations.x, self.stations.y0, self.stations.dy = self.station_x, 0.0, self.dy
        self.s0 = None
        self.level0 = None
        self.area0 = None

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

    def sample(self, state, offset: float = 0.0) -> np.ndarray:
        """The fluid's kernel sum f [-] at the stations' points, (stations, points), tank frame; the
        solver's grid must hold state.x."""
        m = self.model
        wp.launch(kp.sample_fluid_fraction, dim=self.fraction.shape,
                  inputs=[self.sight(offset), state.x, self.stations, m.params],
                  outputs=[self.fraction], device=m.device)
        return self.fraction.numpy()

    def mean_level(self, state, offset: float = 0.0, fraction: np.ndarray | None = None) -> float:
        """Mean surface height [m] over the stations (tank frame); the solver's grid must hold state.x."""
        f = self.sample(state, offset) if fraction is None else fraction
        levels = np.array([surface_height(col, self.dy) for col in f])
        return float(np.nanmean(levels)) if np.isfinite(levels).any() else math.nan

    def area(self, fraction: np.ndarray) -> float:
        """[m^2] the area where the sampled kernel sum is at least 1/2 (module docstring)."""
        return wet_area(fraction, self.dy, self.model.tank_length / fraction.shape[0])

    def measure(self, state, offset: float = 0.0) -> dict:
        """{"area_drift", "kernel_sum_drift", "level_drift", "mean_level" [m], "area" [m^2]}; the first
        call sets the reference (t = 0)."""
        f = self.sample(state, offset)
        s, level, area = self.mean_inner_sum(state, offset), self.mean_level(state, offset, f), self.area(f)
        if self.s0 is None:
            self.s0, self.level0, self.area0 = s, level, area
        return {"area_drift": area / self.area0 - 1.0 if self.area0 else math.nan,
                "kernel_sum_drift": self.s0 / s - 1.0 if s > 0 else math.nan,
                "level_drift": (level - self.level0) / self.level0 if self.level0 else math.nan,
                "mean_level": level, "area": area}

    def reference(self) -> dict:
        """The t = 0 values (a checkpoint keeps them, so a resumed run measures from the same start)."""
        return {"s0": self.s0, "level0": self.level0, "area0": self.area0}

    def restore(self, ref: dict) -> None:
        if ref.get("s0") is not None:
            self.s0, self.level0 = float(ref["s0"]), float(ref["level0"])
        if ref.get("area0") is not None:
            self.area0 = float(ref["area0"])


def station_lines(length: float, n: int, baffles, dx: float) -> np.ndarray:
    """x [m] of n vertical station lines evenly across a tank of this length, each moved to a
    quarter spacing off any baffle's vertical face (baffles: snapped rectangles (x0, y0, x1, y1)
    [m]) it stood nearer than that: along a face the kernel sum is 1/2, the wet threshold itself,
    and a station on the face of a plate one spacing thick read 2.4 % more area after 1 s of still
    water (measured, 25 mm), which the volume term then took out of the fluid."""
    xs = (np.arange(n) + 0.5) * (length / n)
    faces = np.array([f for r in baffles for f in (r[0], r[2])], dtype=float)
    for k, x in enumerate(xs):
        if faces.size:
            f = faces[np.argmin(np.abs(faces - x))]
            if abs(x - f) < 0.25 * dx:
                xs[k] = f + (0.25 * dx if x >= f else -0.25 * dx)
    return xs


def wet_area(fraction: np.ndarray, dy: float, dx: float, level: float = 0.5) -> float:
    """[m^2] the measure of {f >= level} over columns of samples every dy [m] (rows: columns dx [m]
    wide): each interval between two samples counts whole where both are wet, the part up to the
    interpolated crossing where one is."""
    f0, f1 = fraction[:, :-1], fraction[:, 1:]
    w0, w1 = f0 >= level, f1 >= level
    both = w0 & w1
    one = w0 ^ w1
    with np.errstate(divide="ignore", invalid="ignore"):
        part = np.where(w0, f0 - level, f1 - level) / np.abs(f0 - f1)
    length = both.sum() * dy + float(np.sum(np.where(one, part, 0.0))) * dy
    return float(length * dx)

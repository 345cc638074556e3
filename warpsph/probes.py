"""Probes declared in the case file, evaluated on the device at output times.

Kinds: ``pressure`` (gauge pressure [Pa] at a point fixed to the tank, NaN with no fluid near it),
``wave_gauge`` (free-surface height [m] on a vertical line at x: the highest point where the fluid's
kernel sum crosses 1/2, so spray and lone drops above the surface are not read; NaN where dry),
``front`` (the water's leading edge [m]: the largest x of a fluid particle with at least ``min_neighbors``
fluid particles within 1.5 dx, or the smallest for ``direction = "-x"``) and
``force`` (the fluid's pressure force on a wall group [N/m, per unit depth]: two columns
``<name>_fx``, ``<name>_fy``; the sum over the group's submerged wall particles of -p_w a_w, a_w the
wall particle's wetted lattice faces as an area vector into the fluid, dx n_w on a flat wall).

A probe gives one CSV column, a force probe two: ``names`` and ``units`` list the columns.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .builder import BAFFLE0, TANK_SIDES
from .config import probe_columns
from .kernels import probes as kp
from .kernels.neighbors import sight_struct

UNITS = {"pressure": "Pa", "wave_gauge": "m", "front": "m", "force": "N/m"}


def force_groups(group: str) -> list[int]:
    """Wall-group ids (builder.TANK_LEFT ..., BAFFLE0 + b) a force probe's ``group`` sums over."""
    if group == "tank":
        return sorted(TANK_SIDES.values())
    what, _, which = group.partition(":")
    return [TANK_SIDES[which]] if what == "tank" else [BAFFLE0 + int(which)]


def probe_kind(probe) -> str:
    """The ``kind`` of a probe from the case file (msgspec keeps the tag on the class)."""
    return type(probe).__struct_config__.tag


class ProbeSet:
    """All probes of a case; ``sample(state, solver)`` returns one float per column, in case order
    (``names``: the columns, a probe's name or a force probe's ``<name>_fx``, ``<name>_fy``)."""

    def __init__(self, model, probes):
        self.model = model
        self.probes = list(probes)
        cols = [probe_columns(p) for p in self.probes]
        self.names = [c for cs in cols for c in cs]
        self.units = [UNITS[probe_kind(p)] for p, cs in zip(self.probes, cols) for _ in cs]
        d = model.device
        self._pressure = [k for k, p in enumerate(self.probes) if probe_kind(p) == "pressure"]
        self._gauges = [k for k, p in enumerate(self.probes) if probe_kind(p) == "wave_gauge"]
        self._fronts = [k for k, p in enumerate(self.probes) if probe_kind(p) == "front"]
        pts = np.array([self.probes[k].position for k in self._pressure], dtype=np.float64).reshape(-1, 2)
        for t in model.thin_plates:  # a point on a plate's mid-line: its side 1 (+x or +y), a hair off the line
            on = np.isclose(pts[:, t.axis], t.mid, rtol=0.0, atol=1e-6 * model.dx)
            pts[on, t.axis] = t.mid + 1e-3 * model.dx
        self.probe_x = wp.array(pts.astype(np.float32), dtype=wp.vec2, device=d)
        self.p_values = wp.zeros(len(self._pressure), dtype=float, device=d)
        gx = np.array([self.probes[k].x for k in self._gauges], dtype=np.float32)
        self.gauge_x = wp.array(gx, dtype=float, device=d)
        self.gauge_dy = model.dx / 4.0
        self.gauge_lines = kp.GaugeLines()
        self.gauge_lines.x, self.gauge_lines.y0, self.gauge_lines.dy = self.gauge_x, 0.0, self.gauge_dy
        top = model.tank_height + 0.5 * model.tank_length  # run-up above the walls is still read
        self.gauge_points = int(math.ceil(top / self.gauge_dy)) + 1
        self.fraction = wp.zeros((len(self._gauges), self.gauge_points), dtype=float, device=d)
        self.front = wp.zeros(1, dtype=float, device=d)
        self._forces = [k for k, p in enumerate(self.probes) if probe_kind(p) == "force"]
        self.group_force = wp.zeros(model.n_wall_groups, dtype=wp.vec2, device=d)

    def sample(self, state, solver, offset=(0.0, 0.0)) -> list[float]:
        """Probe values now, one per column (a host read). solver: its hash grid must hold this state's
        positions; force probes read the state's wall classification (row_type) of its last step.

        offset: tank displacement [m] from its rest position (tank-frame probes move with it).
        """
        m, d = self.model, self.model.device
        off = wp.vec2(*offset)
        sight = sight_struct(solver.grid.id, m.side_tag, m.thin_plate_array, off)
        out = [float("nan")] * len(self.probes)
        force = [None] * len(self.probes)
        if self._forces:
            self.group_force.zero_()
            wp.launch(kp.sum_wall_forces, dim=m.n_wall,
                      inputs=[state.p, state.row_type, m.wall_group, m.wall_face, state.wall_force, m.params],
                      outputs=[self.group_force], device=d)
            per_group = self.group_force.numpy().astype(np.float64)
            for k in self._forces:
                force[k] = per_group[force_groups(self.probes[k].group)].sum(axis=0)
        if self._pressure:
            wp.launch(kp.sample_pressure, dim=len(self._pressure),
                      inputs=[sight, solver.particles(state), self.probe_x, m.params],
                      outputs=[self.p_values], device=d)
            for k, val in zip(self._pressure, self.p_values.numpy()):
                out[k] = float(val)
        if self._gauges:
            wp.launch(kp.sample_fluid_fraction, dim=(len(self._gauges), self.gauge_points),
                      inputs=[sight, state.x, self.gauge_lines, m.params],
                      outputs=[self.fraction], device=d)
            for k, f in zip(self._gauges, self.fraction.numpy()):
                out[k] = surface_height(f, self.gauge_dy)
        for k in self._fronts:
            sign = -1.0 if self.probes[k].direction == "-x" else 1.0
            self.front.fill_(-np.inf)
            wp.launch(kp.sample_front, dim=m.n_fluid,
                      inputs=[solver.grid.id, state.x, off, sign, int(self.probes[k].min_neighbors), m.params],
                      outputs=[self.front], device=d)
            out[k] = sign * float(self.front.numpy()[0])
        row = []
        for k in range(len(self.probes)):
            row += [float(force[k][0]), float(force[k][1])] if force[k] is not None else [out[k]]
        return row


def surface_height(fraction: np.ndarray, dy: float, level: float = 0.5) -> float:
    """Height [m] of the highest crossing of ``level`` (from above it to below, going up) of a kernel
    sum sampled every dy from y = 0; NaN when the line is dry."""
    wet = fraction >= level
    if not wet.any():
        return float("nan")
    k = int(np.nonzero(wet)[0][-1])
    if k + 1 >= len(fraction):
        return k * dy
    f0, f1 = fraction[k], fraction[k + 1]
    return (k + (f0 - level) / (f0 - f1)) * dy

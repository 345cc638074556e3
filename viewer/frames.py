"""Frames of a live simulation: positions and colours computed on the device, copied to the host.

Called from the thread that steps the simulation (between steps), never from the server's threads:
the device arrays are the simulation's own. Buffers are allocated once per simulation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from warpsph.kernels import colors as kc

from . import colormap


@dataclasses.dataclass
class Frame:
    """What the browser is sent: points [m] (n, 3) float32 (z = 0), colors (n, 3) uint8, the colour
    range used (lo, hi) [Pa or m/s], the field, and the simulation's status at that moment."""

    points: np.ndarray
    colors: np.ndarray
    field: int
    lo: float
    hi: float
    t: float
    step: int
    dt: float
    ppe_iterations: int
    tank_offset: float


class FrameRenderer:
    """Device buffers for one Simulation; ``render(field, fixed_range)`` returns a host Frame."""

    def __init__(self, sim):
        self.sim = sim
        d, n = sim.device, sim.model.n
        self.points = wp.zeros((n, 3), dtype=wp.float32, device=d)
        self.rgb = wp.zeros((n, 3), dtype=wp.uint8, device=d)
        self.value_range = wp.zeros(kc.N_RANGE, dtype=float, device=d)  # lo, hi (and field_range's sums): kc.RANGE_*
        self.lut = wp.array(colormap.LUT, dtype=wp.uint8, device=d)
        self.palette = wp.array(colormap.PALETTE, dtype=wp.uint8, device=d)

    def render(self, field: int, fixed_range: tuple[float, float] | None = None) -> Frame:
        """Colour the particles by field (colormap.PRESSURE, ...) over fixed_range (lo, hi), or over
        the fluid's auto range when None (colormap.auto_range: mean +- 2.5 standard deviations, within
        the min and max). One device sync (the copies)."""
        sim, m, s = self.sim, self.sim.model, self.sim.state
        d = sim.device
        if fixed_range is None:
            wp.launch(kc.init_range, dim=1, inputs=[], outputs=[self.value_range], device=d)
            if field in colormap.SCALAR_FIELDS:
                wp.launch(kc.field_range, dim=m.n_fluid, inputs=[s.v, s.p, field],
                          outputs=[self.value_range], device=d)
                wp.launch(kc.finish_range, dim=1, inputs=[], outputs=[self.value_range], device=d)
        else:
            vr = np.zeros(kc.N_RANGE, dtype=np.float32)
            vr[kc.RANGE_LO], vr[kc.RANGE_HI] = fixed_range
            self.value_range.assign(vr)
        wp.launch(kc.particle_colors, dim=m.n,
                  inputs=[sim.solver.particles(s), self.lut, self.palette, field, self.value_range],
                  outputs=[self.points, self.rgb], device=d)
        vr = self.value_range.numpy()
        lo, hi = float(vr[kc.RANGE_LO]), float(vr[kc.RANGE_HI])
        if field not in colormap.SCALAR_FIELDS or lo > hi:
            lo = hi = 0.0
        it = sim.ppe_iterations[-1] if sim.ppe_iterations else 0
        return Frame(self.points.numpy(), self.rgb.numpy(), field, lo, hi, s.t, s.step, sim.dt, it,
                     sim.tank_offset())

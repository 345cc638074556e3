"""The multigrid preconditioner of CG (``[solver] preconditioner = "multigrid"``): the levels'
storage, their set-up from the assembled PPE and the V-cycle ``z = M r`` (kernels/multigrid.py).

Levels: 1 is a grid of cells 2 dx wide over every place a particle can be (``Model.reach``, and two
cells a side), each next level 2 x 2 cells of the last, down to
at most ``COARSEST`` cells, solved by symmetric Gauss-Seidel. Everything is allocated here; ``setup``
and ``apply`` only launch kernels and clear arrays, so they run inside a captured step.
"""

from __future__ import annotations

import math

import warp as wp

from ..kernels import multigrid as mg
from ..kernels import krylov

COARSEST = 16  # cells of the level solved directly
COARSEST_SWEEPS = 8  # its symmetric Gauss-Seidel sweeps


def level_shapes(model, cell: float) -> tuple[tuple[float, float], list[tuple[int, int]]]:
    """The grid's origin [m] and (nx, ny) of each level, finest first (see the module docstring)."""
    lo, hi = model.reach()
    lo, hi = lo - 2.0 * cell, hi + 2.0 * cell
    nx, ny = (int(math.ceil(v / cell)) for v in hi - lo)
    shapes = [(max(nx, 1), max(ny, 1))]
    while shapes[-1][0] * shapes[-1][1] > COARSEST:
        nx, ny = shapes[-1]
        shapes.append(((nx + 1) // 2, (ny + 1) // 2))
    return (float(lo[0]), float(lo[1])), shapes


class Multigrid:
    """The V-cycle of aggregation multigrid on the PPE of ``system`` (a solver.pressure.PPESystem).

    omega: damped-Jacobi weight of every smoothing sweep [-]; alpha: over-correction of each coarse
    correction [-] (1: none; piecewise-constant aggregation needs about 1.5 to 2).
    """

    def __init__(self, system, omega: float = 0.8, alpha: float = 1.3):
        m = system.model
        self.system, self.device = system, system.device
        self.omega, self.alpha = float(omega), float(alpha)
        self.cell = 2.0 * m.dx
        self.origin, self.shapes = level_shapes(m, self.cell)
        d, nf = self.device, system.n_rows
        self.cell0 = wp.zeros(nf, dtype=wp.int32, device=d)
        self.a = [wp.zeros(nx * ny * mg.STENCIL, dtype=float, device=d) for nx, ny in self.shapes]
        self.b = [wp.zeros(nx * ny, dtype=float, device=d) for nx, ny in self.shapes]
        self.y = [wp.zeros(nx * ny, dtype=float, device=d) for nx, ny in self.shapes]
        lv = self.particle_level = mg.ParticleLevel()  # the particles' link to level 1 (the kernels' argument)
        lv.cell0, lv.y1, lv.omega, lv.alpha = self.cell0, self.y[0], self.omega, self.alpha
        self.cell_levels = [self._cell_level(k) for k in range(self.levels - 1)]  # each grid level's link to the next

    def _cell_level(self, k: int):
        """Grid level k (0: the finest) and its link to level k + 1, as the kernels take it."""
        lv = mg.CellLevel()
        lv.b, lv.a, lv.nx, lv.omega, lv.alpha = self.b[k], self.a[k], self.shapes[k][0], self.omega, self.alpha
        lv.y_coarse, lv.nx_coarse = self.y[k + 1], self.shapes[k + 1][0]
        return lv

    @property
    def levels(self) -> int:
        """Grid levels below the particles (1 + the coarsenings)."""
        return len(self.shapes)

    def _launch(self, kernel, dim, inputs, outputs, **kw):
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device, **kw)

    def setup(self, x, row_type) -> None:
        """Cells of the unknown rows at positions x [m] (n,) and the Galerkin operator of every level
        from the system's current weights and diagonal (after assembly, before the solve)."""
        s, nf = self.system, self.system.n_rows
        nx, ny = self.shapes[0]
        self._launch(mg.assign_cells, nf, [x, row_type, wp.vec2(*self.origin), 1.0 / self.cell, nx, ny],
                     [self.cell0])
        for a in self.a:
            a.zero_()
        self._launch(mg.galerkin_from_particles, nf, [s.arrays, s.nl, self.particle_level, nx], [self.a[0]])
        for lv in range(1, self.levels):
            (fx, fy), (cx, _) = self.shapes[lv - 1], self.shapes[lv]
            self._launch(mg.galerkin_coarsen, fx * fy, [self.a[lv - 1], fx, cx], [self.a[lv]])

    def apply(self, r, z, control, slot: int) -> None:
        """z = M r on the fluid rows, and control.scalars[slot] += r.z (the V-cycle; a no-op once
        control.go[0] is 0; control: a kernels.krylov.SolveControl)."""
        s, nf = self.system, self.system.n_rows
        pl = self.particle_level
        pl.r, pl.z = r, z
        st = [s.arrays, s.nl, pl]
        self.b[0].zero_()
        self._launch(mg.restrict_from_particles, nf, st, [self.b[0]])
        last = self.levels - 1
        for lv in range(last):
            nx, ny = self.shapes[lv]
            self.b[lv + 1].zero_()
            self._launch(mg.restrict_cells, nx * ny, [self.cell_levels[lv]], [self.b[lv + 1]])
        nx, ny = self.shapes[last]
        self._launch(mg.solve_coarsest, 1, [self.b[last], self.a[last], nx, nx * ny, COARSEST_SWEEPS],
                     [self.y[last]])
        for lv in range(last - 1, -1, -1):
            nx, ny = self.shapes[lv]
            self._launch(mg.post_smooth_cells, nx * ny, [self.cell_levels[lv]], [self.y[lv]])
        self._launch(mg.post_smooth_particles, krylov.reduce_dim(nf), [*st, slot],
                     [control], block_dim=krylov.REDUCE_BLOCK)

"""Pressure solvers behind one interface, chosen by name (``[solver] pressure = "jacobi" | "cg"``).

Both solve the assembled PPE ``A p = b`` (see ``kernels/ppe.py``) for the fluid and wall rows, warm
started from the last step's pressure, to ``|b - A p| <= tolerance |b|``.
"""

from __future__ import annotations

import warp as wp

from ..kernels import krylov, schedule
from ..kernels.ppe import PPEArrays


class PPESystem:
    """The assembled PPE of one solve: storage shared by the assembly kernel and the solvers.

    ``weight`` a_ij per neighbour slot of the fluid (n_fluid * max_neighbors,): > 0 an unknown
    neighbour, < 0 (-a_ij) a known one (wall, dummy); per fluid row: ``diag`` A_ii, ``rhs`` b and
    ``rhs_base`` b without the known pressures [Pa/m^2], ``div_v`` div V* [1/s]. ``arrays``: the
    same as one ``kernels.ppe.PPEArrays`` (the kernels' argument); ``nl``: the solver's
    ``kernels.common.NeighborList``.
    """

    def __init__(self, model, nl):
        d, nf, cap = model.device, model.n_fluid, model.params.max_neighbors
        self.model, self.device, self.n_rows = model, d, nf
        self.nl, self.nbr, self.nbr_count = nl, nl.index, nl.count
        self.weight = wp.zeros(nf * cap, dtype=float, device=d)
        self.diag = wp.zeros(nf, dtype=float, device=d)
        self.rhs = wp.zeros(nf, dtype=float, device=d)
        self.rhs_base = wp.zeros(nf, dtype=float, device=d)  # rhs without the known pressures
        self.div_v = wp.zeros(nf, dtype=float, device=d)
        a = self.arrays = PPEArrays()
        a.rows, a.weight, a.diag, a.rhs, a.rhs_base, a.div_v = (
            nf, self.weight, self.diag, self.rhs, self.rhs_base, self.div_v)

    def matvec(self, x, y, z, alpha, beta):
        """z = alpha A x + beta y."""
        wp.launch(
            krylov.ppe_matvec,
            dim=self.n_rows,
            inputs=[self.arrays, self.nl, x, y, float(alpha), float(beta)],
            outputs=[z],
            device=self.device,
        )


class PressureSolver:
    """Interface: ``solve(p)`` overwrites the fluid pressures p (shape (n_rows,)) with the solution.

    Subclasses give ``_iterate()`` (one device-side iteration, a no-op once ``go[0]`` is 0). The shared
    ``start(p)`` computes the warm start's residual r, M^-1 r and |b|^2, sets the stopping threshold
    ``|b - A p| <= tolerance |b|`` and loops with ``wp.capture_while`` on the device flag ``go``: no host
    reads, so inside a CUDA graph the loop runs without the host. ``record(counter, log)`` then files
    the solve's iteration count and whether it converged in a device log (the time step's path: no
    host read). After ``solve(p)`` (start and one host read: tests and tools), ``iterations`` and
    ``converged`` describe it.
    """

    name = "base"

    def __init__(self, system: PPESystem, tolerance: float, max_iterations: int, **options):
        self.system = system
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.iterations = 0
        self.converged = True
        d, n = system.device, system.n_rows
        self.r = wp.zeros(n, dtype=float, device=d)  # residual
        self.z = wp.zeros(n, dtype=float, device=d)  # preconditioned residual (scratch for Jacobi)
        self.d = wp.zeros(n, dtype=float, device=d)  # search direction (scratch for Jacobi)
        self.ad = wp.zeros(n, dtype=float, device=d)  # A d (A p at the start)
        v = self.vectors = krylov.CGVectors()  # the four above and the solve's p (start), the kernels' argument
        v.r, v.z, v.d, v.ad = self.r, self.z, self.d, self.ad
        self.scalars = wp.zeros(krylov.N_SOLVER_SCALARS, dtype=float, device=d)  # slots: krylov.CG_*, ...
        self.iters = wp.zeros(1, dtype=wp.int32, device=d)
        self.go = wp.zeros(1, dtype=wp.int32, device=d)
        c = self.control = krylov.SolveControl()  # the three above, the kernels' argument
        c.scalars, c.iters, c.go = self.scalars, self.iters, self.go
        self._p = None

    def _iterate(self):
        raise NotImplementedError

    def prepare(self, x, row_type) -> None:
        """After assembly, before start(): set up what the solve needs beyond the system (nothing here).
        x: positions [m], shape (n,); row_type: shape (n_rows,)."""

    def _diagonal(self) -> int:
        """1 where M is the diagonal (the kernels give z = M^-1 r), 0 where a preconditioner gives z."""
        return 1

    def _start_residual(self, n: int) -> None:
        """r = b - A p (A p in ``ad``) and the scalars r.r, b.b; with the diagonal M also z = M^-1 r, d = z
        and r.z."""
        s = self.system
        wp.launch(krylov.cg_start, dim=krylov.reduce_dim(n), inputs=[s.arrays, self._diagonal()],
                  outputs=[self.vectors, self.control], device=s.device, block_dim=krylov.REDUCE_BLOCK)

    def start(self, p, tolerance: float | None = None) -> None:
        """Launch the whole solve; p, shape (n_rows,), is the warm start and receives the result;
        tolerance: this solve's relative tolerance (default: the solver's)."""
        tol = self.tolerance if tolerance is None else tolerance
        s, n, dev = self.system, self.system.n_rows, self.system.device
        self._p = self.vectors.x = p
        self.scalars.zero_()
        s.matvec(p, self.ad, self.ad, 1.0, 0.0)
        self._start_residual(n)
        wp.launch(krylov.cg_set_target, dim=1, inputs=[tol**2, self.max_iterations],
                  outputs=[self.control], device=dev)
        self._start_direction()
        wp.capture_while(self.go, self._iterate)

    def _start_direction(self) -> None:
        """After the target is set: what the first iteration needs beyond _start_residual (nothing here)."""

    def record(self, counter, log) -> None:
        """After start(): log[2 k] += iterations, log[2 k + 1] += 1 if not converged, k = counter[0]
        (device arrays, see ``kernels/schedule.py``)."""
        wp.launch(schedule.record_solve, dim=1, inputs=[self.scalars, counter, krylov.SOLVE_ITERATIONS, krylov.CG_RR, krylov.CG_TARGET],
                  outputs=[log], device=self.system.device)

    def solve(self, p) -> None:
        """start(p), then read the iteration count and convergence back (one host read)."""
        self.start(p)
        sc = self.scalars.numpy()
        self.iterations = int(sc[krylov.SOLVE_ITERATIONS])
        self.converged = bool(sc[krylov.CG_RR] <= sc[krylov.CG_TARGET])


class JacobiSolver(PressureSolver):
    """Damped Jacobi sweeps (the paper's Eq. 9 is one sweep), two an iteration of the loop."""

    name = "jacobi"

    def __init__(self, system, tolerance, max_iterations, omega: float = 1.0, **options):
        super().__init__(system, tolerance, max_iterations)
        self.omega = omega

    def _iterate(self):
        s, n, dev = self.system, self.system.n_rows, self.system.device
        for src, dst, slot in ((self._p, self.z, krylov.JACOBI_RR_FIRST), (self.z, self._p, krylov.CG_RR)):
            wp.launch(krylov.jacobi_sweep, dim=krylov.reduce_dim(n),
                      inputs=[s.arrays, s.nl, src, self.omega, slot],
                      outputs=[dst, self.control], device=dev, block_dim=krylov.REDUCE_BLOCK)
        wp.launch(krylov.jacobi_finish_pair, dim=1, inputs=[self.max_iterations],
                  outputs=[self.control], device=dev)


class CGSolver(PressureSolver):
    """Preconditioned conjugate gradients on the symmetric PPE operator, matrix-free
    (``krylov.row_coupling``), every scalar on the device. preconditioner "jacobi" (the diagonal: four
    launches an iteration) or "multigrid" (one V-cycle of ``solver/multigrid.py`` an iteration: fewer
    iterations, each dearer)."""

    name = "cg"

    def __init__(self, system, tolerance, max_iterations, preconditioner: str = "jacobi", **options):
        super().__init__(system, tolerance, max_iterations)
        self.multigrid = None
        if preconditioner == "multigrid":
            from .multigrid import Multigrid

            self.multigrid = Multigrid(system)

    def prepare(self, x, row_type) -> None:
        if self.multigrid is not None:
            self.multigrid.setup(x, row_type)

    def _diagonal(self) -> int:
        return int(self.multigrid is None)

    def _start_direction(self) -> None:
        """z = M r and d = z, only when the solve iterates at all (``go``; a conditional node in a graph):
        a step whose warm start already meets the tolerance skips the V-cycle."""
        if self.multigrid is not None:
            wp.capture_if(self.go, self._first_v_cycle)

    def _first_v_cycle(self) -> None:
        self.multigrid.apply(self.r, self.z, self.control, krylov.CG_RZ)
        wp.copy(self.d, self.z)

    def _iterate(self):
        s, n, dev = self.system, self.system.n_rows, self.system.device
        rows, block = krylov.reduce_dim(n), krylov.REDUCE_BLOCK
        wp.launch(krylov.cg_matvec_dot, dim=rows, inputs=[s.arrays, s.nl],
                  outputs=[self.vectors, self.control], device=dev, block_dim=block)
        wp.launch(krylov.cg_update_xr, dim=rows, inputs=[s.arrays, self._diagonal()],
                  outputs=[self.vectors, self.control], device=dev, block_dim=block)
        if self.multigrid is not None:
            self.multigrid.apply(self.r, self.z, self.control, krylov.CG_RZ_NEW)
        wp.launch(krylov.cg_update_d, dim=n, inputs=[self.control], outputs=[self.vectors], device=dev)
        wp.launch(krylov.cg_finish_iteration, dim=1, inputs=[self.max_iterations],
                  outputs=[self.control], device=dev)


PRESSURE_SOLVERS = {cls.name: cls for cls in (JacobiSolver, CGSolver)}

"""Pressure solvers behind one interface, chosen by name (``[solver] pressure = "jacobi" | "cg"``).

Both solve the assembled PPE ``A p = b`` (see ``kernels/ppe.py``) for the fluid and wall rows, warm
started from the last step's pressure, to ``|b - A p| <= tolerance |b|``.
"""

from __future__ import annotations

import warp as wp
from warp.optim.linear import LinearOperator, aslinearoperator, cg

from ..kernels import ppe


class PPESystem:
    """The assembled PPE of one step: storage shared by the assembly kernels and the solvers.

    Per particle (n) and slot (n * max_neighbors): ``weight``, ``column``; per particle ``pdiag``,
    ``prhs`` [Pa/m^2], ``div_v`` [1/s]; per row (n_rows): ``diag`` A_ii and ``rhs`` b [Pa/m^2].
    """

    def __init__(self, model, nbr, nbr_count):
        d, n, cap = model.device, model.n, model.params.max_neighbors
        self.model, self.device, self.n_rows = model, d, model.n_rows
        self.nbr, self.nbr_count = nbr, nbr_count
        self.weight = wp.zeros(n * cap, dtype=float, device=d)
        self.column = wp.zeros(n * cap, dtype=wp.int32, device=d)
        self.pdiag = wp.zeros(n, dtype=float, device=d)
        self.prhs = wp.zeros(n, dtype=float, device=d)
        self.div_v = wp.zeros(n, dtype=float, device=d)
        self.diag = wp.zeros(model.n_rows, dtype=float, device=d)
        self.rhs = wp.zeros(model.n_rows, dtype=float, device=d)

    def structure(self):
        """The arrays every row operation needs, in kernel argument order."""
        m = self.model
        return [self.weight, self.column, self.nbr_count, m.wall_dummy_start, m.wall_dummies, m.params]

    def matvec(self, x, y, z, alpha, beta):
        """z = alpha A x + beta y."""
        wp.launch(
            ppe.ppe_matvec,
            dim=self.n_rows,
            inputs=[self.diag, *self.structure(), x, y, float(alpha), float(beta)],
            outputs=[z],
            device=self.device,
        )


class PressureSolver:
    """Interface: ``solve(p)`` overwrites the row pressures p (shape (n_rows,)) with the solution.

    After a solve, ``iterations`` and ``converged`` describe it (host values).
    """

    name = "base"

    def __init__(self, system: PPESystem, tolerance: float, max_iterations: int, **options):
        self.system = system
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.iterations = 0
        self.converged = True

    def solve(self, p) -> None:
        raise NotImplementedError


class JacobiSolver(PressureSolver):
    """Damped Jacobi sweeps (the paper's Eq. 9 is one sweep); residual checked every 10 sweeps."""

    name = "jacobi"
    check_every = 10

    def __init__(self, system, tolerance, max_iterations, omega: float = 1.0, **options):
        super().__init__(system, tolerance, max_iterations)
        self.omega = omega
        d = system.device
        self.scratch = wp.zeros(system.n_rows, dtype=float, device=d)
        self.res_sq = wp.zeros(1, dtype=float, device=d)
        self.rhs_sq = wp.zeros(1, dtype=float, device=d)

    def _sweep(self, p_in, p_out):
        s = self.system
        wp.launch(
            ppe.jacobi_sweep,
            dim=s.n_rows,
            inputs=[s.diag, s.rhs, *s.structure(), p_in, self.omega],
            outputs=[p_out, self.res_sq],
            device=s.device,
        )

    def solve(self, p) -> None:
        s = self.system
        self.rhs_sq.zero_()
        wp.launch(ppe.sum_squares, dim=s.n_rows, inputs=[s.rhs], outputs=[self.rhs_sq], device=s.device)
        target = (self.tolerance**2) * max(float(self.rhs_sq.numpy()[0]), 1e-30)
        it = 0
        self.converged = False
        while it < self.max_iterations:
            # sweeps in pairs so the result is back in p
            for _ in range(self.check_every // 2):
                self.res_sq.zero_()
                self._sweep(p, self.scratch)
                self._sweep(self.scratch, p)
                it += 2
            if float(self.res_sq.numpy()[0]) <= target:  # residual of the last sweep's input
                self.converged = True
                break
        self.iterations = it


class CGSolver(PressureSolver):
    """Conjugate gradients with a Jacobi (diagonal) preconditioner on the symmetric PPE operator,
    from ``warp.optim.linear``; the operator is matrix-free (``PPESystem.matvec``)."""

    name = "cg"

    def __init__(self, system, tolerance, max_iterations, **options):
        super().__init__(system, tolerance, max_iterations)
        d = system.device
        n = system.n_rows
        self.inv_diag = wp.zeros(n, dtype=float, device=d)
        self.operator = LinearOperator((n, n), float, d, system.matvec)
        self._p = None
        self._solver = None

    def solve(self, p) -> None:
        s = self.system
        wp.launch(ppe.inverse_diagonal, dim=s.n_rows, inputs=[s.diag], outputs=[self.inv_diag], device=s.device)
        if self._solver is None or p is not self._p:
            self._p = p
            self._solver = cg(
                self.operator,
                s.rhs,
                p,
                tol=self.tolerance,
                maxiter=self.max_iterations,
                M=aslinearoperator(self.inv_diag),
                check_every=10,
                run=False,
            )
        it, res, atol = self._solver()
        self.iterations = int(it)
        self.converged = bool(res <= atol)


PRESSURE_SOLVERS = {cls.name: cls for cls in (JacobiSolver, CGSolver)}

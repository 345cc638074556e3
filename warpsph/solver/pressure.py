"""Pressure solvers behind one interface, chosen by name (``[solver] pressure = "jacobi" | "cg"``).

Both solve the assembled PPE ``A p = b`` (see ``kernels/ppe.py``) for the fluid and wall rows, warm
started from the last step's pressure, to ``|b - A p| <= tolerance |b|``.
"""

from __future__ import annotations

import warp as wp
from warp.optim.linear import LinearOperator, aslinearoperator, cg

from ..kernels import ppe


class PPESystem:
    """The assembled PPE of one step: storage shared by the assembly kernel and the solvers.

    diag: A_ii, shape (n_rows,); offdiag: a_ij per neighbour slot, shape (n_rows * max_neighbors,);
    rhs: b [Pa/m^2], shape (n_rows,); div_v: div V* [1/s], shape (n_rows,).
    """

    def __init__(self, n_rows: int, cap: int, nbr, nbr_count, device):
        self.n_rows, self.cap, self.device = n_rows, cap, device
        self.nbr, self.nbr_count = nbr, nbr_count
        self.diag = wp.zeros(n_rows, dtype=float, device=device)
        self.offdiag = wp.zeros(n_rows * cap, dtype=float, device=device)
        self.rhs = wp.zeros(n_rows, dtype=float, device=device)
        self.div_v = wp.zeros(n_rows, dtype=float, device=device)

    def matvec(self, x, y, z, alpha, beta):
        """z = alpha A x + beta y."""
        wp.launch(
            ppe.ppe_matvec,
            dim=self.n_rows,
            inputs=[self.diag, self.offdiag, self.nbr, self.nbr_count, self.cap, x, y, float(alpha), float(beta)],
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
            inputs=[s.diag, s.offdiag, s.nbr, s.nbr_count, s.cap, s.rhs, p_in, self.omega],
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

"""The pressure Poisson equation: CG's operator is symmetric positive-definite; CG and Jacobi reach
the stated tolerance; both give the same pressure."""

import numpy as np
import pytest

from conftest import make_case

DAM = {"min": [0.0, 0.0], "max": [0.2, 0.3]}  # a column with a free side: not hydrostatic


def _assembled(pressure, tol=1e-5, max_iterations=2000):
    from warpsph.runner import Simulation

    case = make_case(fluid=[DAM], solver={"pressure": pressure, "tolerance": tol, "max_iterations": max_iterations})
    sim = Simulation(case, "cpu")
    so = sim.solver
    so.dt.fill_(1e-3)
    so.find_neighbors(sim.state)
    so.compute_geometry(sim.state)
    so.predict(sim.state)
    return sim


def _apply(sim, x):
    import warp as wp

    sy = sim.solver.system
    xa = wp.array(x.astype(np.float32), dtype=float, device="cpu")
    z = wp.zeros(sy.n_rows, dtype=float, device="cpu")
    sy.matvec(xa, z, z, 1.0, 0.0)
    return z.numpy().astype(np.float64)


def test_cg_operator_is_spd(wp):
    sim = _assembled("cg")
    sim.solver.assemble_pressure(sim.state)
    rng = np.random.default_rng(1)
    n = sim.solver.system.n_rows
    unknown = sim.solver.row_type.numpy()[:n] == 0
    for _ in range(3):
        x, y = rng.standard_normal(n), rng.standard_normal(n)
        x[~unknown] = y[~unknown] = 0.0  # identity rows are decoupled
        ax, ay = _apply(sim, x), _apply(sim, y)
        assert np.dot(y, ax) == pytest.approx(np.dot(x, ay), rel=1e-4)
        assert np.dot(x, ax) > 0


@pytest.mark.parametrize("pressure", ["cg", "jacobi"])
def test_solver_reaches_tolerance(wp, pressure):
    tol = 1e-4 if pressure == "cg" else 1e-3
    sim = _assembled(pressure, tol=tol, max_iterations=20000)
    p = sim.state.p
    p.zero_()  # a cold start: the solver has all the work to do
    sim.solver.assemble_pressure(sim.state)
    solver = sim.solver.pressure
    solver.solve(p[: sim.model.n_fluid])
    assert solver.converged and solver.iterations > 1
    b = sim.solver.system.rhs.numpy().astype(np.float64)
    x = p.numpy()[: sim.solver.system.n_rows].astype(np.float64)
    residual = np.linalg.norm(b - _apply(sim, x))
    assert residual <= tol * np.linalg.norm(b) * 1.01


def test_jacobi_and_cg_agree(wp):
    """Ten steps of a collapsing column from the hydrostatic start: the two solvers, on their two
    Laplacians (pair-averaged B for CG, the paper's B_i for Jacobi), give one pressure field."""
    from warpsph.runner import Simulation

    result = {}
    for name in ("cg", "jacobi"):
        case = make_case(fluid=[DAM], solver={"pressure": name, "tolerance": 1e-5, "max_iterations": 20000})
        sim = Simulation(case, "cpu")
        for _ in range(10):
            sim.solver.step(sim.state, 5e-4)
        result[name] = sim.state.p.numpy()[: sim.model.n_fluid]
    scale = np.abs(result["cg"]).max()
    assert scale > 500.0  # about 0.4 rho g H at the corner: the column is not hydrostatic any more
    assert np.abs(result["cg"] - result["jacobi"]).max() < 0.05 * scale

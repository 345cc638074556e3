"""The pressure Poisson equation: CG's operator is symmetric positive-definite; CG and Jacobi reach
the stated tolerance; both give the same pressure."""

import numpy as np
import pytest

from conftest import make_case

DAM = {"min": [0.0, 0.0], "max": [0.2, 0.3]}  # a column with a free side: not hydrostatic


def _assembled(pressure, tol=1e-5, max_iterations=2000, preconditioner="jacobi", spacing=None):
    from warpsph.simulation import Simulation

    extra = {} if spacing is None else {"particles": {"spacing": spacing}}
    case = make_case(fluid=[DAM], solver={"pressure": pressure, "tolerance": tol, "max_iterations": max_iterations,
                                          "preconditioner": preconditioner}, **extra)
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
    unknown = sim.state.row_type.numpy()[:n] == 0
    for _ in range(3):
        x, y = rng.standard_normal(n), rng.standard_normal(n)
        x[~unknown] = y[~unknown] = 0.0  # identity rows are decoupled
        ax, ay = _apply(sim, x), _apply(sim, y)
        assert np.dot(y, ax) == pytest.approx(np.dot(x, ay), rel=1e-4)
        assert np.dot(x, ax) > 0


@pytest.mark.parametrize("pressure", ["cg", "jacobi", "cg+multigrid"])
def test_solver_reaches_tolerance(wp, pressure):
    tol = 1e-3 if pressure == "jacobi" else 1e-4
    name, _, pre = pressure.partition("+")
    sim = _assembled(name, tol=tol, max_iterations=20000, preconditioner=pre or "jacobi")
    p = sim.state.p
    p.zero_()  # a cold start: the solver has all the work to do
    sim.solver.assemble_pressure(sim.state)
    sim.solver.pressure.prepare(sim.state.x, sim.state.row_type)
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
    from warpsph.simulation import Simulation

    result = {}
    for name in ("cg", "jacobi"):
        case = make_case(fluid=[DAM], solver={"pressure": name, "tolerance": 1e-5, "max_iterations": 20000})
        sim = Simulation(case, "cpu")
        for _ in range(10):
            sim.stepper.step(sim.state, 5e-4)
        result[name] = sim.state.p.numpy()[: sim.model.n_fluid]
    scale = np.abs(result["cg"]).max()
    assert scale > 500.0  # about 0.4 rho g H at the corner: the column is not hydrostatic any more
    assert np.abs(result["cg"] - result["jacobi"]).max() < 0.05 * scale


def _v_cycle(sim, r):
    """z = M r with the multigrid preconditioner of the assembled system (host arrays, float64 out)."""
    import warp as wp

    mg = sim.solver.pressure.multigrid
    n = sim.solver.system.n_rows
    ra = wp.array(r.astype(np.float32), dtype=float, device="cpu")
    z = wp.zeros(n, dtype=float, device="cpu")
    scalars = wp.zeros(8, dtype=float, device="cpu")
    go = wp.ones(1, dtype=wp.int32, device="cpu")
    from warpsph.kernels.krylov import SolveControl

    control = SolveControl()
    control.scalars, control.go = scalars, go
    mg.apply(ra, z, control, 0)
    return z.numpy().astype(np.float64), float(scalars.numpy()[0])


def test_multigrid_preconditioner_is_spd_and_cuts_iterations(wp):
    """CG needs a symmetric positive-definite preconditioner: y.(M x) = x.(M y) and x.(M x) > 0 on the
    unknown rows; and the V-cycle must pay: from a cold start it reaches 1e-4 in a fraction of the
    diagonal preconditioner's iterations (measured: 9 against 77 at 3,750 particles; asked: 3 times fewer)."""
    sim = _assembled("cg", preconditioner="multigrid")
    so = sim.solver
    so.assemble_pressure(sim.state)
    so.pressure.prepare(sim.state.x, sim.state.row_type)
    n = so.system.n_rows
    unknown = sim.state.row_type.numpy()[:n] == 0
    rng = np.random.default_rng(2)
    for _ in range(3):
        x, y = rng.standard_normal(n), rng.standard_normal(n)
        x[~unknown] = y[~unknown] = 0.0
        (mx, xmx), (my, _) = _v_cycle(sim, x), _v_cycle(sim, y)
        assert np.dot(y, mx) == pytest.approx(np.dot(x, my), rel=1e-4)
        assert np.dot(x, mx) > 0 and xmx == pytest.approx(np.dot(x, mx), rel=1e-4)
    iterations = {}
    for pre in ("jacobi", "multigrid"):
        sim = _assembled("cg", tol=1e-4, max_iterations=20000, preconditioner=pre, spacing=0.004)
        sim.state.p.zero_()
        sim.solver.assemble_pressure(sim.state)
        sim.solver.pressure.prepare(sim.state.x, sim.state.row_type)
        sim.solver.pressure.solve(sim.state.p[: sim.model.n_fluid])
        assert sim.solver.pressure.converged
        iterations[pre] = sim.solver.pressure.iterations
    assert iterations["multigrid"] * 3 <= iterations["jacobi"], iterations


def _rhs_with(dt, **solver):
    """The assembled right-hand side [Pa/m^2] of the column with a random V^n (so that div V^n is
    not 0) at the step dt [s], the solver table's keys as given."""
    from warpsph.simulation import Simulation

    sim = Simulation(make_case(fluid=[DAM], solver=solver), "cpu")
    so, s = sim.solver, sim.state
    v = s.v.numpy()
    v[: sim.model.n_fluid] = np.random.default_rng(3).normal(0.0, 0.05, (sim.model.n_fluid, 2))
    s.v.assign(v)  # in place: the solver's bundles hold this array
    so.dt.fill_(dt)
    so.find_neighbors(s)
    so.compute_geometry(s)
    so.predict(s)
    so.assemble_pressure(s)
    return so.system.rhs_base.numpy().astype(np.float64)


def test_divergence_relaxation_time_is_a_share_per_step_of_dt_over_time(wp):
    """`divergence_relaxation_time` tau removes min(1, dt / tau) of div V^n a step: the same system as
    `divergence_relaxation` = dt / tau at that dt, whatever dt; and that share matters (0.3 against 1
    differ), so the check can fail."""
    full = _rhs_with(1e-3)
    share = _rhs_with(1e-3, divergence_relaxation=0.3)
    assert np.abs(full - share).max() > 1e-3 * np.abs(full).max()  # the share changes the source
    for dt in (1e-3, 2.5e-4):
        by_time = _rhs_with(dt, divergence_relaxation_time=1e-3 / 0.3)
        by_share = _rhs_with(dt, divergence_relaxation=dt / (1e-3 / 0.3))
        np.testing.assert_allclose(by_time, by_share, rtol=1e-5, atol=1e-6 * np.abs(by_share).max())
    np.testing.assert_allclose(_rhs_with(1e-3, divergence_relaxation_time=1e-4), full, rtol=1e-6,
                               atol=1e-7 * np.abs(full).max())  # tau under dt: all of it, as 1


def test_a_share_a_step_and_the_time_together_take_the_smaller(wp):
    """With `divergence_relaxation` below 1 and `divergence_relaxation_time` on (0.1 ms here),
    a step removes the smaller of the share and dt / time: the share at 1 ms, dt / time at 20 us."""
    for dt, share in ((1e-3, 0.3), (2e-5, 0.2)):
        both = _rhs_with(dt, divergence_relaxation=0.3, divergence_relaxation_time=1e-4)
        alone = _rhs_with(dt, divergence_relaxation=share, divergence_relaxation_time=0.0)
        np.testing.assert_allclose(both, alone, rtol=1e-5, atol=1e-6 * np.abs(alone).max())
    assert np.abs(_rhs_with(2e-5, divergence_relaxation_time=0.0)
                  - _rhs_with(2e-5)).max() > 1e-3 * np.abs(_rhs_with(2e-5)).max()  # the default time acts there


def test_divergence_relaxation_cfl_ties_the_time_to_the_speed_each_chunk(wp):
    """`divergence_relaxation_cfl` c: the time is min(`divergence_relaxation_time`, c dx / speed), the
    speed the chunk's step is taken from, and it is what the solver's device scalar holds through each
    chunk of a falling column (the speed grows, so the time must fall below the cap: the check can fail
    if the chunk's value is not written)."""
    from warpsph.simulation import Simulation

    sim = Simulation(make_case(fluid=[DAM], solver={"divergence_relaxation_time": 1e-2,
                                                    "divergence_relaxation_cfl": 0.2}), "cpu")
    dx = sim.model.dx
    assert sim.divergence_time(0.01) == pytest.approx(1e-2)  # slow: the cap
    assert sim.divergence_time(4.0) == pytest.approx(0.2 * dx / 4.0)
    seen, expected = [], []
    nxt = [(sim.divergence_time(), sim._next_dt())]  # the coming chunk's time and full step

    def on_chunk(s):
        tau, full = nxt[-1]
        seen.append(float(s.solver.divergence_time.numpy()[0]))
        expected.append(tau * s.dt / full if full < tau else 0.0)  # a cut chunk: scaled with its step
        nxt.append((s.divergence_time(), s._next_dt()))

    sim.advance(0.25, on_chunk=on_chunk)
    np.testing.assert_allclose(seen, expected, rtol=1e-5)
    assert seen[0] == pytest.approx(1e-2) and min(seen) < 0.5e-2, seen  # the column's speed halved it
    # the defaults (1 ms, cfl 0.2 = time.cfl's): every step the full correction, no time at all
    sim = Simulation(make_case(fluid=[DAM]), "cpu")
    seen.clear()
    sim.advance(0.25, on_chunk=lambda s: seen.append(float(s.solver.divergence_time.numpy()[0])))
    assert seen and max(seen) == 0.0, seen

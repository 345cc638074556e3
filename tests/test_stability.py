"""Stability where the method used to fail: a still tank whose particles start jittered by up to
dx/4 (a disordered start, as after a violent flow), and the pair collisions' own bookkeeping."""

import numpy as np
import pytest

from warpsph.solver import readback

from conftest import make_case


def _jittered_still_tank(**solver):
    from warpsph.simulation import Simulation, Unstable

    case = make_case(particles={"spacing": 0.025}, solver=solver, time={"end": 0.5, "output_interval": 0.05})
    sim = Simulation(case, "cpu")
    m, nf = sim.model, sim.model.n_fluid
    x = sim.state.x.numpy()
    rng = np.random.default_rng(1)
    x[:nf] += rng.uniform(-0.25, 0.25, (nf, 2)).astype(np.float32) * m.dx
    x[:nf, 1] = np.maximum(x[:nf, 1], 0.3 * m.dx)
    sim.state.x.assign(x)
    sim.solver.prepare(sim.state)
    status = "completed"
    try:
        sim.advance(0.5)
    except Unstable as err:
        status = str(err)
    xf = sim.state.x.numpy()[:nf]
    d = np.sqrt(((xf[:, None] - xf[None]) ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    return status, np.median(d.min(1)) / m.dx, sim


def test_jittered_still_tank_recovers_its_order(wp):
    """Default settings (Fickian shift, collisions): the run goes on, and the shift restores the
    lattice's order (median nearest neighbour from 0.79 dx at the start to above 0.95 dx) with no
    pair collapsing (the guard trips at 2 % of the fluid nearer than dx/4)."""
    status, median_nn, sim = _jittered_still_tank()
    assert status == "completed"
    assert median_nn > 0.95
    assert readback.fluid_stats(sim.solver, sim.state, sim.model.dx)["collapsed"] == 0


def test_paper_shift_made_strong_pairs_particles(wp):
    """The paper's first-moment shift restores order only when made ten times its range (eps 0.5)
    and then pairs particles (measured at dx = 12.5 mm: 116 of 1536 nearer than dx/2 at 0.4 s):
    the clustering guard stops it rather than letting it run on as silent garbage."""
    status, _, _ = _jittered_still_tank(shifting_model="paper", shifting=0.5, max_shift=0.5, collision_distance=0.0)
    assert "particle clustering" in status


def test_collisions_keep_momentum_and_stop_closing(wp):
    """Two fluid particles closing head-on nearer than the collision distance: each loses its
    closing speed but for the restitution share, reversed; their total momentum is kept."""
    import warp as wp_

    from warpsph.kernels.common import StepInputs, particles_struct
    from warpsph.kernels.correction import collide_and_drift
    from warpsph.simulation import Simulation

    case = make_case(solver={"collision_distance": 0.5, "collision_restitution": 0.2})
    sim = Simulation(case, "cpu")
    m = sim.model
    dx = m.dx
    x = np.array([[0.1, 0.1], [0.1 + 0.4 * dx, 0.1]], dtype=np.float32)
    v = np.array([[0.5, 0.1], [-0.3, 0.1]], dtype=np.float32)  # same tangential speed: the pair stays on x
    xs = wp_.array(x, dtype=wp_.vec2, device="cpu")
    vs = wp_.array(v, dtype=wp_.vec2, device="cpu")
    kind = wp_.zeros(2, dtype=wp_.int32, device="cpu")
    nbr = wp_.array(np.array([1] + [0] * (m.params.max_neighbors - 1) + [0] * m.params.max_neighbors, dtype=np.int32),
                    dtype=wp_.int32, device="cpu")
    count = wp_.array(np.array([1, 1], dtype=np.int32), dtype=wp_.int32, device="cpu")
    dt = wp_.array([1e-4], dtype=float, device="cpu")
    v_out = wp_.zeros(2, dtype=wp_.vec2, device="cpu")
    x_new = wp_.zeros(2, dtype=wp_.vec2, device="cpu")
    step = StepInputs()
    step.dt = dt
    pa = particles_struct(xs, vs, None, kind, None)
    from warpsph.kernels import correction

    fix = correction.Backstop()  # the collisions' counts and the energy they take out
    fix.contacts = wp_.zeros(correction.N_CONTACTS, dtype=wp_.int32, device="cpu")
    fix.removed, fix.mass = wp_.zeros(correction.N_REMOVED, dtype=wp_.float64, device="cpu"), 0.1
    wp_.launch(collide_and_drift, 2, inputs=[pa, m.neighbor_list(nbr, count), step, m.params],
               outputs=[v_out, x_new, fix], device="cpu")
    vo = v_out.numpy()
    assert fix.contacts.numpy()[correction.CONTACTS_COLLIDED] == 2
    lost = 0.5 * 0.1 * (np.sum(v.astype(np.float64) ** 2) - np.sum(vo.astype(np.float64) ** 2))
    assert fix.removed.numpy()[correction.REMOVED_COLLISIONS] == pytest.approx(lost, rel=1e-5) and lost > 0
    assert vo.sum(0) == pytest.approx(v.sum(0), abs=1e-6)  # momentum
    closing_before, closing_after = v[0, 0] - v[1, 0], vo[0, 0] - vo[1, 0]
    assert closing_after == pytest.approx(-0.2 * closing_before, rel=1e-5)  # restitution 0.2, reversed
    assert vo[:, 1] == pytest.approx(v[:, 1])  # the tangential parts untouched


def _first_shift(dt_max: float, model: str):
    """The shift [m] of the first step of the jittered still tank, shape (n_fluid, 2)."""
    from warpsph.simulation import Simulation

    case = make_case(particles={"spacing": 0.025}, solver={"shifting_model": model, "max_shift": 1.0},
                     time={"end": 0.01, "output_interval": 0.01, "dt_max": dt_max})
    sim = Simulation(case, "cpu")
    nf, dx = sim.model.n_fluid, sim.model.dx
    x = sim.state.x.numpy()
    x[:nf] += np.random.default_rng(1).uniform(-0.25, 0.25, (nf, 2)).astype(np.float32) * dx
    x[:nf, 1] = np.maximum(x[:nf, 1], 0.3 * dx)
    sim.state.x.assign(x)
    sim.solver.prepare(sim.state)
    sim.advance(dt_max)  # at rest the step is dt_max: one step
    assert sim.state.step == 1
    return sim.solver.dr.numpy()[:nf].astype(np.float64)


def test_rate_shift_is_the_fickian_per_millisecond(wp):
    """`shifting_model = "rate"`: at a 1 ms step the Fickian shift itself; at 0.25 ms a quarter of it
    (the Fickian's shift a step is the same at any dt, so four times as far a second)."""
    fick = _first_shift(1e-3, "fickian")
    assert np.abs(fick).max() > 0.01 * 0.025  # the jitter gives a shift to compare
    np.testing.assert_array_equal(_first_shift(1e-3, "rate"), fick)
    fick_q = _first_shift(2.5e-4, "fickian")
    np.testing.assert_allclose(_first_shift(2.5e-4, "rate"), 0.25 * fick_q, rtol=1e-5, atol=1e-9)
    assert np.abs(fick_q - fick).max() < 0.05 * np.abs(fick).max()  # Fickian: the same shift a step

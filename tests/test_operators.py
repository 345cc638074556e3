"""The SPH operators on a disordered lattice beside the walls and under the free surface, with the
step's own B: the correction tensor as the step leaves it after the shift, the sums over the same
neighbour lists the step uses.

The block of water (0.8 x 0.3 m in a 0.8 x 0.4 m tank, 25 mm) is jittered by up to `JITTER` spacings
(seeded), so no pair sum cancels by symmetry; the walls above the water are air. Each test writes a
field that the operator should reproduce exactly (a linear one: the corrected gradient and divergence
are first-order consistent) or to the kernel's accuracy (the Laplacian of a quadratic), and checks
every fluid row it applies to, those at the walls and the surface included.
"""

import numpy as np
import pytest

from conftest import make_case

JITTER = 0.2  # [spacings] the largest displacement of a fluid particle from its lattice site
G_TRUE = np.array([3.0, -2.0])  # [1/m] the gradient of the linear test field
A_TRUE = np.array([[0.7, -1.3], [0.4, 0.2]])  # [1/s] d v_a / d x_b of the linear velocity field


def _disordered(wp, jitter: float = JITTER, shift: bool = True, **solver):
    """A Simulation of the jittered block with the step's geometry: neighbours, free surface, walls' wetness
    and B, then (shift) the step's shift of the particles, as ISPHSolver.step runs them."""
    from warpsph.simulation import Simulation

    sim = Simulation(make_case(solver=solver), "cpu")
    m, so, s = sim.model, sim.solver, sim.state
    x = s.x.numpy()
    rng = np.random.default_rng(7)
    x[: m.n_fluid] += rng.uniform(-jitter, jitter, size=(m.n_fluid, 2)) * m.dx
    s.x.assign(x.astype(np.float32))
    so.find_neighbors(s)
    so.compute_geometry(s)
    if shift:  # the step's shift at the default step (the Simulation writes dt and the divergence time a chunk)
        so.dt.fill_(1.0e-3)
        so.divergence_time.zero_()
        before = s.x.numpy()[: m.n_fluid].copy()
        so.shift_particles(s)
        moved = np.linalg.norm(s.x.numpy()[: m.n_fluid] - before, axis=1).max() / m.dx
        assert moved > 0.01, moved  # the shift did move the disordered particles (else the test is idle)
    return sim


def _rows(sim):
    """Fluid rows: (row_type == unknown, a free-surface row, within 1.5 spacings of a wall)."""
    m, so, s = sim.model, sim.solver, sim.state
    nf = m.n_fluid
    x = s.x.numpy()[:nf]
    inner = s.row_type.numpy()[:nf] == 0
    near_wall = (x[:, 0] < 1.5 * m.dx) | (x[:, 0] > m.tank_length - 1.5 * m.dx) | (x[:, 1] < 1.5 * m.dx)
    return inner, ~inner, near_wall


def _grad_w(x_ij, r, h):
    """grad_i W(x_ij) [1/m^3] of the 2D Wendland C2 kernel, support radius h (kernels/common.py)."""
    q = r / h
    return x_ij * (-20.0 * 7.0 / (np.pi * h * h) * q * (1.0 - q) ** 3 / h / r)


def _slots(sim, i, weights: bool = False):
    """The neighbour-list slots of particle i (common.neighbor_slot), or of its PPE weights (weight_slot)."""
    nl = sim.solver.nl
    stride = nl.weight_slot_stride if weights else nl.slot_stride
    return [i * nl.row_stride + k * stride for k in range(int(sim.solver.nbr_count.numpy()[i]))]


def _launch_per_fluid(wp, sim, func, dtype):
    from warpsph.kernels.common import NeighborList, Particles, SPHParams

    @wp.kernel
    def apply(pa: Particles, nl: NeighborList, params: SPHParams, out: wp.array(dtype=dtype)):
        i = wp.tid()
        out[i] = func(i, pa, nl, params)

    m, so = sim.model, sim.solver
    out = wp.zeros(m.n_fluid, dtype=dtype, device="cpu")
    wp.launch(apply, dim=m.n_fluid, inputs=[so.particles(sim.state), so.nl, m.params], outputs=[out], device="cpu")
    return out.numpy()


def test_correction_inverts_the_moment_matrix_of_the_step(wp):
    """B_i (-M_i) = I at the positions the step's sums run over (after the shift), M_i over the pairs the
    sums take (air left out), on every fluid row whose M is not near-singular."""
    sim = _disordered(wp)
    m, so, s = sim.model, sim.solver, sim.state
    nf, x = m.n_fluid, s.x.numpy()
    nbr = so.nbr.numpy()
    share = np.where(m.kind.numpy() == 0, 1.0, so.wet.numpy()[np.minimum(np.arange(m.n), m.n_rows - 1)])
    dummy = np.arange(m.n) >= m.n_rows
    share[dummy] = so.wet.numpy()[m.dummy_wall.numpy()]
    b = so.corr.numpy()
    err = []
    for i in range(nf):
        mm = np.zeros((2, 2))
        for slot in _slots(sim, i):
            j = nbr[slot]
            x_ij = x[i] - x[j]
            r = np.linalg.norm(x_ij)
            if 0.0 < r < m.h and share[j] > 0.0:
                mm += share[j] * m.dx**2 * np.outer(x_ij, _grad_w(x_ij, r, m.h))
        err.append(np.abs(b[i] @ (-mm) - np.eye(2)).max())
    assert max(err) < 2e-3, max(err)


def test_pressure_gradient_of_a_linear_field_on_the_step_positions(wp):
    """<grad p / rho>_i of p = rho (g . x + 5), every fluid row (the surface and the walls' neighbours
    included), with B as the step leaves it after the shift: exact to float32 round-off. With B one
    shift old (built before the particles moved) it is off by about the shift over the spacing."""
    from warpsph.kernels.operators import pressure_gradient

    sim = _disordered(wp)
    m, s = sim.model, sim.state
    x = s.x.numpy()
    s.p.assign(((x @ G_TRUE + 5.0) * m.density).astype(np.float32))
    g = _launch_per_fluid(wp, sim, pressure_gradient, wp.vec2)
    err = np.linalg.norm(g - G_TRUE, axis=1) / np.linalg.norm(G_TRUE)
    assert err.max() < 2e-3, err.max()


def test_velocity_gradient_of_a_linear_field(wp):
    """<grad v>_i of v = A x + c is A on every fluid row, the surface particles beside the walls too: the
    sum takes the same pairs as B (no air), else the walls above the water, left out of B, bend it."""
    from warpsph.kernels.operators import velocity_gradient

    sim = _disordered(wp)
    s = sim.state
    x = s.x.numpy()
    s.v.assign((x @ A_TRUE.T + np.array([0.1, -0.05])).astype(np.float32))
    g = _launch_per_fluid(wp, sim, velocity_gradient, wp.mat22)
    err = np.abs(g - A_TRUE).max(axis=(1, 2)) / np.abs(A_TRUE).max()
    assert err.max() < 2e-3, err.max()


def test_divergence_of_a_linear_field_in_the_pressure_equation(wp):
    """div V*_i of the pressure equation (PPESystem.div_v, assemble_ppe) of V* = A x + c is tr A on every
    inner row, beside the walls and under the surface (its rows are Dirichlet: no divergence)."""
    sim = _disordered(wp)
    m, so, s = sim.model, sim.solver, sim.state
    x = s.x.numpy()
    so.v_star.assign((x @ A_TRUE.T + np.array([0.1, -0.05])).astype(np.float32))
    so.assemble_pressure(s)
    inner, surface, near_wall = _rows(sim)
    div = so.system.div_v.numpy()
    assert (inner & near_wall).sum() > 20
    err = np.abs(div[inner] - np.trace(A_TRUE)) / np.abs(A_TRUE).max()
    assert err.max() < 2e-3, err.max()
    assert np.all(div[surface] == 0.0)


def _laplacian_rows(sim, p):
    """sum_j a_ij (p_i - p_j) - c_i . grad p_i of the pressure equation's operator for field p: its
    weights with the known neighbours' (stored negative) taken as known, minus the linear-consistency
    term the right-hand side carries, so that it reads -lap p on any support [Pa/m^2]."""
    m, so = sim.model, sim.solver
    nf = m.n_fluid
    w, nbr = so.system.weight.numpy(), so.nbr.numpy()
    x = sim.state.x.numpy()
    out = np.zeros(nf)
    for i in range(nf):
        a_p, c = 0.0, np.zeros(2)
        for slot, ws in zip(_slots(sim, i), _slots(sim, i, weights=True)):
            j, a = nbr[slot], abs(w[ws])
            a_p += a * (p[i] - p[j])
            c += a * (x[i] - x[j])
        out[i] = a_p - c @ (2.0 * x[i])  # grad p of p = |x|^2 is 2 x
    return out


@pytest.mark.parametrize("jitter", [0.0, JITTER])
def test_laplacian_of_a_quadratic_field(wp, jitter):
    """-lap p of p = |x|^2 (lap p = 4) from the pressure equation's operator, with its consistency term,
    on the inner rows whose support the surface does not cut (walls and dummies carry the field):
    on the lattice to round-off (measured 2026-12-25: 3e-5 at worst), beside the walls included;
    jittered by 0.2 spacings the pair form is not exact (measured: median 1.1 %, worst 4.7 %), bounded
    at 3 % median and 12 % worst. A wrong factor, sign or wall weight moves every row by far more."""
    sim = _disordered(wp, jitter, shift=jitter > 0)
    m, so, s = sim.model, sim.solver, sim.state
    x = s.x.numpy()
    p = (x * x).sum(axis=1)
    so.v_star.zero_()
    so.assemble_pressure(s)
    lap = _laplacian_rows(sim, p)
    inner, surface, near_wall = _rows(sim)
    deep = inner & (x[: m.n_fluid, 1] < 0.3 - m.h - m.dx)
    assert (deep & near_wall).sum() > 20
    err = np.abs(-lap[deep] - 4.0) / 4.0
    if jitter == 0.0:
        assert err.max() < 1e-3, err.max()
    else:
        assert np.median(err) < 0.03 and err.max() < 0.12, (np.median(err), err.max())

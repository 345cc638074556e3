"""Kernel identities on lattices: Wendland unit integral, corrected gradient, free-surface flags."""

import math

import numpy as np
import pytest

from conftest import make_case


def test_wendland_integrates_to_one(wp):
    """int W dA = 1: the radial integral (exact quadrature) and the lattice sum sum_j V_j W_ij."""
    from warpsph.kernels.common import kernel_w

    h = 0.026
    w0 = 7.0 / (math.pi * h * h)

    @wp.kernel
    def eval_w(r: wp.array(dtype=float), out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = kernel_w(r[i], h, w0)

    r = np.linspace(0.0, h, 20001)
    out = wp.zeros(len(r), dtype=float, device="cpu")
    wp.launch(eval_w, dim=len(r), inputs=[wp.array(r.astype(np.float32), dtype=float, device="cpu")],
              outputs=[out], device="cpu")
    integral = np.trapezoid(2 * math.pi * r * out.numpy(), r)
    assert integral == pytest.approx(1.0, abs=2e-4)
    # lattice sum at spacing dx = h / 2.6 (the default support ratio): a quadrature of the same
    # integral whose error at this ratio is about 1 % (measured 1.0105), so 1.5 % is the bound
    dx = h / 2.6
    k = np.arange(-4, 5)
    gx, gy = np.meshgrid(k * dx, k * dx)
    rr = np.hypot(gx, gy).ravel()
    wp.launch(eval_w, dim=len(rr), inputs=[wp.array(rr.astype(np.float32), dtype=float, device="cpu")],
              outputs=[out], device="cpu")
    assert dx * dx * out.numpy()[: len(rr)].sum() == pytest.approx(1.0, abs=0.015)


def _geometry(case):
    from warpsph.runner import Simulation

    sim = Simulation(case, "cpu")
    return sim


@pytest.mark.parametrize("correction", [True, False])
def test_gradient_of_linear_field(wp, correction):
    """Corrected gradients are exact for a linear field, at the free surface too; plain ones are not."""
    from warpsph.kernels.common import SPHParams
    from warpsph.kernels.correction import pressure_gradient

    case = make_case(solver={"kernel_correction": correction})
    sim = _geometry(case)
    m, so, s = sim.model, sim.solver, sim.state
    g_true = np.array([3.0, -2.0])
    x = s.x.numpy()
    field = (x @ g_true + 5.0) * m.density  # p = rho (g . x + 5): grad p / rho = g_true
    s.p.assign(field.astype(np.float32))

    @wp.kernel
    def grad(x: wp.array(dtype=wp.vec2), p: wp.array(dtype=float), kind: wp.array(dtype=wp.int32),
             row_type: wp.array(dtype=wp.int32), dummy_wall: wp.array(dtype=wp.int32),
             corr: wp.array(dtype=wp.mat22), nbr: wp.array(dtype=wp.int32), nbr_count: wp.array(dtype=wp.int32),
             params: SPHParams, out: wp.array(dtype=wp.vec2)):
        i = wp.tid()
        out[i] = pressure_gradient(i, x, p, kind, row_type, dummy_wall, corr, nbr, nbr_count, params)

    out = wp.zeros(m.n_fluid, dtype=wp.vec2, device="cpu")
    wp.launch(grad, dim=m.n_fluid, inputs=[s.x, s.p, m.kind, so.row_type, m.dummy_wall, so.corr, so.nbr,
                                           so.nbr_count, m.params, out], device="cpu")
    err = np.linalg.norm(out.numpy() - g_true, axis=1) / np.linalg.norm(g_true)
    fs = so.free_surface_flags() != 0
    if correction:
        assert err.max() < 1e-3  # float32 round-off only, surface particles included
    else:
        assert err[fs].max() > 0.2  # a truncated support halves the plain gradient at the surface


def test_free_surface_flags_on_block(wp):
    """div r < 1.6 flags the top row of a block of water (the walls support its other sides) and,
    of a free-standing column, its exposed side; never the bulk."""
    sim = _geometry(make_case())
    fs = sim.solver.free_surface_flags() != 0
    dx = sim.model.dx
    y = sim.particles_init.x[: sim.model.n_fluid, 1]
    top = np.isclose(y, y.max())
    assert fs[top].all()
    assert not fs[~top].any()
    col = _geometry(make_case(fluid=[{"min": [0.0, 0.0], "max": [0.2, 0.3]}]))
    fs = col.solver.free_surface_flags() != 0
    x = col.particles_init.x[: col.model.n_fluid]
    exposed = np.isclose(x[:, 1], x[:, 1].max()) | np.isclose(x[:, 0], x[:, 0].max())
    assert fs[exposed].all()
    inner = (x[:, 1] < x[:, 1].max() - 1.5 * dx) & (x[:, 0] < x[:, 0].max() - 1.5 * dx)
    assert not fs[inner].any()

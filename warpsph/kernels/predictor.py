"""Predictor: intermediate velocity from body forces and viscosity (paper Eq. 6), and the
Smagorinsky eddy viscosity (paper Eq. 8)."""

import warp as wp

from .common import NeighborList, Particles, SPHParams, StepInputs, neighbor, sight_of
from .operators import corrected_grad_w, velocity_gradient

wp.set_module_options({"enable_backward": False})


@wp.kernel
def compute_eddy_viscosity(
    pa: Particles,
    nl: NeighborList,
    params: SPHParams,
    # outputs
    nu_t: wp.array(dtype=float),
):
    """Smagorinsky eddy viscosity nu_t = (c_s dx)^2 |S| [m^2/s], |S| = sqrt(2 S:S), for i < n_rows."""
    i = wp.tid()
    g = velocity_gradient(i, pa, nl, params)
    s = 0.5 * (g + wp.transpose(g))
    ss = s[0, 0] * s[0, 0] + s[1, 1] * s[1, 1] + 2.0 * s[0, 1] * s[0, 1]
    nu_t[i] = params.cs_dx_sq * wp.sqrt(2.0 * ss)


@wp.kernel
def predict_velocity(
    pa: Particles,
    nu_t: wp.array(dtype=float),
    nl: NeighborList,
    step: StepInputs,
    params: SPHParams,
    # outputs
    v_star: wp.array(dtype=wp.vec2),
):
    """V*_i = V_i + dt (f + sum_j 2 V_j (nu + nu_t) (V_i - V_j)/r_ij e_ij.(B_i grad_w_ij)), fluid only.

    step.body_force[0]: gravity plus any frame force [m/s^2]; nu_t [m^2/s], (n_rows,): the pair
    average (zero when laminar).
    Wall and dummy particles keep their (tank) velocity: v_star = v there, set by the caller.
    """
    i = wp.tid()
    x = pa.x
    v = pa.v
    x_i = x[i]
    v_i = v[i]
    b_i = pa.corr[i]
    visc = wp.vec2(0.0, 0.0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        x_ij = x_i - x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h and r_ij > 0.0:
            grad_w_ij = corrected_grad_w(b_i, x_ij, r_ij, params)
            e_ij = x_ij / r_ij
            nu_ij = params.nu
            if j < params.n_fluid:
                nu_ij += 0.5 * (nu_t[i] + nu_t[j])
            else:
                nu_ij += nu_t[i]
            visc += (2.0 * sight_of(nl, i, k) * params.vol * nu_ij * wp.dot(e_ij, grad_w_ij) / r_ij) * (v_i - v[j])
    v_star[i] = v_i + step.dt[0] * (step.body_force[0] + visc)

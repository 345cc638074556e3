"""Particle shifting (paper Eqs. 13-16) with a first-order Taylor correction of V and p.

``dr_i = eps sum_j V_j x_ij W_ij`` pushes a particle from crowded towards empty regions. At the free
surface it would push outward (the paper is silent; about 0.14-0.39 eps dx per step), so free-surface
particles keep only its tangential part (Lind et al. 2012), and the particles beneath them (within a
support) lose any outward part: left alone, the second row creeps into the first, 5e-4 dx a step
on a lattice at rest. A shift is capped at ``max_shift``.
"""

import warp as wp

from .common import FLUID, ROW_UNKNOWN, NeighborList, Particles, SPHParams, StepInputs
from .common import kernel_grad_w, kernel_w, neighbor, pair_share
from .operators import pressure_gradient, velocity_gradient

wp.set_module_options({"enable_backward": False})


@wp.struct
class Shift:
    """A step's shift of the fluid and its Taylor corrections (the solver allocates them once), each
    (n_fluid,): dr [m] and dv [m/s] (vec2), dp [Pa]."""

    dr: wp.array(dtype=wp.vec2)
    dv: wp.array(dtype=wp.vec2)
    dp: wp.array(dtype=float)


@wp.func
def default_step_share(step: StepInputs):
    """dt over the default step [-], at most 1: the step's share of the step the case's default Courant
    number and dt_max would take at this speed. That step is the divergence relaxation's time
    (step.divergence_time: 0 where the step is at least the default one, Simulation writes it each
    chunk), so a shorter step shifts by its share and the shift a second is the default step's."""
    tau = step.divergence_time[0]
    if tau <= 0.0:
        return 1.0
    return wp.min(step.dt[0] / tau, 1.0)


@wp.kernel
def compute_shift(
    pa: Particles,
    nl: NeighborList,
    step: StepInputs,
    params: SPHParams,
    # outputs
    shift: Shift,
):
    """Shift dr [m] and its Taylor corrections dv = <grad V>.dr [m/s], dp = rho dr.<grad p/rho> [Pa].

    Boundary particles above the free surface count as air (``common.share``), so that the wall
    above a contact line does not tilt the surface normal. Free-surface particles keep only the
    tangential part of their shift; particles beside them (the surface band) lose any outward part.
    """
    i = wp.tid()
    row_type = pa.row_type
    x_i = pa.x[i]
    s = wp.vec2(0.0, 0.0)
    grad_sum = wp.vec2(0.0, 0.0)
    near_surface = int(0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        s_j = pair_share(nl, i, k, j, pa, params)
        if pa.kind[j] == FLUID:
            if row_type[j] != ROW_UNKNOWN:
                near_surface = 1
        elif s_j <= 0.0:
            continue
        x_ij = x_i - pa.x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h:
            s += (s_j * params.vol * kernel_w(r_ij, params.h, params.w0)) * x_ij
            grad_sum += s_j * params.vol * kernel_grad_w(x_ij, r_ij, params.h, params.w0)
    d = params.shift_eps * s
    if params.shift_fickian == 1:
        d = -params.shift_eps * grad_sum
    elif params.shift_fickian == 2:  # Skillen et al. 2013: A h |u_i| dt, the same shift per distance travelled
        d = -(params.shift_eps * wp.length(pa.v[i]) * step.dt[0]) * grad_sum
    elif params.shift_fickian == 3:  # the Fickian shift as a rate: A h^2 each millisecond, whatever dt
        d = -(params.shift_eps * step.dt[0] / 1.0e-3) * grad_sum
    elif params.shift_fickian == 4:  # the Fickian shift of the default step, per second at shorter steps
        d = -(params.shift_eps * default_step_share(step)) * grad_sum
    free_surface = row_type[i] != ROW_UNKNOWN
    g = wp.length(grad_sum)
    if (free_surface or near_surface != 0) and g > 1.0e-6 / params.dx:
        n = -grad_sum / g  # outward normal
        d_n = wp.dot(d, n)
        if free_surface or d_n > 0.0:
            d = d - d_n * n
    m = wp.length(d)
    if m > params.max_shift:
        d = d * (params.max_shift / m)
    g_v = velocity_gradient(i, pa, nl, params)
    dp = shift.dp
    shift.dr[i] = d
    shift.dv[i] = g_v * d
    if free_surface:
        dp[i] = 0.0
    else:
        dp[i] = params.rho * wp.dot(d, pressure_gradient(i, pa, nl, params))


@wp.kernel
def apply_shift(
    shift: Shift,
    # outputs
    x: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
):
    """x += dr, v += dv, p += dp (fluid only)."""
    i = wp.tid()
    x[i] = x[i] + shift.dr[i]
    v[i] = v[i] + shift.dv[i]
    p[i] = p[i] + shift.dp[i]

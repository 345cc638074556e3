"""Per-particle geometry: free surface (div r), wall wetting, Bonet-Lok correction tensor.

``M_i = sum_j V_j x_ij (x) grad_w_ij`` (uncorrected). ``div r_i = -trace(M_i)`` is div r with the
UNcorrected gradient (with B applied it would be identically 2 and detect nothing): a fluid particle
is on the free surface where it is below ``fs_threshold``. A wall particle is submerged (a pressure
unknown) when a fluid particle lies within its support at its level or above it (against the
effective gravity g - a_wall), or, for a wall facing down (a lid, a baffle's underside), anywhere in it; else it is above the surface and counts as air (``is_air``).
Between the two, over ``[solver] wall_wet_band`` spacings, the fluid sees a share of its volume
(``wet``, ``common.share``): a contact line moving along a wall meets no switch.
``B_i = -M_i^-1`` (Bonet & Lok 1999; B = I in a full support), over the neighbours that are not air.
"""

import warp as wp

from .common import FLUID, ROW_KNOWN, ROW_UNKNOWN, ROW_ZERO, NeighborList, Particles, SPHParams, StepInputs
from .common import kernel_grad_w, neighbor, pair_share, sight_of

wp.set_module_options({"enable_backward": False})


@wp.func
def moment_matrix(i: int, pa: Particles, nl: NeighborList, skip_air: int, params: SPHParams):
    """M_i = sum_j V_j x_ij (x) grad_w_ij [-], leaving out air when skip_air != 0."""
    x_i = pa.x[i]
    m = wp.mat22(0.0, 0.0, 0.0, 0.0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        s_j = sight_of(nl, i, k)
        if skip_air != 0:
            s_j = pair_share(nl, i, k, j, pa, params)
            if s_j <= 0.0:
                continue
        x_ij = x_i - pa.x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h:
            m += (s_j * params.vol) * wp.outer(x_ij, kernel_grad_w(x_ij, r_ij, params.h, params.w0))
    return m


@wp.kernel
def detect_free_surface(
    x: wp.array(dtype=wp.vec2),
    nl: NeighborList,
    params: SPHParams,
    # outputs
    div_r: wp.array(dtype=float),
    row_type: wp.array(dtype=wp.int32),
):
    """Fluid particles (i < n_fluid): div r [-] and ROW_ZERO (free surface, p = 0) or ROW_UNKNOWN.

    div r < fs_threshold marks a surface, but also a small void inside the fluid (four neighbours
    missing around a particle give div r = 1.04): a p = 0 particle there blows the flow up (seen in
    the dam break at t = 0.136 s, a 20 kPa spike around one). A surface is one-sided, so it also
    needs a colour-function gradient |sum_j V_j grad W_ij| h above 0.3 (top row of a lattice: 1.18;
    symmetric voids: 0), unless the particle is nearly isolated (div r < 0.9: spray, thin jets).
    """
    i = wp.tid()
    x_i = x[i]
    div = float(0.0)
    grad_c = wp.vec2(0.0, 0.0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        x_ij = x_i - x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h:
            g = (sight_of(nl, i, k) * params.vol) * kernel_grad_w(x_ij, r_ij, params.h, params.w0)
            div -= wp.dot(x_ij, g)
            grad_c += g
    div_r[i] = div
    rt = ROW_UNKNOWN
    if div < params.fs_threshold:
        if div < 0.9 or wp.length(grad_c) * params.h > 0.3:
            rt = ROW_ZERO
    row_type[i] = rt


@wp.kernel
def classify_walls(
    x: wp.array(dtype=wp.vec2),
    kind: wp.array(dtype=wp.int32),
    wall_normal: wp.array(dtype=wp.vec2),
    wall_wet: wp.array(dtype=wp.int32),
    nl: NeighborList,
    step: StepInputs,
    params: SPHParams,
    # outputs
    row_type: wp.array(dtype=wp.int32),
    wet: wp.array(dtype=float),
):
    """Wall particles (launch over n_wall): their wetness wet [-] (the share of their volume the fluid
    sees) and ROW_UNKNOWN when it is above 0 (submerged: its pressure extrapolated), else ROW_KNOWN
    (air). With params.wet_band = b > 0 spacings: wet = clamp((t + 1/2) / b + 1/2, 0, 1), t the
    height of its highest fluid neighbour above it in spacings (b = 1: wet from level, dry from one
    spacing below, half-wet where the hard switch was); b = 0: wet = 1 from t = -1/2 on (the hard
    switch). For a ceiling (normal downwards) or a wall with wall_wet[k] != 0 (past a thin plate's
    free end, builder.ThinPlate: the plate's shadow, where fluid stands whatever the height), any
    fluid neighbour wets it. Up: against step.wall_force[0] = g - a_wall; wall_normal, wall_wet:
    shape (n_wall,); wet: shape (n_rows,), the wall entries written."""
    i = params.n_fluid + wp.tid()
    x_i = x[i]
    f = step.wall_force[0]
    g = wp.length(f)
    up = wp.vec2(0.0, 0.0)
    if g > 0.0:
        up = -f / g
    ceiling = wp.dot(wall_normal[wp.tid()], up) < -0.5 or wall_wet[wp.tid()] != 0  # a lid, a baffle's underside
    s = float(0.0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        if kind[j] == FLUID:
            if wp.length(x[j] - x_i) < params.h:
                if ceiling:
                    s = 1.0
                else:
                    top = wp.dot(x[j] - x_i, up) / params.dx  # the fluid neighbour's height above it [dx]
                    if params.wet_band > 0.0:
                        s = wp.max(s, wp.clamp((top + 0.5) / params.wet_band + 0.5, 0.0, 1.0))
                    elif top >= -0.5:
                        s = 1.0
    wet[i] = s
    if s > 0.0:
        row_type[i] = ROW_UNKNOWN
    else:
        row_type[i] = ROW_KNOWN


@wp.func
def floored_inverse(a: wp.mat22, lam_min: float):
    """The inverse of the 2 x 2 ``a`` with its singular values raised to ``lam_min`` at least (so its
    gain is at most 1 / lam_min in any direction) [-]: V diag(1 / max(s, lam_min)) U^T of a = U diag(s)
    V^T, the exact inverse where no singular value is below lam_min (for the moment matrix, symmetric
    and on inner rows positive definite, the singular values are its eigenvalues). An inverse built
    from the symmetric eigenvectors in closed form, equal to this to 4e-7 on every matrix we drew,
    still let still water beside thin plates be kicked to 5.6e-3 m/s in two of four runs of 1 s
    where this keeps it under 1.1e-5 m/s in four of four (docs/walls.md)."""
    u, s, v = wp.svd2(a)
    return v * wp.diag(wp.vec2(1.0 / wp.max(s[0], lam_min), 1.0 / wp.max(s[1], lam_min))) * wp.transpose(u)


@wp.kernel
def compute_correction(
    pa: Particles,
    nl: NeighborList,
    params: SPHParams,
    # outputs
    corr: wp.array(dtype=wp.mat22),
):
    """B_i [-] for all particles (dummies too: their pair terms enter the pressure equation).

    B_i = (-M_i)^-1 restores the gradient's first-order consistency; -M_i is the identity in a full
    support. On an inner fluid row (pressure solved) its eigenvalues are floored at
    ``params.correction_floor`` first: in a sheet two or three particles thick -M_i is nearly singular
    across the sheet (eigenvalues down to 0.3) and the exact inverse triples the pressure's push
    across it, which threw particles out of such sheets (docs/random_cases.md). A lattice's inner rows
    have eigenvalues of 0.9 and more, its top row (free surface: not floored) 0.49."""
    i = wp.tid()
    b = wp.identity(n=2, dtype=float)
    if params.kernel_correction != 0:
        m = moment_matrix(i, pa, nl, 1, params)
        if params.correction_floor > 0.0 and i < params.n_fluid and pa.row_type[i] == ROW_UNKNOWN:
            b = floored_inverse(-m, params.correction_floor)
        # a near-singular M (a few scattered neighbours) keeps the plain gradient
        elif wp.abs(wp.determinant(m)) > 0.05:
            b = -wp.inverse(m)
    corr[i] = b

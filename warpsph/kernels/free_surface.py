"""The free surface's pressure: p = 0 where the water ends, not on the surface particles' centres.

A particle stands for the square cell of side dx around it, so a free-surface particle's centre sits
half a spacing below the water's surface. Setting p = 0 on it moves the whole hydrostatic column up
by dx / 2 (5 % at mid-depth of 20 rows, 20 % two spacings down, and every force probe with it).
Instead a surface particle takes the hydrostatic pressure half a spacing under a surface normal to
the effective gravity f = g - a_tank:

    p_i = rho |f| dx / 2.

The pressure solve treats surface particles as known (Dirichlet) rows with these values. Where the
whole surface has them, they shift the fluid's pressure by a constant and change no force: the
flow is the one p = 0 gives, and the pressure is the physical one.

Chosen by measurement (docs/free_surface.md), against three others:
- p = 0 on the centres (``[solver] surface_pressure = "zero"``, the earlier default): still water
  reads 5 to 33 % low (dx = 25 mm, 12 rows; 0.1 to 0.9 of the depth); a free standing wave's period
  +1.81 % at dx = 10 mm (this form: +1.82 %);
- the fluid's own normal slope (a linear least-squares fit over the inner neighbours, vanishing
  half a spacing out along the normal): hydrostatics as exact, but the wave's period +3.5 % at
  10 mm (+1.7 % at 5 mm: first order): the fit lowers a crest's surface pressure by
  rho (dx / 2) omega^2 eta, and the restoring force by dx k tanh(kh), 7 % there;
- rho (dx / 2) f . n along each particle's normal: +2.05 %, the normals' tilt on a moving surface
  making the offset uneven; with a depth read off each particle's kernel sum, a tenth of a spacing
  of jitter went into the wall probes (10 % spikes in a swaying tank).
"""

import warp as wp

from .common import ROW_UNKNOWN, SPHParams

wp.set_module_options({"enable_backward": False})


@wp.kernel
def surface_pressure(
    row_type: wp.array(dtype=wp.int32),
    wall_force: wp.array(dtype=wp.vec2),
    params: SPHParams,
    # outputs
    p: wp.array(dtype=float),
):
    """p_i = rho |f| dx / 2 [Pa] on the free-surface particles (launch over the fluid; inner rows
    untouched). wall_force[0] = f = g - a_tank [m/s^2]."""
    i = wp.tid()
    if row_type[i] != ROW_UNKNOWN:
        p[i] = 0.5 * params.dx * params.rho * wp.length(wall_force[0])

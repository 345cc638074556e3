"""Host reads of a solver's state for guards, outputs and tools (between steps only: each is a
device-to-host copy, never part of the captured step)."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels import correction, diagnostics
from ..model import State


def fluid_stats(solver, s: State, margin: float, offset: float = 0.0) -> dict:
    """Max speed [m/s], non-finite count, fluid outside the tank (+ margin [m], the tank displaced
    by offset [m]), max |p| [Pa], fluid particles with a fluid neighbour nearer than dx/4, and the
    counters (the solver's neighbour overflow, the state's wall backstop contacts and escapes)."""
    m = solver.model
    solver.stats.zero_()
    lo = wp.vec2(offset - margin, -margin)
    hi = wp.vec2(offset + m.tank_length + margin, m.tank_lid + margin)
    solver._launch(diagnostics.reduce_fluid_stats, m.n_fluid, [s.x, s.v, s.p, lo, hi], [solver.stats])
    solver._launch(diagnostics.count_collapsed_pairs, m.n_fluid, [solver.particles(s), solver.nl, m.params],
                   [solver.stats])
    st = solver.stats.numpy()
    wc = s.wall_contacts.numpy()
    return {
        "max_speed": float(st[diagnostics.STAT_MAX_SPEED]),
        "nonfinite": int(st[diagnostics.STAT_NONFINITE]),
        "outside": int(st[diagnostics.STAT_OUTSIDE]),
        "max_pressure": float(st[diagnostics.STAT_MAX_P]),
        "collapsed": int(st[diagnostics.STAT_PAIRED]),
        "neighbor_overflow": int(solver.overflow.numpy()[0]),
        "wall_contacts": int(wc[correction.CONTACTS_PUT_BACK]),
        "wall_contacts_inner": int(wc[correction.CONTACTS_INNER]),
        "wall_escapes": int(wc[correction.CONTACTS_THROUGH]),
    }


def free_surface_flags(solver, s: State) -> np.ndarray:
    """The fluid's free-surface flags of state s (1 = free surface) from its last geometry pass,
    shape (n_fluid,)."""
    return s.row_type.numpy()[: solver.model.n_fluid]


def neighbor_table(solver) -> np.ndarray:
    """The neighbour lists, shape (n, max_neighbors) whatever the layout (slots past nbr_count are
    stale)."""
    m = solver.model
    cap, a = m.params.max_neighbors, solver.nbr.numpy()
    return a.reshape(cap, m.n).T if m.neighbor_layout == "slot" else a.reshape(m.n, cap)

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
    hi = wp.vec2(offset + m.face_length + margin, m.face_lid + margin)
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
        **{k: v for k, v in crutch_counts(s).items() if k != "energy_removed"},
    }


COUNTS = {"wall_contacts": correction.CONTACTS_PUT_BACK, "wall_contacts_inner": correction.CONTACTS_INNER,
          "wall_escapes": correction.CONTACTS_THROUGH, "wall_clips": correction.CONTACTS_CLIPPED,
          "collisions": correction.CONTACTS_COLLIDED, "wall_springs": correction.CONTACTS_SPRUNG}
ENERGIES = {"backstop": correction.REMOVED_BACKSTOP, "collisions": correction.REMOVED_COLLISIONS,
            "spring": correction.REMOVED_SPRING}


def crutch_counts(s: State) -> dict:
    """What held the fluid besides the pressure, since the start (a host read): the backstop's
    put-backs (all, inner fluid), the steps that ended in a solid, the particle-steps whose wall-ward
    velocity it took (``wall_clips``), those a pair collision changed (``collisions``), those the wall
    spring pushed (``wall_springs``), and the kinetic energy each took out (the spring's negative where it
    gave more than it took), ``energy_removed`` [J/m, per unit depth]."""
    wc = s.wall_contacts.numpy()
    e = s.removed_energy.numpy()
    return {**{k: int(wc[slot]) for k, slot in COUNTS.items()},
            "energy_removed": {k: float(e[slot]) for k, slot in ENERGIES.items()}}


def restore_crutch_counts(s: State, scalars: dict) -> None:
    """Put crutch_counts' values back from a checkpoint's scalars (absent ones: 0)."""
    wc = np.zeros(correction.N_CONTACTS, dtype=np.int32)
    for k, slot in COUNTS.items():
        wc[slot] = int(scalars.get(k, 0))
    s.wall_contacts.assign(wc)
    e = np.zeros(correction.N_REMOVED, dtype=np.float64)
    for k, slot in ENERGIES.items():
        e[slot] = float(scalars.get(f"energy_removed_{k}", 0.0))
    s.removed_energy.assign(e)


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

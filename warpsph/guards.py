"""The guards that stop a run which has gone wrong, with a diagnosis naming the worst particle.

``check(sim)`` reads the reduced fluid statistics once (a host read, between chunks) and raises
:class:`Unstable` on the first failed guard: non-finite values, a speed above the guard, fluid outside
the tank, particle clustering (pairs nearer than dx/4, or a neighbour list overflowing). The pressure
solve's guard (unconverged steps in a row) is ``Simulation._check_pressure_solve``, read from the
chunk's log. ``check_volume(sim, v)`` stops a fluid whose wet area has grown beyond
``max_area_gain``, at each reading of the volume (``Simulation.measure_volume``, at output times).
The limits are the case's ``[guards]``.
"""

from __future__ import annotations

import numpy as np

from .solver import readback


class Unstable(Exception):
    """A guard stopped the run; str() is the diagnosis."""


def check(sim) -> dict:
    """The fluid statistics of sim's state (readback.fluid_stats); raises Unstable on a failed guard."""
    m = sim.model
    st = readback.fluid_stats(sim.solver, sim.state, margin=m.dx, offset=sim.tank_offset())
    if st["nonfinite"]:
        trip(sim, f"non-finite position, velocity or pressure in {st['nonfinite']} fluid particles", "nonfinite")
    if st["max_speed"] > sim.max_speed_guard:
        trip(sim, f"max speed {st['max_speed']:.3g} m/s above the guard {sim.max_speed_guard:.3g} m/s", "speed")
    allowed = sim.case.guards.max_outside_fraction * m.n_fluid
    if st["outside"] > allowed:
        trip(sim, f"{st['outside']} fluid particles left the tank (allowed {int(allowed)})", "outside")
    collapsed = sim.case.guards.max_collapsed_fraction * m.n_fluid
    if st["collapsed"] > collapsed:
        trip(sim, f"particle clustering: {st['collapsed']} fluid particles have a neighbour nearer than dx/4 "
                  f"(allowed {int(collapsed)}: guards.max_collapsed_fraction)", "collapsed")
    if st["neighbor_overflow"]:
        trip(sim, f"particle clustering: {st['neighbor_overflow']} particles had more than "
                  f"{m.params.max_neighbors} neighbours (particles.max_neighbors)")
    return st


def check_volume(sim, v: dict) -> None:
    """Raises Unstable when v["area_drift"] (volume.VolumeMonitor's reading) is a gain beyond
    guards.max_area_gain (0: off). Only a gain: a thin film at a coarse spacing reads as a loss."""
    limit = sim.case.guards.max_area_gain
    if limit > 0.0 and np.isfinite(v["area_drift"]) and v["area_drift"] > limit:
        trip(sim, f"the fluid's wet area grew {100.0 * v['area_drift']:+.1f} % from its start (level "
                  f"{100.0 * v['level_drift']:+.1f} %), beyond guards.max_area_gain = {limit:g} "
                  "(solver.volume_relaxation_time keeps the area)")


def where(sim, what: str) -> str:
    """Where the trouble is: the worst fluid particle for the guard that tripped (a host read)."""
    d = sim.state.numpy()
    nf, m = sim.model.n_fluid, sim.model
    x, v, p = d["x"][:nf], d["v"][:nf], d["p"][:nf]
    if what == "nonfinite":
        bad = ~(np.isfinite(x).all(1) & np.isfinite(v).all(1) & np.isfinite(p))
        i = int(np.argmax(bad))
    elif what == "outside":
        q = x[:, 0] - sim.tank_offset()
        out = (q < -m.dx) | (q > m.face_length + m.dx) | (x[:, 1] < -m.dx) | (x[:, 1] > m.face_lid + m.dx)
        i = int(np.argmax(out))
    elif what == "collapsed":  # the fluid particle nearest to another, over its neighbour list
        so, cap = sim.solver, m.params.max_neighbors
        nbr = readback.neighbor_table(so)[:nf]
        count = so.nbr_count.numpy()[:nf]
        xa = d["x"]
        d2 = ((xa[nbr] - x[:, None, :]) ** 2).sum(-1)
        d2[(np.arange(cap)[None, :] >= count[:, None]) | (nbr >= nf)] = np.inf
        i = int(np.argmin(d2.min(axis=1)))
    else:
        i = int(np.nanargmax(np.linalg.norm(v, axis=1)))
    return (f"; worst: fluid particle {i} at ({x[i, 0]:.4g}, {x[i, 1]:.4g}) m, "
            f"v = ({v[i, 0]:.3g}, {v[i, 1]:.3g}) m/s, p = {p[i]:.4g} Pa")


def trip(sim, why: str, what: str = ""):
    """Stop the run: sim.diagnosis = "t = ... s, step ...: why[; worst: ...]", raised as Unstable."""
    at = where(sim, what) if what else ""
    sim.diagnosis = f"t = {sim.state.t:.6g} s, step {sim.state.step}: {why}{at}"
    raise Unstable(sim.diagnosis)

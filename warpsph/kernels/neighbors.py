"""Neighbour lists from a ``wp.HashGrid``: built once per step and reused by every stage.

A hash-grid query returns candidates from the cells around a point; this kernel keeps only those
closer than the support radius, so later stages loop over true neighbours.
"""

import warp as wp

from .common import NeighborList, SPHParams, neighbor_slot

wp.set_module_options({"enable_backward": False})


@wp.func
def keep(nl: NeighborList, i: int, j: int, count: int, params: SPHParams):
    """j into slot `count` of i's list while there is room; returns count + 1."""
    if count < params.max_neighbors:
        nl.index[neighbor_slot(nl, i, count)] = j
    return count + 1


@wp.func
def finish(nl: NeighborList, overflow: wp.array(dtype=wp.int32), i: int, count: int, params: SPHParams):
    """i's count, at most the slots; overflow[0] counts the particles with more neighbours."""
    nl.count[i] = wp.min(count, params.max_neighbors)
    if count > params.max_neighbors:
        wp.atomic_add(overflow, 0, 1)


@wp.kernel
def find_neighbors(
    grid: wp.uint64,
    x3: wp.array(dtype=wp.vec3),
    params: SPHParams,
    # outputs
    nl: NeighborList,
    overflow: wp.array(dtype=wp.int32),
):
    """List the neighbours (r_ij < h, j != i) of every particle (dummies too: they carry pair terms).

    x3: positions with z = 0 [m], shape (n,); nl: the lists written (index and count);
    overflow[0] counts particles with more neighbours than slots.
    """
    i = wp.tid()
    x_i = x3[i]
    count = int(0)  # every neighbour, kept or not: those past the slots are counted as lost
    for j in wp.hash_grid_query(grid, x_i, params.h):
        if j != i:
            if wp.length(x_i - x3[j]) < params.h:
                count = keep(nl, i, j, count, params)
    finish(nl, overflow, i, count, params)


@wp.struct
class ThinPlate:
    """One thin plate (builder.ThinPlate) on the device: axis 0 (thin along x) or 1, mid [m] its
    mid-line on that axis (a particle below it is on side 0); rect: the plate (x0, y0, x1, y1) [m]
    in the tank frame; block: the plate reaching on into the tank wall it stands on, as deep as
    the dummies go: what sight lines may not cross."""

    axis: int
    mid: float
    rect: wp.vec4
    block: wp.vec4


@wp.func
def crosses(a: wp.vec2, b: wp.vec2, r: wp.vec4):
    """Whether the segment a-b [m] meets the rectangle r = (x0, y0, x1, y1) (which may have no width)
    past its start."""
    t0 = float(0.0)
    t1 = float(1.0)
    d = b - a
    for k in range(2):
        lo = r[k]
        hi = r[k + 2]
        if wp.abs(d[k]) < 1.0e-12:
            if a[k] < lo or a[k] > hi:
                return False
        else:
            ta = (lo - a[k]) / d[k]
            tb = (hi - a[k]) / d[k]
            if ta > tb:
                tmp = ta
                ta = tb
                tb = tmp
            t0 = wp.max(t0, ta)
            t1 = wp.min(t1, tb)
            if t0 > t1:
                return False
    return t1 > 1.0e-6  # touching it only where the segment starts (a probe on a face) is no crossing


@wp.func
def in_sight(q_i: wp.vec2, tag_i: int, q_j: wp.vec2, tag_j: int, plates: wp.array(dtype=ThinPlate)):
    """Whether particles i and j (tank-frame positions q [m], side tags) see each other past the
    thin plates. Two ordinary particles: when the segment between them misses every plate. A wall
    or dummy particle of side s of plate k and an ordinary particle: when that one is on side s
    and the plate stands between them (the side's own solid, standing in for what lies behind the
    plate). Two of the same side's: always; of different sides: never."""
    for k in range(plates.shape[0]):
        pl = plates[k]
        vi = tag_i > 0 and (tag_i - 1) / 2 == k
        vj = tag_j > 0 and (tag_j - 1) / 2 == k
        if vi and vj:
            if (tag_i - 1) % 2 != (tag_j - 1) % 2:
                return False
        elif vi or vj:
            s_v = (tag_j - 1) % 2
            q_r = q_i
            if vi:
                s_v = (tag_i - 1) % 2
                q_r = q_j
            s_r = int(1)
            if q_r[pl.axis] < pl.mid:
                s_r = 0
            if s_r != s_v:
                return False
            if not crosses(q_i, q_j, pl.block):
                return False
        elif crosses(q_i, q_j, pl.block):
            return False
    return True


@wp.struct
class Sight:
    """What a query around a point needs to see past the thin plates (the probes' and the volume
    monitor's kernels, between steps): grid, a hash grid of the particles' current positions (cell
    width h); side_tag, as find_neighbors_sided's, (n,); plates, (n_plates,); offset: the tank's
    displacement [m] (the plates stand in the tank frame)."""

    grid: wp.uint64
    side_tag: wp.array(dtype=wp.int32)
    plates: wp.array(dtype=ThinPlate)
    offset: wp.vec2


def sight_struct(grid: int, side_tag, plates, offset) -> Sight:
    """A Sight around these (grid: a wp.HashGrid's id; offset: a wp.vec2 [m])."""
    s = Sight()
    s.grid, s.side_tag, s.plates, s.offset = grid, side_tag, plates, offset
    return s


@wp.func
def sees(sight: Sight, q: wp.vec2, j: int, x_j: wp.vec2):
    """Whether the point q (tank frame [m]; an ordinary one, side tag 0) sees particle j at x_j [m]
    (its current position) past the thin plates (in_sight)."""
    return in_sight(q, 0, x_j - sight.offset, sight.side_tag[j], sight.plates)


@wp.kernel
def find_neighbors_sided(
    grid: wp.uint64,
    x3: wp.array(dtype=wp.vec3),
    side_tag: wp.array(dtype=wp.int32),
    plates: wp.array(dtype=ThinPlate),
    tank_offset: wp.array(dtype=wp.vec2),
    params: SPHParams,
    # outputs
    nl: NeighborList,
    overflow: wp.array(dtype=wp.int32),
):
    """find_neighbors for a tank with thin plates: a pair is kept when in sight (in_sight). side_tag: 0, or 1 + 2 k + s for a wall or dummy particle of side s of plate k, shape
    (n,); tank_offset[0]: the tank's displacement [m] (the plates' regions are in its frame)."""
    i = wp.tid()
    x_i = x3[i]
    o = tank_offset[0]
    q_i = wp.vec2(x_i[0], x_i[1]) - o
    tag_i = side_tag[i]
    count = int(0)
    for j in wp.hash_grid_query(grid, x_i, params.h):
        if j != i:
            if wp.length(x_i - x3[j]) < params.h:
                if in_sight(q_i, tag_i, wp.vec2(x3[j][0], x3[j][1]) - o, side_tag[j], plates):
                    count = keep(nl, i, j, count, params)
    finish(nl, overflow, i, count, params)


@wp.kernel
def copy_to_grid_points(x: wp.array(dtype=wp.vec2), x3: wp.array(dtype=wp.vec3)):
    """Lift 2D positions [m] to the z = 0 plane for the hash grid."""
    i = wp.tid()
    p = x[i]
    x3[i] = wp.vec3(p[0], p[1], 0.0)

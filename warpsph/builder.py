"""Particle generation: fluid blocks on a lattice, tank walls with their dummy rows.

Everything here is numpy and runs once. The lattice has cells of side dx with centres at
``((i + 1/2) dx, (j + 1/2) dx)``; the tank interior is ``[0, L] x [0, H]``. The first ring of cells
outside it holds the wall particles; behind them, as many rows of dummy particles as the kernel
support reaches (a wall particle must see a full support). Each dummy takes its pressure from its
wall particle, the nearest point of the wall ring (found on the lattice, not by search).
A standing-wave start ([initial_surface]) stretches the fluid's columns to the curve
h + a cos(n pi x / L) (or, ``seeding = "lattice"``, seeds the lattice up to it: a staircase).
Each wall particle also carries its wetted faces (an area vector) and its wall group (a tank side or
a baffle), for the force probes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .fluid_start import hydrostatic_pressure, initial_surface, seed_fluid, stretch_columns
from .kinds import DUMMY, FLUID, WALL

# wall groups (force probes): the tank's four sides, then one per baffle
TANK_LEFT, TANK_RIGHT, TANK_BOTTOM, TANK_LID, BAFFLE0 = 0, 1, 2, 3, 4
TANK_SIDES = {"left": TANK_LEFT, "right": TANK_RIGHT, "bottom": TANK_BOTTOM, "lid": TANK_LID}


@dataclass
class ParticleSet:
    """Initial particles, ordered [fluid | wall | dummy].

    x: positions [m], shape (n, 2); kind: FLUID/WALL/DUMMY, shape (n,);
    dummy_wall: index of the wall particle of each dummy, shape (n_dummy,);
    p: initial (hydrostatic) pressure [Pa], shape (n,);
    wall_normal: unit normal of each wall particle, pointing into the fluid, shape (n_wall, 2);
    wall_face: the faces each wall particle shares with the fluid domain, as an area vector per unit
    depth [m] pointing into the fluid (dx n on a flat wall, 0 at a convex corner), shape (n_wall, 2);
    wall_group: the wall group of each wall particle (TANK_LEFT.. TANK_LID, or BAFFLE0 + b for
    baffle b), shape (n_wall,).
    side_tag: 0, or 1 + 2 k + s for the wall and dummy particles of side s of thin plate k (see
    thin_plates), shape (n,); thin: the thin plates (ThinPlate), in the order k; wall_wet: 1 for a
    thin plate's wall particle past the plate's free end (geometry.classify_walls), shape (n_wall,).
    """

    x: np.ndarray
    kind: np.ndarray
    dummy_wall: np.ndarray
    wall_normal: np.ndarray
    p: np.ndarray
    n_fluid: int
    n_wall: int
    n_dummy: int
    dummy_rows: int
    wall_face: np.ndarray | None = None
    wall_group: np.ndarray | None = None
    side_tag: np.ndarray | None = None
    thin: list | None = None
    wall_wet: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.x)


def dummy_rows_for(support_ratio: float) -> int:
    """Dummy rows behind the wall row so that a wall particle sees a full support (k dx < h)."""
    return max(1, int(math.ceil(support_ratio - 1e-9)) - 1)


def baffle_rectangles(case) -> list[tuple[float, float, float, float]]:
    """The case's baffles as rectangles (x0, y0, x1, y1) [m] in the tank frame."""
    return [tuple(b.rectangle(case)) for b in getattr(case, "baffles", [])]


def snapped(rect, dx: float) -> tuple[float, float, float, float]:
    """A baffle rectangle [m] moved out to the faces of the lattice cells it holds (a zero-thickness
    plate: to the nearest lattice line)."""
    x0, y0, x1, y1 = rect
    lo = lambda a: math.floor(a / dx + 0.5) * dx  # noqa: E731 - first cell centre inside, minus dx/2
    hi = lambda a: math.ceil(a / dx - 0.5) * dx  # noqa: E731
    a, b, c, d = lo(x0), lo(y0), hi(x1), hi(y1)
    return (a, b, max(a, c), max(b, d))


@dataclass
class ThinPlate:
    """A baffle thinner than the rows its faces need (config.baffle_min_rows): each side s gets its
    own wall and dummy particles, those of a baffle config.baffle_min_rows spacings thick whose face
    is the plate's face on that side, reaching on past the plate's ends as deep as the dummies go
    (into the tank wall it stands on; past a free end: the shadow the end casts): ``virtual[s]``. A
    particle sees them where the plate stands between them; sight lines between ordinary particles
    may not cross ``block`` (the plate, reaching into the wall it stands on the same way):
    kernels.neighbors.sight_share. Rectangles (x0, y0, x1, y1) [m], tank frame.

    baffle: its index in [[baffles]]; rect: the plate (snapped; x0 == x1 or y0 == y1 for zero
    thickness); axis: 0 if thin along x (a vertical plate), 1 along y; mid: the plate's mid-line on
    that axis [m]: a particle below it is on side 0, at or above it on side 1; band [m]: the
    width past a free end over which a sight line goes from blocked to clear (``[solver]
    plate_sight_band`` spacings; 0: a hard line)
    (kernels.neighbors.cover: measured, a hard switch there let two particles flanking the end
    jump towards it in still water); tol [m]: how far in past the block's end a hard sight line
    must cross to be blocked (END_TOL spacings: a plate's ends stand on lattice nodes, so on a
    lattice the diagonals through an end are sight lines that round-off alone blocked or cleared;
    a fluid pair and the solid particle standing in for one of them then disagreed, which left a
    hole in the sums that the shift pulled the particle into: docs/walls.md)."""

    baffle: int
    rect: tuple
    axis: int
    mid: float
    virtual: tuple
    block: tuple
    band: float
    tol: float


END_TOL = 0.01  # [spacings] ThinPlate.tol


def thin_plates(case) -> list[ThinPlate]:
    """The case's baffles thinner than config.baffle_min_rows spacings, as ThinPlate."""
    from .config import baffle_min_rows

    dx = case.particles.spacing
    t_min = baffle_min_rows(case) * dx
    reach = (dummy_rows_for(case.particles.support_ratio) + 1) * dx
    L, H = case.tank.length, case.tank.height
    out = []
    for b, r in enumerate(baffle_rectangles(case)):
        x0, y0, x1, y1 = snapped(r, dx)
        w, h = x1 - x0, y1 - y0
        if min(w, h) >= t_min * (1 - 1e-9):
            continue
        axis = 0 if w <= h else 1
        lo, hi = (x0, x1) if axis == 0 else (y0, y1)
        # each side's block: its face, then inwards; along the plate, past both ends by the dummies'
        # depth (into the wall it stands on; past a free end, where a particle beside the end sees
        # the plate's shadow: measured, a hole there let the shift pull the fluid in)
        k0, k1 = (1, 3) if axis == 0 else (0, 2)
        virtual = []
        for a, c in [(lo, lo + t_min), (hi - t_min, hi)]:
            v = [a, y0, c, y1] if axis == 0 else [x0, a, x1, c]
            v[k0] -= reach
            v[k1] += reach
            virtual.append(tuple(v))
        blk = [x0, y0, x1, y1]  # sight lines: the plate, and on into a tank wall it touches
        if blk[k0] <= 1e-9 * dx:
            blk[k0] -= reach
        if blk[k1] >= (H if axis == 0 else L) - 1e-9 * dx:
            blk[k1] += reach
        out.append(ThinPlate(b, (x0, y0, x1, y1), axis, 0.5 * (lo + hi), tuple(virtual), tuple(blk),
                              case.solver.plate_sight_band * dx, END_TOL * dx))
    return out


def _inside(cells: np.ndarray, dx: float, rect) -> np.ndarray:
    """Cells whose centres lie inside rect (x0, y0, x1, y1) [m]."""
    cx, cy = (cells[:, 0] + 0.5) * dx, (cells[:, 1] + 0.5) * dx
    return (cx > rect[0]) & (cx < rect[2]) & (cy > rect[1]) & (cy < rect[3])


OFFSETS = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]  # axis first


def solid_layout(nx: int, ny: int, rows: int, dx: float, rects, closed: bool = False):
    """Cells of the solids (tank walls and baffles) on the lattice, with their depth and wall partner.

    The grid covers i in [-R, nx + R), j in [-R, ny) with R = rows + 1, and j up to ny + R with a
    lid (closed tank; else the tank is open at the top).
    A cell is solid outside the tank's interior or where its centre lies inside a baffle. Its depth
    is the Chebyshev distance, in cells, to the nearest fluid cell: 1 is a wall particle, 2..R a dummy;
    deeper cells are left out. A dummy's partner is a neighbour one layer shallower, followed to a
    wall particle (axis neighbours first). Returns (cells (m, 2), depth (m,), partner cells (m, 2),
    fluid-domain mask over the interior (nx, ny)).
    """
    R = rows + 1
    i, j = np.meshgrid(np.arange(-R, nx + R), np.arange(-R, ny + (R if closed else 0)), indexing="ij")
    cx, cy = (i + 0.5) * dx, (j + 0.5) * dx
    solid = (i < 0) | (i >= nx) | (j < 0) | (j >= ny)
    for x0, y0, x1, y1 in rects:
        solid |= (cx > x0) & (cx < x1) & (cy > y0) & (cy < y1)
    depth = np.where(solid, np.iinfo(np.int32).max, 0).astype(np.int64)
    partner = np.full(solid.shape + (2,), -1, dtype=np.int64)
    idx = np.stack([i, j], axis=-1)
    for k in range(1, R + 1):
        for di, dj in OFFSETS:
            nb = np.full(depth.shape, -1, dtype=np.int64)  # depth of the neighbour at (+di, +dj)
            src = (slice(max(di, 0), depth.shape[0] + min(di, 0)), slice(max(dj, 0), depth.shape[1] + min(dj, 0)))
            dst = (slice(max(-di, 0), depth.shape[0] + min(-di, 0)), slice(max(-dj, 0), depth.shape[1] + min(-dj, 0)))
            nb[dst] = depth[src]
            nb_partner = np.full(partner.shape, -1, dtype=np.int64)
            nb_partner[dst] = partner[src] if k > 1 else idx[src]
            take = (depth > k) & (nb == k - 1)
            depth[take] = k
            partner[take] = nb_partner[take] if k > 1 else idx[take]
    keep = solid & (depth <= R)
    fluid_domain = ~solid[R : R + nx, R : R + ny]
    return idx[keep], depth[keep], partner[keep], fluid_domain


def wall_normals(walls: np.ndarray, fluid_domain: np.ndarray) -> np.ndarray:
    """Unit normal of each wall cell into the fluid: towards its fluid-domain neighbours across a
    face (or, at a convex corner with none, across a vertex)."""
    nx, ny = fluid_domain.shape

    def free(a, b):
        inside = (a >= 0) & (a < nx) & (b >= 0) & (b < ny)
        out = np.zeros(len(a), dtype=bool)
        out[inside] = fluid_domain[a[inside], b[inside]]
        return out

    n = np.zeros((len(walls), 2))
    for di, dj in OFFSETS[:4]:
        n[free(walls[:, 0] + di, walls[:, 1] + dj)] += (di, dj)
    none = np.linalg.norm(n, axis=1) == 0
    for di, dj in OFFSETS[4:]:
        hit = none & free(walls[:, 0] + di, walls[:, 1] + dj)
        n[hit] += (di, dj)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(norm > 0, norm, 1.0)


def wall_faces(walls: np.ndarray, fluid_domain: np.ndarray, dx: float, rects) -> tuple[np.ndarray, np.ndarray]:
    """Area vector [m] (dx times the sum of the face directions towards fluid-domain cells) and wall
    group of each wall cell: a cell inside the tank's interior belongs to the first baffle whose
    rectangle holds its centre, one outside to the tank side it lies beyond. The faces of all wall
    cells tile the solids' wetted outline on the lattice exactly once."""
    nx, ny = fluid_domain.shape
    i, j = walls[:, 0], walls[:, 1]
    face = np.zeros((len(walls), 2))
    for di, dj in OFFSETS[:4]:
        a, b = i + di, j + dj
        ok = (a >= 0) & (a < nx) & (b >= 0) & (b < ny)
        ok[ok] = fluid_domain[a[ok], b[ok]]
        face[ok] += (di, dj)
    group = np.select([i < 0, i >= nx, j < 0, j >= ny], [TANK_LEFT, TANK_RIGHT, TANK_BOTTOM, TANK_LID], -1)
    cx, cy = (i + 0.5) * dx, (j + 0.5) * dx
    for b, (x0, y0, x1, y1) in enumerate(rects):  # overlapping baffles: the first one wins
        group[(group == -1) & (cx > x0) & (cx < x1) & (cy > y0) & (cy < y1)] = BAFFLE0 + b
    assert np.all(group >= 0), "a solid cell inside the tank that belongs to no baffle"
    return face * dx, group.astype(np.int32)


def _side_set(case, nx, ny, rows, dx, thick, plate: ThinPlate, side: int, closed: bool):
    """Wall and dummy cells of one side of a thin plate: the solid layout of the tank with the
    side's virtual block (ThinPlate.virtual) in place of the plate, the cells inside that block.
    Returns (walls, dummies, the wall cell of each dummy, normals, faces, groups, wall_wet)."""
    block = plate.virtual[side]
    groups = list(baffle_rectangles(case))
    groups[plate.baffle] = block
    cells, depth, partner, domain = solid_layout(nx, ny, rows, dx, list(thick) + [block], closed)
    keep = _inside(cells, dx, block)
    cells, depth, partner = cells[keep], depth[keep], partner[keep]
    walls, dummies, partner = cells[depth == 1], cells[depth > 1], partner[depth > 1]
    normal = wall_normals(walls, domain)
    face, group = wall_faces(walls, domain, dx, [snapped(r, dx) for r in groups])
    # only the plate's own faces carry area (the block's far faces are no part of it): its face on
    # this side, and half of each free end (t / 2 on the face wall next to it; the other side's set
    # has the other half)
    x0, y0, x1, y1 = plate.rect
    cx, cy = (walls[:, 0] + 0.5) * dx, (walls[:, 1] + 0.5) * dx
    a = plate.axis
    c, along = (cx, cy)[a], (cy, cx)[a]
    lo, hi = (y0, y1) if a == 0 else (x0, x1)
    at_face = (along > lo) & (along < hi) & np.isclose(
        c, (plate.rect[a] + 0.5 * dx) if side == 0 else (plate.rect[a + 2] - 0.5 * dx))
    thin_face = face.copy()
    thin_face[:, a] = np.where(at_face, face[:, a], 0.0)
    thin_face[:, 1 - a] = 0.0
    half = 0.5 * (plate.rect[a + 2] - plate.rect[a])
    end = case.tank.height if a == 0 else case.tank.length
    if hi < end - 1e-9 * dx:  # a free end at hi
        thin_face[at_face & np.isclose(along, hi - 0.5 * dx), 1 - a] = half
    if lo > 1e-9 * dx:
        thin_face[at_face & np.isclose(along, lo + 0.5 * dx), 1 - a] = -half
    thin_face[group != BAFFLE0 + plate.baffle] = face[group != BAFFLE0 + plate.baffle]
    wet = ((along < lo) | (along > hi)) & (group == BAFFLE0 + plate.baffle)
    return walls, dummies, partner, normal, thin_face, group, wet.astype(np.int32)


def lattice_cells(case) -> tuple[int, int]:
    """The tank's interior in whole spacings (nx, ny): round(L / dx), round(H / dx). The solids'
    faces stand at nx dx and ny dx, which a length that is no whole number of spacings is not."""
    dx = case.particles.spacing
    return int(round(case.tank.length / dx)), int(round(case.tank.height / dx))


def build_particles(case) -> ParticleSet:
    """Lay out fluid, wall and dummy particles for a case (see module docstring). A thin plate
    (ThinPlate) is no solid of the common layout: each of its sides gets its own set."""
    dx = case.particles.spacing
    nx, ny = lattice_cells(case)
    rows = dummy_rows_for(case.particles.support_ratio)
    closed = getattr(case.tank, "closed", False)
    thin = thin_plates(case)
    thin_ids = {p.baffle for p in thin}
    thick = [snapped(r, dx) for b, r in enumerate(baffle_rectangles(case)) if b not in thin_ids]
    cells, depth, partner, fluid_domain = solid_layout(nx, ny, rows, dx, thick, closed=closed)
    if thin:  # no fluid inside a plate of one spacing or more
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        grid = np.stack([ii.ravel(), jj.ravel()], axis=1)
        for pl in thin:
            fluid_domain &= ~_inside(grid, dx, pl.rect).reshape(nx, ny)
    surface = initial_surface(case)
    cut = surface[:2] if surface is not None and surface[2] == "lattice" else None
    fluid = seed_fluid([(b.min, b.max) for b in case.fluid], dx, fluid_domain, cut)
    walls, dummies, partner = cells[depth == 1], cells[depth > 1], partner[depth > 1]
    normal = wall_normals(walls, fluid_domain)
    face, group = wall_faces(walls, fluid_domain, dx, [snapped(r, dx) for r in baffle_rectangles(case)])
    w_sets, d_sets, p_sets = [walls], [dummies], [partner]
    n_sets, f_sets, g_sets = [normal], [face], [group]
    w_tag, d_tag = [np.zeros(len(walls), np.int32)], [np.zeros(len(dummies), np.int32)]
    wet = [np.zeros(len(walls), np.int32)]
    for k, pl in enumerate(thin):
        for side in (0, 1):
            w, dm, pa, nn, ff, gg, ww = _side_set(case, nx, ny, rows, dx, thick, pl, side, closed)
            w_sets.append(w), d_sets.append(dm), p_sets.append(pa), wet.append(ww)
            n_sets.append(nn), f_sets.append(ff), g_sets.append(gg)
            w_tag.append(np.full(len(w), 1 + 2 * k + side, np.int32))
            d_tag.append(np.full(len(dm), 1 + 2 * k + side, np.int32))

    # each dummy's wall particle, by its cell, within its own set
    n_fluid = len(fluid)
    n_wall = sum(len(w) for w in w_sets)
    R = rows + 1
    key = lambda c: (c[:, 0] + R) * (ny + 2 * R + 1) + (c[:, 1] + R)  # noqa: E731
    dummy_wall, offset = [], n_fluid
    for w, pa in zip(w_sets, p_sets):
        order = np.argsort(key(w))
        pos = np.searchsorted(key(w)[order], key(pa))
        assert np.all(key(w)[order][np.minimum(pos, len(w) - 1)] == key(pa)), "a dummy whose wall is not in its set"
        dummy_wall.append(offset + order[pos])
        offset += len(w)
    dummy_wall = np.concatenate(dummy_wall).astype(np.int32)

    walls, dummies = np.concatenate(w_sets), np.concatenate(d_sets)
    all_cells = np.concatenate([fluid, walls, dummies])
    x = (all_cells + 0.5) * dx
    if surface is not None and surface[2] == "stretched":
        x[:n_fluid, 1] = stretch_columns(fluid, dx, surface[0], surface[1])
    kind = np.concatenate(
        [np.full(n_fluid, FLUID), np.full(n_wall, WALL), np.full(len(dummies), DUMMY)]
    ).astype(np.int32)
    p = hydrostatic_pressure(x, kind == FLUID, dx, case, None if surface is None else surface[1])
    side_tag = np.concatenate([np.zeros(n_fluid, np.int32)] + w_tag + d_tag)
    return ParticleSet(x, kind, dummy_wall, np.concatenate(n_sets), p, n_fluid, n_wall, len(dummies), rows,
                       np.concatenate(f_sets), np.concatenate(g_sets).astype(np.int32), side_tag, thin,
                       np.concatenate(wet))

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

FLUID, WALL, DUMMY = 0, 1, 2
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

    @property
    def n(self) -> int:
        return len(self.x)


def dummy_rows_for(support_ratio: float) -> int:
    """Dummy rows behind the wall row so that a wall particle sees a full support (k dx < h)."""
    return max(1, int(math.ceil(support_ratio - 1e-9)) - 1)


def baffle_rectangles(case) -> list[tuple[float, float, float, float]]:
    """The case's baffles as rectangles (x0, y0, x1, y1) [m] in the tank frame."""
    return [tuple(b.rectangle(case)) for b in getattr(case, "baffles", [])]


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


def seed_fluid(blocks, dx: float, fluid_domain: np.ndarray, surface=None) -> np.ndarray:
    """Cells of the fluid domain whose centres lie in any block [min, max]; returns (m, 2) ints.

    surface: None, or (h, eta) with eta(x) [m] the initial free surface ([initial_surface]): blocks
    whose top is at h reach up to max(h, eta), and no cell above eta is seeded (the lattice is
    filled up to the curve: a crest above h is water, a trough below it is not).
    """
    nx, ny = fluid_domain.shape
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    cx, cy = (i + 0.5) * dx, (j + 0.5) * dx
    inside = np.zeros(i.shape, dtype=bool)
    eta = None if surface is None else surface[1](cx)
    for lo, hi in blocks:
        top = hi[1] if eta is None or abs(hi[1] - surface[0]) > 1e-9 * dx else np.maximum(hi[1], eta)
        inside |= (cx > lo[0]) & (cx < hi[0]) & (cy > lo[1]) & (cy < top)
    if eta is not None:
        inside &= cy < eta
    inside &= fluid_domain
    return np.stack([i[inside], j[inside]], axis=1)


def initial_surface(case):
    """(h, eta, seeding) of the case's standing-wave start: eta(x) = h + a cos(n pi x / L) [m], h the
    top of the highest fluid block; None for a flat start (amplitude 0, or no [initial_surface])."""
    s = getattr(case, "initial_surface", None)
    if s is None or s.amplitude == 0.0:
        return None
    h = max(b.max[1] for b in case.fluid)
    k = s.mode * math.pi / case.tank.length
    return h, lambda x: h + s.amplitude * np.cos(k * x), s.seeding


def stretch_columns(cells: np.ndarray, dx: float, h: float, eta) -> np.ndarray:
    """Heights [m] of the fluid cells with each column's top run stretched to the surface eta(x):
    ``seeding = "stretched"``.

    A column whose fluid reaches the still-water level h (its top face within dx/2 of h) has its run
    of consecutive cells below the top, from its floor f (the bottom, a baffle's top, a block's
    bottom) up, mapped linearly so that the top face moves by eta(x) - h: the spacing in the column
    becomes dx (eta - f) / (h - f) and the surface is smooth (a lattice cut is a staircase).
    Other columns, and the rows below a gap, stay on the lattice.
    """
    y = (cells[:, 1] + 0.5) * dx
    out = y.copy()
    for i in np.unique(cells[:, 0]):
        sel = np.nonzero(cells[:, 0] == i)[0]
        js = cells[sel, 1]
        top = js.max()
        t = (top + 1) * dx
        if abs(t - h) > 0.5 * dx * (1 + 1e-9):
            continue
        present = set(js.tolist())
        jb = top
        while jb - 1 in present:
            jb -= 1
        f = jb * dx
        scale = (t + float(eta((i + 0.5) * dx)) - h - f) / (t - f)
        run = sel[js >= jb]
        out[run] = f + (y[run] - f) * scale
    return out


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


def build_particles(case) -> ParticleSet:
    """Lay out fluid, wall and dummy particles for a case (see module docstring)."""
    dx = case.particles.spacing
    nx = int(round(case.tank.length / dx))
    ny = int(round(case.tank.height / dx))
    rows = dummy_rows_for(case.particles.support_ratio)
    cells, depth, partner, fluid_domain = solid_layout(nx, ny, rows, dx, baffle_rectangles(case),
                                                       closed=getattr(case.tank, "closed", False))
    surface = initial_surface(case)
    cut = surface[:2] if surface is not None and surface[2] == "lattice" else None
    fluid = seed_fluid([(b.min, b.max) for b in case.fluid], dx, fluid_domain, cut)
    walls, dummies, partner = cells[depth == 1], cells[depth > 1], partner[depth > 1]

    # each dummy's wall particle, by its cell
    R = rows + 1
    key = lambda c: (c[:, 0] + R) * (ny + 2 * R + 1) + (c[:, 1] + R)  # noqa: E731
    order = np.argsort(key(walls))
    pos = np.searchsorted(key(walls)[order], key(partner))
    assert np.all(key(walls)[order][np.minimum(pos, len(walls) - 1)] == key(partner))
    n_fluid, n_wall = len(fluid), len(walls)
    dummy_wall = (n_fluid + order[pos]).astype(np.int32)

    all_cells = np.concatenate([fluid, walls, dummies])
    x = (all_cells + 0.5) * dx
    if surface is not None and surface[2] == "stretched":
        x[:n_fluid, 1] = stretch_columns(fluid, dx, surface[0], surface[1])
    kind = np.concatenate(
        [np.full(n_fluid, FLUID), np.full(n_wall, WALL), np.full(len(dummies), DUMMY)]
    ).astype(np.int32)
    p = hydrostatic_pressure(x, kind, dx, case, None if surface is None else surface[1])
    normal = wall_normals(walls, fluid_domain)
    face, group = wall_faces(walls, fluid_domain, dx, baffle_rectangles(case))
    return ParticleSet(x, kind, dummy_wall, normal, p, n_fluid, n_wall, len(dummies), rows, face, group)


def hydrostatic_pressure(x, kind, dx, case, eta=None) -> np.ndarray:
    """Initial pressure: rho |g| (surface above - y), zero on the water's surface: a standing-wave
    start's curve eta(x) ([initial_surface]), else dx / 2 above each column's top fluid particle.

    Only a warm start for the first pressure solve; columns outside the fluid take the nearest one.
    """
    g = math.hypot(*case.fluid_properties.gravity)
    rho = case.fluid_properties.density
    p = np.zeros(len(x))
    fluid = kind == FLUID
    if not fluid.any() or g == 0.0:
        return p
    nx = int(round(case.tank.length / dx))
    col = np.clip(np.floor(x[:, 0] / dx).astype(int), 0, nx - 1)
    top = np.full(nx, -np.inf)
    np.maximum.at(top, col[fluid], x[fluid, 1])
    surface = top[col] + 0.5 * dx
    if eta is not None:
        surface = eta(np.clip(x[:, 0], 0.0, case.tank.length))
    has = np.isfinite(top[col])
    p[has] = rho * g * np.maximum(surface[has] - x[has, 1], 0.0)
    return p

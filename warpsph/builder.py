"""Particle generation: fluid blocks on a lattice, tank walls with their dummy rows.

Everything here is numpy and runs once. The lattice has cells of side dx with centres at
``((i + 1/2) dx, (j + 1/2) dx)``; the tank interior is ``[0, L] x [0, H]``. The first ring of cells
outside it holds the wall particles; behind them, as many rows of dummy particles as the kernel
support reaches (a wall particle must see a full support). Each dummy takes its pressure from its
wall particle, the nearest point of the wall ring (found on the lattice, not by search).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FLUID, WALL, DUMMY = 0, 1, 2


@dataclass
class ParticleSet:
    """Initial particles, ordered [fluid | wall | dummy].

    x: positions [m], shape (n, 2); kind: FLUID/WALL/DUMMY, shape (n,);
    dummy_wall: index of the wall particle of each dummy, shape (n_dummy,);
    p: initial (hydrostatic) pressure [Pa], shape (n,);
    wall_normal: unit normal of each wall particle, pointing into the fluid, shape (n_wall, 2).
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


def seed_fluid(blocks, dx: float, fluid_domain: np.ndarray) -> np.ndarray:
    """Cells of the fluid domain whose centres lie in any block [min, max]; returns (m, 2) ints."""
    nx, ny = fluid_domain.shape
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    cx, cy = (i + 0.5) * dx, (j + 0.5) * dx
    inside = np.zeros(i.shape, dtype=bool)
    for lo, hi in blocks:
        inside |= (cx > lo[0]) & (cx < hi[0]) & (cy > lo[1]) & (cy < hi[1])
    inside &= fluid_domain
    return np.stack([i[inside], j[inside]], axis=1)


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


def build_particles(case) -> ParticleSet:
    """Lay out fluid, wall and dummy particles for a case (see module docstring)."""
    dx = case.particles.spacing
    nx = int(round(case.tank.length / dx))
    ny = int(round(case.tank.height / dx))
    rows = dummy_rows_for(case.particles.support_ratio)
    cells, depth, partner, fluid_domain = solid_layout(nx, ny, rows, dx, baffle_rectangles(case),
                                                       closed=getattr(case.tank, "closed", False))
    fluid = seed_fluid([(b.min, b.max) for b in case.fluid], dx, fluid_domain)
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
    kind = np.concatenate(
        [np.full(n_fluid, FLUID), np.full(n_wall, WALL), np.full(len(dummies), DUMMY)]
    ).astype(np.int32)
    p = hydrostatic_pressure(x, kind, fluid, dx, case)
    normal = wall_normals(walls, fluid_domain)
    return ParticleSet(x, kind, dummy_wall, normal, p, n_fluid, n_wall, len(dummies), rows)


def hydrostatic_pressure(x, kind, fluid_cells, dx, case) -> np.ndarray:
    """Initial pressure: rho |g| (top of the fluid column above - y), zero at the top fluid row.

    Only a warm start for the first pressure solve; columns outside the fluid take the nearest one.
    """
    g = math.hypot(*case.fluid_properties.gravity)
    rho = case.fluid_properties.density
    p = np.zeros(len(x))
    if len(fluid_cells) == 0 or g == 0.0:
        return p
    nx = int(round(case.tank.length / dx))
    top = np.full(nx, -np.inf)
    np.maximum.at(top, fluid_cells[:, 0], (fluid_cells[:, 1] + 0.5) * dx)
    col = np.clip(np.floor(x[:, 0] / dx).astype(int), 0, nx - 1)
    has = np.isfinite(top[col])
    p[has] = rho * g * np.maximum(top[col][has] - x[has, 1], 0.0)
    return p

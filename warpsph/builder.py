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
    wall_dummy_start, wall_dummies: the dummies of each wall particle (CSR: wall k owns
    wall_dummies[wall_dummy_start[k]:wall_dummy_start[k + 1]], global indices);
    p: initial (hydrostatic) pressure [Pa], shape (n,);
    wall_normal: unit normal of each wall particle, pointing into the fluid, shape (n_wall, 2).
    """

    x: np.ndarray
    kind: np.ndarray
    dummy_wall: np.ndarray
    wall_dummy_start: np.ndarray
    wall_dummies: np.ndarray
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


def seed_fluid(blocks, dx: float, nx: int, ny: int) -> np.ndarray:
    """Cells of the tank interior whose centres lie in any block [min, max]; returns (m, 2) ints."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    cx, cy = (i + 0.5) * dx, (j + 0.5) * dx
    inside = np.zeros(i.shape, dtype=bool)
    for lo, hi in blocks:
        inside |= (cx > lo[0]) & (cx < hi[0]) & (cy > lo[1]) & (cy < hi[1])
    return np.stack([i[inside], j[inside]], axis=1)


def tank_cells(nx: int, ny: int, rows: int):
    """Wall ring and dummy cells around the open-topped box of nx x ny cells.

    Returns (cells (m, 2) ints, layer (m,)): layer 1 is the wall ring, 2.. the dummies.
    """
    n_layers = 1 + rows
    i, j = np.meshgrid(np.arange(-n_layers, nx + n_layers), np.arange(-n_layers, ny), indexing="ij")
    out_x = np.maximum(-i, i - (nx - 1))  # cells outside in x (>= 1 beyond a side wall)
    out_y = -j  # cells below the bottom
    layer = np.maximum(np.maximum(out_x, out_y), 0)
    keep = layer >= 1
    return np.stack([i[keep], j[keep]], axis=1), layer[keep]


def build_particles(case) -> ParticleSet:
    """Lay out fluid, wall and dummy particles for a case (see module docstring)."""
    dx = case.particles.spacing
    nx = int(round(case.tank.length / dx))
    ny = int(round(case.tank.height / dx))
    rows = dummy_rows_for(case.particles.support_ratio)
    fluid = seed_fluid([(b.min, b.max) for b in case.fluid], dx, nx, ny)
    cells, layer = tank_cells(nx, ny, rows)
    walls = cells[layer == 1]
    dummies = cells[layer > 1]

    # the wall partner of a dummy cell: clamp it onto the ring
    partner = np.stack([np.clip(dummies[:, 0], -1, nx), np.maximum(dummies[:, 1], -1)], axis=1)
    width = nx + 2 * (rows + 1)
    key = lambda c: (c[:, 0] + rows + 1) * (ny + rows + 2) + (c[:, 1] + rows + 1)  # noqa: E731
    order = np.argsort(key(walls))
    pos = np.searchsorted(key(walls)[order], key(partner))
    n_fluid, n_wall = len(fluid), len(walls)
    dummy_wall = (n_fluid + order[pos]).astype(np.int32)
    assert width > 0 and np.all(key(walls)[order][pos] == key(partner))

    all_cells = np.concatenate([fluid, walls, dummies])
    x = (all_cells + 0.5) * dx
    kind = np.concatenate(
        [np.full(n_fluid, FLUID), np.full(n_wall, WALL), np.full(len(dummies), DUMMY)]
    ).astype(np.int32)
    p = hydrostatic_pressure(x, kind, fluid, dx, case)
    owner = dummy_wall - n_fluid
    wall_dummies = (n_fluid + n_wall + np.argsort(owner, kind="stable")).astype(np.int32)
    start = np.zeros(n_wall + 1, dtype=np.int32)
    np.cumsum(np.bincount(owner, minlength=n_wall), out=start[1:])
    normal = np.stack(
        [(walls[:, 0] < 0).astype(float) - (walls[:, 0] >= nx), (walls[:, 1] < 0).astype(float)], axis=1
    )
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return ParticleSet(x, kind, dummy_wall, start, wall_dummies, normal, p, n_fluid, n_wall, len(dummies), rows)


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

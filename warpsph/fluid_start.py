"""The fluid's start: its cells on the lattice, a standing wave's stretched columns, the warm-start
hydrostatic pressure. Numpy, run once by ``builder.build_particles``.
"""

from __future__ import annotations

import math

import numpy as np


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


def hydrostatic_pressure(x, fluid, dx, case, eta=None) -> np.ndarray:
    """Initial pressure: rho |g| (surface above - y), zero on the water's surface: a standing-wave
    start's curve eta(x) ([initial_surface]), else dx / 2 above each column's top fluid particle.

    Only a warm start for the first pressure solve; columns outside the fluid take the nearest one.
    x: positions [m], shape (n, 2); fluid: which are fluid, shape (n,) bool.
    """
    g = math.hypot(*case.fluid_properties.gravity)
    rho = case.fluid_properties.density
    p = np.zeros(len(x))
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

"""Measures for the accuracy and stability studies, on host arrays (numpy only, no Warp).

Particle positions are (n, 2) arrays in metres, pressures (n,) in Pa, dx the initial spacing [m].
Each measure is defined in its docstring; docs/stability.md repeats the definitions.
"""

from __future__ import annotations

import math

import numpy as np

# Koshizuka & Oka (1996), the dam-break front: T = t sqrt(2 g / a), Z / a. A copy of
# data/koshizuka-oka-1996-front.csv (tests/test_charts.py checks that they agree), kept
# here so that the study runs on a machine where only the repository travels.
KO_FRONT = np.array([
    [0.000, 1.000], [0.381, 1.111], [0.769, 1.252], [1.153, 1.505], [1.537, 1.892],
    [1.935, 2.241], [2.323, 2.615], [2.719, 3.003], [3.096, 3.624],
])
KO_WINDOW = (0.8, 3.0)  # the T range of issue 2's criterion


# ----------------------------------------------------------------- speed against accuracy
def pareto_front(cost, error) -> list[int]:
    """Indices of the points no other point beats in both cost and error (lower is better), in
    increasing cost. Points with a NaN or infinite cost or error are left out. Of points equal in
    both, the first is kept."""
    c, e = np.asarray(cost, dtype=float), np.asarray(error, dtype=float)
    ok = np.flatnonzero(np.isfinite(c) & np.isfinite(e))
    order = ok[np.lexsort((e[ok], c[ok]))]  # by cost, then error
    front, best = [], math.inf
    for i in order:
        if e[i] < best:
            front.append(int(i))
            best = e[i]
    return front


def fastest_within(cost, error, target: float) -> int | None:
    """Index of the cheapest point with error <= target, or None."""
    c, e = np.asarray(cost, dtype=float), np.asarray(error, dtype=float)
    ok = np.flatnonzero(np.isfinite(c) & np.isfinite(e) & (e <= target))
    return int(ok[np.argmin(c[ok])]) if len(ok) else None


def ko_front_error(t, front, a: float = 0.146, g: float = 9.81, window=KO_WINDOW) -> dict:
    """The dam-break front against Koshizuka & Oka: at each of their points with T in ``window``,
    the relative error of Z / a (front linearly interpolated between output times, as
    benchmarks/dam_break_front.py reads it). Returns {"mean_abs": mean |error| (NaN when the run
    did not reach the last point), "T": [...], "error": [...]}."""
    t, front = np.asarray(t, dtype=float), np.asarray(front, dtype=float)
    T, Z = t * math.sqrt(2 * g / a), front / a
    ref = KO_FRONT[(KO_FRONT[:, 0] >= window[0]) & (KO_FRONT[:, 0] <= window[1])]
    ok = np.isfinite(Z)
    if ok.sum() < 2 or T[ok].max() < ref[-1, 0] - 1e-9:
        return {"mean_abs": math.nan, "T": ref[:, 0].tolist(), "error": []}
    err = np.interp(ref[:, 0], T[ok], Z[ok]) / ref[:, 1] - 1.0
    return {"mean_abs": float(np.mean(np.abs(err))), "T": ref[:, 0].tolist(), "error": err.tolist()}


def hydrostatic_line_error(x, p, surface: float, x_line: float, dx: float, rho: float = 1000.0,
                           g: float = 9.81) -> float:
    """Still tank, as tests/test_still_tank.py measures it: on the vertical line |x - x_line| < 0.6 dx,
    below the top row (y < surface - dx), the largest |p - rho g (surface - y)| / (rho g (surface - y)).
    surface is the water's surface the case asked for (the fluid block's top, dx / 2 above the top
    particle row). NaN with no particle on the line."""
    x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
    line = (np.abs(x[:, 0] - x_line) < 0.6 * dx) & (x[:, 1] < surface - dx)
    if not line.any():
        return math.nan
    ref = rho * g * (surface - x[line, 1])
    return float(np.max(np.abs(p[line] - ref) / ref))


def hydrostatic_rms(x, p, surface: float, dx: float, depth: float, rho: float = 1000.0, g: float = 9.81) -> float:
    """Still tank, the whole fluid: rms of p - rho g (surface - y) over the particles below the top row
    (y < surface - dx), divided by rho g depth (surface: the water's surface the case asked for;
    depth: the water's nominal depth)."""
    x, p = np.asarray(x, dtype=float), np.asarray(p, dtype=float)
    sel = x[:, 1] < surface - dx
    if not sel.any():
        return math.nan
    dev = p[sel] - rho * g * (surface - x[sel, 1])
    return float(np.sqrt(np.mean(dev * dev)) / (rho * g * depth))


# ----------------------------------------------------------------- neighbours (cell lists)
def neighbour_pairs(x, radius: float, y=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All pairs (i, j, r_ij) with |x_i - y_j| < radius, i indexing x and j indexing y (y = x when
    None, then i != j). Cell lists of side ``radius``; points with a non-finite coordinate are left
    out."""
    x = np.asarray(x, dtype=float)
    same = y is None
    y = x if same else np.asarray(y, dtype=float)
    empty = (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    xi, yj = np.flatnonzero(np.isfinite(x).all(1)), np.flatnonzero(np.isfinite(y).all(1))
    if not len(xi) or not len(yj):
        return empty
    lo = np.minimum(x[xi].min(0), y[yj].min(0))
    cx = np.floor((x[xi] - lo) / radius).astype(np.int64)
    cy = np.floor((y[yj] - lo) / radius).astype(np.int64)
    width = int(max(cx[:, 0].max(), cy[:, 0].max())) + 3
    key_y = (cy[:, 1] + 1) * width + cy[:, 0] + 1
    order = np.argsort(key_y, kind="stable")
    keys, start, count = np.unique(key_y[order], return_index=True, return_counts=True)
    out_i, out_j = [], []
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            k = (cx[:, 1] + 1 + oy) * width + cx[:, 0] + 1 + ox
            pos = np.searchsorted(keys, k)
            pos_c = np.minimum(pos, len(keys) - 1)
            hit = keys[pos_c] == k
            n = np.where(hit, count[pos_c], 0)
            if not n.sum():
                continue
            src = np.repeat(np.arange(len(xi)), n)
            first = np.repeat(np.where(hit, start[pos_c], 0), n)
            within = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
            out_i.append(src)
            out_j.append(order[first + within])
    i, j = xi[np.concatenate(out_i)], yj[np.concatenate(out_j)]
    r = np.linalg.norm(x[i] - y[j], axis=1)
    keep = (r < radius) & ((i != j) if same else True)
    return i[keep], j[keep], r[keep]


def nearest_distance(x, radius: float) -> np.ndarray:
    """Distance [m] from each point to its nearest other point, inf where none is within radius."""
    x = np.asarray(x, dtype=float)
    i, _, r = neighbour_pairs(x, radius)
    d = np.full(len(x), np.inf)
    np.minimum.at(d, i, r)
    return d


# ----------------------------------------------------------------- stability measures
def clustering_fraction(x_fluid, dx: float, factor: float = 0.5) -> float:
    """Share of fluid particles whose nearest fluid neighbour is nearer than factor * dx (0 on the
    initial lattice, where it is dx; two particles nearer than dx/2 share one kernel's worth of
    volume twice)."""
    x = np.asarray(x_fluid, dtype=float)
    if not len(x):
        return math.nan
    return float(np.mean(nearest_distance(x, factor * dx) < factor * dx))


def void_fraction(x_fluid, dx: float, reach: float = 1.2) -> float:
    """Area of the voids inside the fluid, as a share of the fluid's area n dx^2.

    A void is a region farther than ``reach`` dx from every fluid particle that the open outside
    cannot reach: on cells of dx/2 over the fluid's bounding box widened by 2 dx, the cells farther
    than reach dx from all particles are flooded from the box's border (4-connected); those not
    flooded are voids. On a lattice a missing particle is no void (its place is dx from four
    neighbours); two by two missing ones are. Air enclosed by fluid and a lid counts as a void too."""
    x = np.asarray(x_fluid, dtype=float)
    x = x[np.isfinite(x).all(1)]
    if not len(x):
        return math.nan
    c, R = 0.5 * dx, reach * dx
    lo = x.min(0) - 2.0 * dx
    shape = tuple((np.ceil((x.max(0) + 2.0 * dx - lo) / c)).astype(int) + 1)
    covered = np.zeros(shape, dtype=bool)
    base = np.floor((x - lo) / c).astype(np.int64)
    span = int(math.ceil(R / c)) + 1
    for ox in range(-span, span + 1):
        for oy in range(-span, span + 1):
            idx = base + (ox, oy)
            centre = lo + (idx + 0.5) * c
            near = np.linalg.norm(centre - x, axis=1) <= R
            idx = idx[near]
            ok = (idx >= 0).all(1) & (idx[:, 0] < shape[0]) & (idx[:, 1] < shape[1])
            covered[idx[ok, 0], idx[ok, 1]] = True
    free = ~covered
    reached = np.zeros_like(free)
    reached[0, :], reached[-1, :], reached[:, 0], reached[:, -1] = (free[0, :], free[-1, :], free[:, 0], free[:, -1])
    while True:
        grown = reached.copy()
        grown[1:, :] |= reached[:-1, :]
        grown[:-1, :] |= reached[1:, :]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown &= free
        if (grown == reached).all():
            break
        reached = grown
    voids = free & ~reached
    return float(voids.sum() * c * c / (len(x) * dx * dx))


def pressure_jitter(x_fluid, p_fluid, dx: float, radius: float = 2.0) -> float:
    """Particle-to-particle pressure noise [Pa]: for each fluid particle i, the least-squares plane
    p ~ a + b . (x_j - x_i) through its fluid neighbours j within radius dx (i itself left out) is
    evaluated at x_i; the measure is the rms of p_i - a over the particles with at least 6
    neighbours and a well-posed fit. Zero for any linear pressure field (hydrostatics), on any
    particle arrangement; about the rms of independent per-particle noise."""
    x, p = np.asarray(x_fluid, dtype=float), np.asarray(p_fluid, dtype=float)
    good = np.isfinite(x).all(1) & np.isfinite(p)
    x, p = x[good], p[good]
    n = len(x)
    if n < 7:
        return math.nan
    i, j, _ = neighbour_pairs(x, radius * dx)
    d = (x[j] - x[i]) / dx  # scaled, for conditioning
    cols = [np.ones(len(i)), d[:, 0], d[:, 1]]
    A = np.zeros((n, 3, 3))
    b = np.zeros((n, 3))
    for r in range(3):
        b[:, r] = np.bincount(i, cols[r] * p[j], minlength=n)
        for s in range(r, 3):
            A[:, r, s] = A[:, s, r] = np.bincount(i, cols[r] * cols[s], minlength=n)
    count = A[:, 0, 0]
    det = np.linalg.det(A)
    ok = (count >= 6) & (det > 1e-3 * count**3)
    if not ok.any():
        return math.nan
    a = np.linalg.solve(A[ok], b[ok][:, :, None])[:, 0, 0]
    res = p[ok] - a
    return float(np.sqrt(np.mean(res * res)))


def outside_count(x_fluid, length: float, height: float, closed: bool, offset: float = 0.0) -> int:
    """Fluid particles beyond a wall line of the tank [0, L] x [0, H] (the lid only when closed), in the
    tank's frame (x - offset, offset the tank's displacement). The backstop keeps fluid dx/2 inside,
    so a particle here went through a wall. Non-finite positions count as outside."""
    x = np.asarray(x_fluid, dtype=float)
    q = x[:, 0] - offset
    out = ~np.isfinite(x).all(1) | (q < 0) | (q > length) | (x[:, 1] < 0)
    if closed:
        out |= x[:, 1] > height
    return int(out.sum())

"""Colours of the viewer, shared by the device kernel (warpsph/kernels/colors.py) and the host
(playback, colour bar): a 256-entry colour map for scalar fields and a palette for categories.

No Warp here: playback and the colour bar run on the host. ``colors_host`` is the reference the
kernel is tested against (same rounding, same clamping).
"""

from __future__ import annotations

import numpy as np

# viridis at 17 evenly spaced stops (matplotlib's values), linear in between
_STOPS = ["#440154", "#48186a", "#472d7b", "#424086", "#3b528b", "#33638d", "#2c728e", "#26828e", "#21918c",
          "#1fa088", "#28ae80", "#3fbc73", "#5ec962", "#84d44b", "#addc30", "#d8e219", "#fde725"]
LUT_SIZE = 256

# what the particles are coloured by (the kernel's `field` argument)
PRESSURE, SPEED, FREE_SURFACE, KIND = 0, 1, 2, 3
FIELDS = {"pressure": PRESSURE, "speed": SPEED, "free surface": FREE_SURFACE, "kind": KIND}
UNITS = {PRESSURE: "Pa", SPEED: "m/s", FREE_SURFACE: "", KIND: ""}
SCALAR_FIELDS = (PRESSURE, SPEED)

# palette rows (uint8 RGB): categories, walls and non-finite values
INTERIOR, SURFACE, FLUID, WALL, DUMMY, NONFINITE = range(6)
PALETTE = np.array([
    [49, 104, 142],   # interior fluid (free-surface view)
    [253, 174, 97],   # free-surface particle
    [66, 146, 198],   # fluid (kind view)
    [90, 90, 90],     # wall particle
    [160, 160, 160],  # dummy particle
    [255, 0, 255],    # NaN or inf in the field
], dtype=np.uint8)
PALETTE_LABELS = {INTERIOR: "interior", SURFACE: "free surface", FLUID: "fluid", WALL: "wall", DUMMY: "dummy"}


def _lut() -> np.ndarray:
    stops = np.array([[int(s[k:k + 2], 16) for k in (1, 3, 5)] for s in _STOPS], dtype=np.float64)
    u = np.linspace(0.0, 1.0, LUT_SIZE)
    us = np.linspace(0.0, 1.0, len(stops))
    return np.stack([np.interp(u, us, stops[:, c]) for c in range(3)], axis=1).round().astype(np.uint8)


LUT = _lut()  # (256, 3) uint8


def lut_index(values, lo: float, hi: float) -> np.ndarray:
    """Colour-map row of each value: round(255 (v - lo) / (hi - lo)), clamped to [0, 255];
    the middle row (128) when hi <= lo. The kernel computes the same in float32."""
    v = np.asarray(values, dtype=np.float32)
    lo32, hi32 = np.float32(lo), np.float32(hi)
    span = hi32 - lo32
    if not span > 0:
        return np.full(v.shape, LUT_SIZE // 2, dtype=np.int64)
    with np.errstate(invalid="ignore"):
        t = np.clip((v - lo32) / span, np.float32(0.0), np.float32(1.0))
        return np.floor(t * np.float32(LUT_SIZE - 1) + np.float32(0.5)).astype(np.int64)


def colors_host(field: int, p, speed, kind, free_surface, lo: float, hi: float) -> np.ndarray:
    """RGB uint8 (n, 3) of particles on the host, as the device kernel colours them.

    p [Pa] (n,), speed [m/s] (n,), kind (n,) 0 fluid / 1 wall / 2 dummy, free_surface (n,) nonzero at
    the free surface; lo, hi: the colour range of a scalar field (pressure or speed).
    """
    kind = np.asarray(kind)
    n = kind.shape[0]
    out = np.empty((n, 3), dtype=np.uint8)
    fluid = kind == 0
    out[kind == 1] = PALETTE[WALL]
    out[kind == 2] = PALETTE[DUMMY]
    if field == KIND:
        out[fluid] = PALETTE[FLUID]
    elif field == FREE_SURFACE:
        fs = np.asarray(free_surface) != 0
        out[fluid & fs] = PALETTE[SURFACE]
        out[fluid & ~fs] = PALETTE[INTERIOR]
    else:
        value = np.asarray(p if field == PRESSURE else speed, dtype=np.float32)[fluid]
        rgb = LUT[lut_index(value, lo, hi)]
        rgb[~np.isfinite(value)] = PALETTE[NONFINITE]
        out[fluid] = rgb
    return out


RANGE_SIGMAS = 2.5  # as warpsph.kernels.colors.RANGE_SIGMAS (the live frames' range)


def auto_range(values) -> tuple[float, float]:
    """The colour range of the finite values: their mean -+ 2.5 standard deviations, within their min
    and max (a hydrostatic column's whole range; one spike at a wall does not turn the rest of the
    fluid one colour); (0, 0) when there are none."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if not v.size:
        return (0.0, 0.0)
    mean, sd = v.mean(), v.std()
    return (float(max(v.min(), mean - RANGE_SIGMAS * sd)), float(min(v.max(), mean + RANGE_SIGMAS * sd)))


def colorbar_css(n_stops: int = 9) -> str:
    """A CSS linear-gradient (left to right) of the colour map."""
    rows = LUT[np.linspace(0, LUT_SIZE - 1, n_stops).round().astype(int)]
    return "linear-gradient(to right, " + ", ".join("#%02x%02x%02x" % tuple(r) for r in rows) + ")"

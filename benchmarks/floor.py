"""The floor of a step: bytes its kernels must move, the card's copy bandwidth and arithmetic rate.

Bytes are counted from the launches themselves (``count_launches`` wraps ``wp.launch`` and
``wp.copy`` while the solver runs): every array a kernel takes (of its struct arguments, the
array fields its source reads: ``fields_read``) is touched once per launched row,
inputs read and outputs written, element size times ``min(len, dim)``; the neighbour-slot arrays
(lists and PPE weights, n * max_neighbors long) once per listed neighbour of the launched rows.
Gathers (``x[j]`` of a neighbour) are taken as served from cache, so this is a floor of the present
data layout, not of any layout. A hash-grid build adds ``GRID_BUILD_BYTES`` a particle (points read,
keys and indices written, one sort pass, cell bounds: an assumption, Warp's sort makes several).

Flops are counted by hand for the CG iteration (``PPE_ITERATION_FLOPS``); the step's pair loops do
a few tens of flops a pair, so at a few hundred bytes a particle the step is bound by bandwidth on
any card whose flop rate over its bandwidth exceeds about 1 flop/byte (``measure_flops`` checks).
"""

from __future__ import annotations

import ast
import inspect
import textwrap
import time
from contextlib import contextmanager

import numpy as np
import warp as wp

wp.set_module_options({"enable_backward": False})

GRID_BUILD_BYTES = 40.0  # [B/particle] assumed for one wp.HashGrid.build (see the module docstring)


def ppe_iteration_flops(neighbors: float) -> float:
    """Flops a row of one CG iteration does (krylov.cg_matvec_dot, cg_update_xr, cg_update_d) with
    ``neighbors`` unknown couplings: 2 a coupling and 4 (A d and d.Ad), 10 (x, r, z and two dots),
    3 (d)."""
    return 2.0 * neighbors + 17.0


@wp.kernel
def _fma_loop(out: wp.array(dtype=float), n: int):
    i = wp.tid()
    a = float(i) * 1.0e-7
    b = a + 0.5
    c = a + 0.25
    d = a + 0.125
    for _ in range(n):  # 4 independent chains of 2-flop multiply-adds
        a = a * 0.999 + 0.001
        b = b * 0.999 + 0.001
        c = c * 0.999 + 0.001
        d = d * 0.999 + 0.001
    out[i] = a + b + c + d


def _timed(device, fn, reps: int) -> float:
    fn()
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) / reps


def measure_bandwidth(device, nbytes: int | None = None) -> float:
    """Device-to-device copy bandwidth [B/s], bytes read plus bytes written (1 GiB on CUDA)."""
    nbytes = nbytes or (1 << 30 if device.is_cuda else 1 << 26)
    n = nbytes // 4
    a = wp.full(n, 1.0, dtype=float, device=device)
    b = wp.zeros(n, dtype=float, device=device)
    t = _timed(device, lambda: wp.copy(b, a), 10 if device.is_cuda else 3)
    return 2.0 * nbytes / t


def measure_flops(device) -> float:
    """fp32 rate [flop/s] of a kernel of independent multiply-adds (what Warp code reaches)."""
    threads, loop = (1 << 22, 4096) if device.is_cuda else (1 << 12, 512)
    out = wp.zeros(threads, dtype=float, device=device)
    t = _timed(device, lambda: wp.launch(_fma_loop, dim=threads, inputs=[out, loop], device=device), 3)
    return threads * loop * 8.0 / t


class LaunchCounter:
    """Bytes the launches made while active move (see the module docstring)."""

    def __init__(self, slot_arrays, slot_counts: dict[int, float], n_particles: int):
        self.slot_ids = {id(a) for a in slot_arrays}
        self.slot_counts = slot_counts  # launch dim -> mean neighbours listed per launched row
        self.n = n_particles
        self.bytes = 0.0
        self.launches = 0
        self.by_kernel: dict[str, float] = {}

    def _array_bytes(self, arr, dim: int) -> float:
        size = wp.types.type_size_in_bytes(arr.dtype)
        if id(arr) in self.slot_ids:
            mean = self.slot_counts.get(dim, self.slot_counts.get("all", 0.0))
            return dim * mean * size
        return min(arr.shape[0], dim) * size

    def launch(self, kernel, dim, inputs=(), outputs=()):
        dim = int(np.prod(dim)) if not isinstance(dim, int) else dim
        b = sum(self._array_bytes(a, dim) for a in launch_arrays(kernel, (*inputs, *outputs)))
        self.bytes += b
        self.launches += 1
        key = getattr(kernel, "key", str(kernel))
        self.by_kernel[key] = self.by_kernel.get(key, 0.0) + b

    def copy(self, dest, src, count=0):
        n = count or src.size
        self.bytes += 2.0 * n * wp.types.type_size_in_bytes(src.dtype)

    def grid_build(self, n):
        self.bytes += GRID_BUILD_BYTES * n


def fields_read(func, param: str, _cache={}) -> frozenset:
    """The fields of struct parameter ``param`` that Python function ``func`` (a kernel's or a
    wp.func's) reads: ``param.field`` in its source, and those of the wp.funcs it passes ``param``
    to, by their own parameter names."""
    key = (func, param)
    if key not in _cache:
        _cache[key] = frozenset()  # a recursion's guard
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
        found = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == param:
                found.add(node.attr)
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                callee = getattr(func.__globals__.get(node.func.id), "func", None)
                if callee is None:
                    continue
                names = list(inspect.signature(callee).parameters)
                for k, a in enumerate(node.args):
                    if isinstance(a, ast.Name) and a.id == param and k < len(names):
                        found |= fields_read(callee, names[k])
        _cache[key] = frozenset(found)
    return _cache[key]


def launch_arrays(kernel, args) -> list:
    """The arrays a launch touches: its array arguments, and of its struct arguments (the kernels'
    bundles, kernels/common.py) the array fields the kernel reads (``fields_read``), each of those
    once and none the launch also names."""
    out = [a for a in args if isinstance(a, wp.array)]
    seen = {id(a) for a in out}
    func = getattr(kernel, "func", None)
    names = list(inspect.signature(func).parameters) if func is not None else []
    for k, a in enumerate(args):
        if isinstance(a, wp.array) or not wp.types.is_struct(a):
            continue
        fields = fields_read(func, names[k]) if k < len(names) else a._cls.vars
        for name in a._cls.vars:
            f = getattr(a, name)
            if name in fields and isinstance(f, wp.array) and id(f) not in seen:
                seen.add(id(f))
                out.append(f)
    return out


@contextmanager
def count_launches(counter: LaunchCounter, grids=()):
    """Within the block, wp.launch, wp.copy and the grids' build also tell counter what they move."""
    launch, copy = wp.launch, wp.copy
    builds = [(g, g.build) for g in grids]

    def counted_launch(kernel, dim, inputs=(), outputs=(), **kw):
        counter.launch(kernel, dim, inputs, outputs)
        return launch(kernel, dim, inputs=inputs, outputs=outputs, **kw)

    def counted_copy(dest, src, dest_offset=0, src_offset=0, count=0, **kw):
        counter.copy(dest, src, count)
        return copy(dest, src, dest_offset, src_offset, count, **kw)

    def counted_build(g, build):
        def wrapped(points, radius, *a, **kw):
            counter.grid_build(points.shape[0])
            return build(points, radius, *a, **kw)
        return wrapped

    wp.launch, wp.copy = counted_launch, counted_copy
    for g, build in builds:
        g.build = counted_build(g, build)
    try:
        yield counter
    finally:
        wp.launch, wp.copy = launch, copy
        for g, _ in builds:
            del g.build

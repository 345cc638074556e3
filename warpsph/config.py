"""Case files: typed TOML schema, ``--set`` overrides, validation with key-naming errors.

A case is a TOML file (SI units throughout) validated into the msgspec Structs below.
Every problem -- missing file, TOML syntax, unknown key, wrong type, out-of-range
value, inconsistent geometry -- is raised as a one-line :class:`CaseError` naming the
file, the dotted key (``solver.pressure``, ``fluid[1].min``) and the offending value.
This module must not import Warp.
"""
from __future__ import annotations

import functools
import json
import math
import os
import re
import sys
import types
import typing
from typing import Annotated, Any, Literal, Union

import msgspec
import numpy as np
from msgspec import Meta, field

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "CaseError", "Case", "Time", "Particles", "Tank", "FluidBlock", "FluidProperties",
    "Solver", "PressureProbe", "WaveGauge", "FrontProbe", "ForceProbe", "Probe", "Output", "Guards",
    "InitialSurface", "probe_columns", "fluid_top",
    "load_case", "case_from_dict", "case_to_dict", "dump_toml",
    "effective_max_speed", "effective_snapshot_interval", "support_radius",
]

Pos = Annotated[float, Meta(gt=0)]
Vec2 = tuple[float, float]


class CaseError(Exception):
    """Invalid case input; ``str(err)`` is one line: ``file: key = value: problem``."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(" ".join(str(message).splitlines()))
        self.key = key


class _Table(msgspec.Struct, forbid_unknown_fields=True):
    """Base of all case tables: unknown keys are errors."""


class Time(_Table):
    """[time]: simulated duration, output cadence and time-step limits."""
    end: Annotated[Pos, Meta(description="simulated end time [s]")]
    output_interval: Annotated[Pos, Meta(description="probe rows and snapshots every this [s]")]
    cfl: Annotated[float, Meta(gt=0, le=1, description="Courant number: dt <= cfl dx / max speed")] = 0.2
    dt_max: Annotated[Pos, Meta(description="upper bound on dt [s]")] = 1e-3
    viscous_number: Annotated[float, Meta(gt=0, le=0.5, description="dt <= viscous_number dx^2 / (nu + nu_t)")] = 0.125
    force_number: Annotated[float, Meta(gt=0, le=1, description="dt <= force_number sqrt(dx / g)")] = 0.25


class Particles(_Table):
    """[particles]: initial lattice spacing and kernel/neighbour settings."""
    spacing: Annotated[Pos, Meta(description="particle spacing dx [m]")]
    support_ratio: Annotated[float, Meta(ge=1.5, le=4.0, description="kernel support radius / dx (about 21 neighbours)")] = 2.6
    max_neighbors: Annotated[int, Meta(ge=16, le=256, description="neighbour-list slots; more is a \"particle clustering\" stop")] = 64
    neighbor_layout: Annotated[Literal["auto", "particle", "slot"], Meta(description="memory order of the lists: `\"slot\"` (slot k of all particles together: coalesced on a GPU), `\"particle\"` (each particle's list together: one CPU core walks it); auto picks slot on CUDA. Same results either way")] = "auto"


class Tank(_Table):
    """[tank]: rectangular tank, origin at the bottom-left inner corner."""
    length: Annotated[Pos, Meta(description="inner length (x) [m], origin at the bottom-left inner corner")]
    height: Annotated[Pos, Meta(description="inner height (y) [m]")]
    closed: Annotated[bool, Meta(description="a lid at y = height (wall and dummy rows like the others)")] = False


class FluidBlock(_Table):
    """[[fluid]]: an axis-aligned block of water, corners in the tank frame."""
    min: Annotated[Vec2, Meta(description="lower-left corner (x, y) of a block of water [m] (lattice cells whose centres lie inside)")]
    max: Annotated[Vec2, Meta(description="upper-right corner (x, y) [m]")]


class FluidProperties(_Table):
    """[fluid_properties]: physical properties of the liquid and gravity."""
    density: Annotated[Pos, Meta(description="rest density [kg/m^3]")] = 1000.0
    viscosity: Annotated[float, Meta(ge=0, description="kinematic viscosity [m^2/s]")] = 1.0e-6
    gravity: Annotated[Vec2, Meta(description="body acceleration [m/s^2] (may be 0)")] = (0.0, -9.81)


class Solver(_Table):
    """[solver]: pressure Poisson solver, turbulence, shifting and free-surface settings."""
    pressure: Annotated[Literal["jacobi", "cg"], Meta(description="`\"cg\"` (preconditioned CG, symmetric Laplacian) or `\"jacobi\"` (the paper's Laplacian)")] = "cg"
    tolerance: Annotated[float, Meta(gt=0, lt=1, description="relative residual |b - Ap| / |b| of each solve")] = 1e-4
    max_iterations: Annotated[int, Meta(ge=1, description="per solve")] = 500
    jacobi_omega: Annotated[float, Meta(gt=0, le=1, description="Jacobi damping")] = 1.0
    preconditioner: Annotated[Literal["auto", "jacobi", "multigrid"], Meta(description="of CG: `\"multigrid\"` (a V-cycle of aggregation multigrid on a background grid: about 10 iterations a step at any size, each dearer), `\"jacobi\"` (the diagonal: iterations grow with resolution) or `\"auto\"`: multigrid from 10,000 fluid particles on the CPU and from 120,000 on CUDA, the diagonal below (the crossovers measured: CPU; NVIDIA H100)")] = "auto"
    turbulence: Annotated[Literal["laminar", "sps"], Meta(description="or `\"sps\"` (Smagorinsky eddy viscosity, `smagorinsky_constant` 0.2)")] = "laminar"
    smagorinsky_constant: Annotated[Pos, Meta(description="C_s of the SPS eddy viscosity, nu_t = (C_s dx)^2 |S|")] = 0.2
    shifting: Annotated[float, Meta(ge=0, le=1.0, description="the shift's coefficient: A of `shifting_model = \"fickian\"` (dr = -A h^2 sum V grad W_ij a step), A of `\"velocity\"` (dr = -A h |u| dt sum V grad W_ij, Skillen et al. 2013) or eps of `\"paper\"` (0 to 0.1); 0 switches shifting off")] = 0.03
    shifting_model: Annotated[Literal["paper", "fickian", "velocity"], Meta(description="`\"fickian\"`, `\"velocity\"` or `\"paper\"` (above)")] = "fickian"
    kernel_correction: Annotated[bool, Meta(description="Bonet-Lok corrected gradients")] = True
    free_surface_threshold: Annotated[float, Meta(gt=0, lt=2, description="free surface where div r is below this")] = 1.6
    surface_pressure: Annotated[Literal["depth", "zero"], Meta(description="free-surface particles take rho |g - a| dx/2, so p = 0 on the water's surface half a spacing above them; `\"zero\"`: p = 0 on the particles (the whole pressure field dx/2 low) (`docs/free_surface.md`)")] = "depth"
    max_shift: Annotated[float, Meta(ge=0, le=1, description="largest shift a step, in spacings")] = 0.2
    clamp_pressure: Annotated[bool, Meta(description="p = max(p, 0) on the fluid after each solve: the liquid takes no tension (no cavitation model)")] = True
    wall_iterations: Annotated[int, Meta(ge=1, le=20, description="solves a step, each followed by the walls' Neumann update")] = 3
    wall_iteration_tolerance: Annotated[float, Meta(ge=0, lt=1, description="tolerance of the solves before a step's last (0: `tolerance`); 1e-3 saved 32 % of the diagonal-preconditioned iterations on the sloshing case")] = 0.0
    divergence_relaxation: Annotated[float, Meta(gt=0, le=1, description="share of the divergence V^n still has that a step removes (1: the paper; lower is quieter but not incompressible, docs/sloshing.md)")] = 1.0
    density_relaxation_time: Annotated[float, Meta(ge=0, description="[s] the density-invariant term of the pressure equation's source (Asai et al. 2012's mixed form): where particles have spread or crowded, the source restores each particle's kernel sum in the layout the run starts from (a full lattice's, or a stretched wave's) over this time; 0 = off. 0.05 s holds the fluid's area to 0.1-0.2 % and all but removes the wall backstop's contacts in the dam break (`docs/time_step.md`)")] = 0.0
    collision_distance: Annotated[float, Meta(ge=0, lt=1, description="fluid pairs that would end a step nearer than this (in spacings) while closing lose their closing speed (0 = off)")] = 0.5
    collision_restitution: Annotated[float, Meta(ge=0, le=1, description="share of the closing speed such a pair keeps, reversed")] = 0.2


class _Probe(_Table, tag_field="kind"):
    """Base of [[probes]]; ``name`` becomes a CSV column."""
    name: Annotated[str, Meta(description="the probe's CSV column (a force probe's: `<name>_fx`, `<name>_fy`)")]


class PressureProbe(_Probe, tag="pressure"):
    """[[probes]] kind="pressure": gauge pressure [Pa] at a point of the tank (NaN with no fluid near)."""
    position: Annotated[Vec2, Meta(description="point of the tank [m] (tank frame)")]


class WaveGauge(_Probe, tag="wave_gauge"):
    """[[probes]] kind="wave_gauge": free-surface height [m] on the vertical line at x: the highest point
    where the fluid's kernel sum crosses 1/2 (spray is not read; NaN where dry)."""
    x: Annotated[float, Meta(description="station [m] (tank frame)")]


class FrontProbe(_Probe, tag="front"):
    """[[probes]] kind="front": the leading edge of the fluid [m] (its largest x, plus dx/2: the dam break)."""
    direction: Annotated[Literal["+x", "-x"], Meta(description="`\"+x\"` or `\"-x\"`: the way the front travels")] = "+x"


class ForceProbe(_Probe, tag="force"):
    """[[probes]] kind="force": the fluid's pressure force on a wall group [N/m, per unit depth], two
    columns ``<name>_fx``, ``<name>_fy``: the sum over the group's submerged wall particles of -p a, a the
    particle's wetted lattice faces (dx n on a flat wall, n into the fluid): the wall pushed out of the
    fluid is positive along the axes; each face's pressure is read half a spacing from its wall particle
    (still water: right wall +rho g H^2/2, bottom -rho g H L; tests/test_force_probes.py)."""
    group: Annotated[str, Meta(description="`\"tank\"`, `\"tank:left\"`, `\"tank:right\"`, `\"tank:bottom\"`, `\"tank:lid\"` or `\"baffle:K\"` (K the index in `[[baffles]]`, from 0)")] = "tank"


Probe = Union[PressureProbe, WaveGauge, FrontProbe, ForceProbe]
FORCE_GROUP_RE = re.compile(r"tank(?::(left|right|bottom|lid))?|baffle:(\d+)")


def probe_columns(probe) -> list[str]:
    """The CSV columns of a probe: its name, or ``<name>_fx``, ``<name>_fy`` for a force probe."""
    return [probe.name + "_fx", probe.name + "_fy"] if isinstance(probe, ForceProbe) else [probe.name]


class _Baffle(_Table, tag_field="kind", kw_only=True):
    """Base of [[baffles]]: rigid, moving with the tank, built of wall and dummy particles."""
    thickness: Annotated[float, Meta(ge=0, description="[m], rounded to whole particle spacings with its faces on the lattice; 0 = a plate of no thickness. One thinner than 2 ceil(support_ratio - 1) spacings (4 at the default 2.6) is a thin plate: the fluid on each side sees only that side's own wall and dummy particles (docs/walls.md)")] = 0.0

    def _t(self, case) -> float:
        return self.thickness


class VerticalBaffle(_Baffle, tag="vertical"):
    """[[baffles]] kind="vertical": standing on the bottom, centred at x."""
    x: Annotated[float, Meta(description="centre line [m]")]
    height: Annotated[float, Meta(gt=0, description="D [m], from the bottom")]

    def rectangle(self, case):
        dx = case.particles.spacing  # whole spacings, faces on the lattice: an odd count moves the centre dx/2
        m = round(self._t(case) / dx)
        x0 = math.floor(self.x / dx - m / 2 + 0.5) * dx
        return (x0, 0.0 - 1e-12, x0 + m * dx, self.height)


class HorizontalBaffle(_Baffle, tag="horizontal"):
    """[[baffles]] kind="horizontal": from the left or right wall, its lower face at height y."""
    side: Annotated[Literal["left", "right"], Meta(description="`\"left\"` or `\"right\"`: the wall it stands out from")]
    y: Annotated[float, Meta(ge=0, description="h_b [m], its lower face")]
    length: Annotated[float, Meta(gt=0, description="D [m]")]

    def rectangle(self, case):
        t, L = self._t(case), case.tank.length
        if self.side == "left":
            return (0.0 - 1e-12, self.y, self.length, self.y + t)
        return (L - self.length, self.y, L + 1e-12, self.y + t)


class PlateBaffle(_Baffle, tag="plate"):
    """[[baffles]] kind="plate": any rectangle [min, max]. Baffles are wall and dummy particles moving with
    the tank; no fluid is seeded inside; one that does not fit the tank is an error."""
    min: Annotated[Vec2, Meta(description="lower-left corner [m]")]
    max: Annotated[Vec2, Meta(description="upper-right corner [m]")]

    def rectangle(self, case):
        return (self.min[0], self.min[1], self.max[0], self.max[1])


Baffle = Union[VerticalBaffle, HorizontalBaffle, PlateBaffle]


class Output(_Table):
    """[output]: particle snapshot files."""
    snapshots: Annotated[bool, Meta(description="VTU/PVD particle snapshots; `warpsph check` says how many and about how large")] = True
    snapshot_interval: Annotated[float, Meta(ge=0, description="[s] between snapshots; 0 = about 100 a run, a whole number of output intervals")] = 0.0
    walls: Annotated[bool, Meta(description="the wall and dummy particles in the snapshots too")] = True


class Guards(_Table):
    """[guards]: conditions that stop a diverging run."""
    max_speed: Annotated[float, Meta(ge=0, description="stop above this speed [m/s]; 0 = 10 sqrt(2 g H_tank)")] = 0.0
    max_outside_fraction: Annotated[float, Meta(ge=0, description="fraction of fluid allowed outside the tank")] = 0.0
    max_unconverged_steps: Annotated[int, Meta(ge=1, description="stop after this many steps in a row whose pressure solve did not converge")] = 20
    max_collapsed_fraction: Annotated[float, Meta(ge=0, le=1, description="stop when more than this share of the fluid has a neighbour nearer than dx/4 (clustering)")] = 0.02


class Motion(_Table):
    """[motion]: forced horizontal motion of the tank, x_tank(t).

    kind "none"; "sine": x = r(t) A sin(2 pi t / T + phase), with r(t) a smooth (C2) start over ``ramp``
    seconds (0 = an impulsive start: the tank jumps to A omega cos(phase) at t = 0); "table": x(t) read
    from a CSV file of t [s], x [m] (path relative to the case file), linearly interpolated.
    frame "inertial": walls move and their acceleration enters the Neumann condition; "tank": walls
    stay, the fluid feels the body force -x''(t) instead (the same physics, in the tank's frame).
    """
    kind: Annotated[Literal["none", "sine", "table"], Meta(description="`\"none\"` (a tank at rest), `\"sine\"` or `\"table\"`. The case is built where the motion puts the tank at t = 0: with x(0) != 0 (a phase, a table that starts away from 0) the fluid, walls and baffles all start displaced by x(0), the fluid at rest")] = "none"
    amplitude: Annotated[float, Meta(ge=0, description="sine: A [m], x = r(t) A sin(2 pi t / T + phase)")] = 0.0
    period: Annotated[float, Meta(gt=0, description="sine: T [s]")] = 1.0
    phase: Annotated[float, Meta(description="sine: phase [rad]")] = 0.0
    ramp: Annotated[float, Meta(ge=0, description="sine: r(t), a C2 smooth start over this time [s]; 0 = impulsive (the tank jumps to A omega cos(phase) at t = 0)")] = 0.0
    table: Annotated[str, Meta(description="table: CSV of t [s], x [m], relative to the case file, linearly interpolated")] = ""
    frame: Annotated[Literal["inertial", "tank"], Meta(description="walls move and their acceleration enters the Neumann condition; `\"tank\"`: walls stay, the fluid feels -x''(t) (tested to agree)")] = "inertial"


class InitialSurface(_Table):
    """[initial_surface]: start from a standing wave, still water under y = h + a cos(n pi x / L).

    h is the top of the highest fluid block (see :func:`fluid_top`), L the tank length; amplitude 0
    (the default) is the flat surface of the blocks. seeding "stretched": the fluid's columns that
    reach h are stretched so that their top follows the curve (smooth, any amplitude); "lattice":
    the lattice cells under the curve are seeded (a staircase, the amplitude rounded to whole
    spacings; measured to blow up, docs/linear_sloshing.md).
    """
    mode: Annotated[int, Meta(ge=1, description="n of the standing wave the run starts from, at rest: free surface h + a cos(n pi x / L), h the top of the highest fluid block, L the tank length")] = 1
    amplitude: Annotated[float, Meta(description="a [m] (0 = flat; < 0: a trough at x = 0); the trough stays a spacing above the bottom, the crest inside the tank and below any baffle")] = 0.0
    seeding: Annotated[Literal["stretched", "lattice"], Meta(description="the fluid columns reaching h are stretched to the curve (smooth, any amplitude); `\"lattice\"`: the lattice cells under the curve (a staircase, a rounded to whole spacings; its steps blow the solver up: docs/linear_sloshing.md)")] = "stretched"


class Case(_Table, kw_only=True):
    """A whole case file."""
    name: Annotated[str, Meta(description="short case name (a label)")] = ""
    description: Annotated[str, Meta(description="free text (a label)")] = ""
    time: Time
    particles: Particles
    tank: Tank
    fluid: Annotated[list[FluidBlock], Meta(min_length=1)]
    fluid_properties: FluidProperties = field(default_factory=FluidProperties)
    solver: Solver = field(default_factory=Solver)
    probes: list[Probe] = field(default_factory=list)
    output: Output = field(default_factory=Output)
    guards: Guards = field(default_factory=Guards)
    motion: Motion = field(default_factory=Motion)
    baffles: list[Baffle] = field(default_factory=list)
    initial_surface: InitialSurface = field(default_factory=InitialSurface)


_RESERVED: set[str] = set()  # top-level tables kept for a later version
_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_MISSING = object()


# ----------------------------------------------------------------- formatting helpers
def _fmt(v: Any, limit: int = 80) -> str:
    """A value as a one-line TOML literal (also used in error messages)."""
    if isinstance(v, bool):
        s = "true" if v else "false"
    elif isinstance(v, int):
        s = str(v)
    elif isinstance(v, float):
        s = "nan" if math.isnan(v) else repr(v)
    elif isinstance(v, str):
        s = json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    elif isinstance(v, (list, tuple)):
        s = "[" + ", ".join(_fmt(x, 0) for x in v) + "]"
    elif isinstance(v, dict):
        s = "{ " + ", ".join(f"{_key(k)} = {_fmt(x, 0)}" for k, x in v.items()) + " }"
    else:
        raise TypeError(f"cannot write {type(v).__name__} to TOML")
    return s if not limit or len(s) <= limit else s[: limit - 3] + "..."


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _fmt(k, 0)


def _dotted(tokens) -> str:
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def _fail(source: str, tokens, value: Any, problem: str):
    key = _dotted(tokens)
    shown = "" if value is _MISSING else f" = {_fmt(value)}"
    raise CaseError(f"{source}: {key}{shown}: {problem}", key=key)


# ----------------------------------------------------------------- schema navigation
def _type_at(tokens):
    """Schema type at a key path, or (None, i) where token i is not in the schema."""
    tp: Any = Case
    for i, tok in enumerate(tokens):
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if origin in (Union, types.UnionType):  # tagged probe union
            if tok == "kind":
                tp = Literal[tuple(a.__struct_config__.tag for a in args)]
                continue
            hits = [a for a in args if tok in _fields(a)]
            if not hits:
                return None, i
            tp = _fields(hits[0])[tok]
        elif isinstance(tp, type) and issubclass(tp, msgspec.Struct):
            if tok not in _fields(tp):
                return None, i
            tp = _fields(tp)[tok]
        elif origin is list and isinstance(tok, int):
            tp = args[0]
        elif origin is tuple and isinstance(tok, int) and tok < len(args):
            tp = args[tok]
        else:
            return None, i
    return tp, len(tokens)


@functools.cache
def _fields(cls) -> dict:
    """Field name -> annotation (Annotated stripped) of a Struct class."""
    return typing.get_type_hints(cls)


def _allowed(tokens, node: Any = None) -> str:
    """Keys allowed in the table at ``tokens`` (for a probe, those of its ``kind``)."""
    tp, _ = _type_at(tokens)
    args = typing.get_args(tp) if typing.get_origin(tp) in (Union, types.UnionType) else (tp,)
    kind = node.get("kind") if isinstance(node, dict) else None
    structs = [a for a in args if isinstance(a, type) and issubclass(a, msgspec.Struct)]
    structs = [a for a in structs if a.__struct_config__.tag == kind] or structs
    return ", ".join(dict.fromkeys(n for a in structs for n in _fields(a)))


def _lookup(data: Any, tokens):
    for t in tokens:
        try:
            data = data[t]
        except (KeyError, IndexError, TypeError):
            return _MISSING
    return data


# ----------------------------------------------------------------- validation
_AT_RE = re.compile(r"^(.*?)(?: - at `\$(.*)`)?$")


def _parse_path(p: str) -> list:
    return [int(i) if i else k for k, i in re.findall(r"\.([^.\[]+)|\[(\d+)\]", p)]


def _rewrite(err: msgspec.ValidationError, data: dict, source: str):
    msg, path = _AT_RE.match(str(err)).groups()
    tokens = _parse_path(path or "")
    if m := re.match(r"Object contains unknown field `(.*)`", msg):
        where, allowed = _dotted(tokens) or "the top level", _allowed(tokens, _lookup(data, tokens))
        hint = (" (reserved for a later version, not supported yet)" if not tokens and
                m[1] in _RESERVED else f" (allowed in {where}: {allowed})")
        _fail(source, tokens + [m[1]], _lookup(data, tokens + [m[1]]), "unknown key" + hint)
    if m := re.match(r"Object missing required field `(.*)`", msg):
        _fail(source, tokens + [m[1]], _MISSING, "missing required key")
    value = _lookup(data, tokens)
    if msg.startswith(("Invalid enum value", "Invalid value")):
        choices = typing.get_args(_type_at(tokens)[0])
        _fail(source, tokens, value, "expected one of " + ", ".join(map(_fmt, choices)))
    msg = msg.replace("`object`", "table").replace("`", "")
    _fail(source, tokens, value, msg[:1].lower() + msg[1:])


def case_from_dict(d: dict, source: str = "<dict>") -> Case:
    """Validate a plain dict (as parsed from TOML) into a :class:`Case`."""
    if not isinstance(d, dict):
        raise CaseError(f"{source}: expected a table at the top level, got {type(d).__name__}")
    try:
        case = msgspec.convert(d, Case)
    except msgspec.ValidationError as e:
        _rewrite(e, d, source)
    _check(case, source)
    return case


def _check_finite(v: Any, tokens: list, source: str):
    if isinstance(v, float) and not math.isfinite(v):
        _fail(source, tokens, v, "must be finite")
    if isinstance(v, (dict, list, tuple)):
        for k, x in v.items() if isinstance(v, dict) else enumerate(v):
            _check_finite(x, tokens + [k], source)


MAX_PARTICLES = 1e8  # about 80 GiB at ~830 bytes a particle: the largest card we run on


def _check(c: Case, src: str):
    """Semantic (cross-field) checks, after the type/range checks of msgspec."""
    _check_finite(case_to_dict(c), [], src)
    L, H, dx = c.tank.length, c.tank.height, c.particles.spacing
    tol = 1e-9 * max(L, H)
    if c.time.output_interval > c.time.end:
        _fail(src, ["time", "output_interval"], c.time.output_interval,
              f"must not exceed time.end = {_fmt(c.time.end)}")
    if min(L, H) < 4 * dx * (1 - 1e-9):
        _fail(src, ["particles", "spacing"], dx, f"too coarse for tank {_fmt(L)} x {_fmt(H)} m "
              "(need at least 4 spacings across)")
    rows = math.ceil(c.particles.support_ratio)
    n_est = (L / dx + 2 * rows) * (H / dx + rows)
    if n_est > MAX_PARTICLES:
        _fail(src, ["particles", "spacing"], dx, f"gives about {n_est:.3g} particles for tank {_fmt(L)} x "
              f"{_fmt(H)} m, more than the {MAX_PARTICLES:.0e} one device holds")
    tank = f"outside the tank (0..{_fmt(L)}, 0..{_fmt(H)})"
    for i, b in enumerate(c.fluid):
        if not all(lo < hi for lo, hi in zip(b.min, b.max)):
            _fail(src, ["fluid", i, "max"], b.max, f"must be greater than min {_fmt(b.min)}")
        for k, p in (("min", b.min), ("max", b.max)):
            if not (-tol <= p[0] <= L + tol and -tol <= p[1] <= H + tol):
                _fail(src, ["fluid", i, k], p, tank)
        w, h = b.max[0] - b.min[0], b.max[1] - b.min[1]
        if min(w, h) < dx * (1 - 1e-9):
            _fail(src, ["fluid", i, "max"], b.max, f"block {_fmt(w)} x {_fmt(h)} m is smaller "
                  f"than one particle spacing {_fmt(dx)} (min {_fmt(b.min)})")
    for i, b in enumerate(c.baffles):
        x0, y0, x1, y1 = b.rectangle(c)
        if max(x1 - x0, y1 - y0) < dx * (1 - 1e-9):
            key = ["baffles", i, "max"] if isinstance(b, PlateBaffle) else ["baffles", i]
            _fail(src, key, b.max if isinstance(b, PlateBaffle) else type(b).__struct_config__.tag,
                  f"baffle {_fmt(x1 - x0)} x {_fmt(y1 - y0)} m is shorter than one particle spacing {_fmt(dx)} m")
        if x0 < -tol or x1 > L + tol or y0 < -tol or y1 > H + tol:
            _fail(src, ["baffles", i], type(b).__struct_config__.tag,
                  f"does not fit the tank: spans x {_fmt(x0)}..{_fmt(x1)}, y {_fmt(y0)}..{_fmt(y1)} m")
        for j, blk in enumerate(c.fluid):  # a block wholly inside a solid seeds nothing: say so
            if x0 <= blk.min[0] and blk.max[0] <= x1 and y0 <= blk.min[1] and blk.max[1] <= y1:
                _fail(src, ["fluid", j, "min"], blk.min, f"the block lies inside baffles[{i}] (no fluid there)")
    mo = c.motion
    if mo.kind == "table":
        if not mo.table:
            _fail(src, ["motion", "table"], mo.table, 'needed for kind = "table" (a CSV of t [s], x [m])')
        path = mo.table if os.path.isabs(mo.table) else os.path.join(os.path.dirname(os.path.abspath(src)), mo.table)
        if not os.path.isfile(path):
            _fail(src, ["motion", "table"], mo.table, f"no such file ({path})")
        try:
            data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
        except ValueError as err:
            _fail(src, ["motion", "table"], mo.table, f"not a CSV of numbers t, x: {str(err).splitlines()[0]}")
        if data.shape[0] < 2 or data.shape[1] < 2 or not np.all(np.diff(data[:, 0]) > 0):
            _fail(src, ["motion", "table"], mo.table, "needs two columns t, x and at least two rows, t increasing")
        mo.table = os.path.abspath(path)
    s = c.initial_surface
    if s.amplitude != 0.0:
        h, a = fluid_top(c), abs(s.amplitude)
        if h - a < dx * (1 - 1e-9):
            _fail(src, ["initial_surface", "amplitude"], s.amplitude, f"the trough h - |a| = {_fmt(h - a)} m "
                  f"must stay at least one spacing ({_fmt(dx)} m) above the bottom (h = {_fmt(h)} m, the fluid's top)")
        if h + a > H + tol:
            _fail(src, ["initial_surface", "amplitude"], s.amplitude, f"the crest h + |a| = {_fmt(h + a)} m "
                  f"is above the tank's height {_fmt(H)} m (h = {_fmt(h)} m, the fluid's top)")
        for i, b in enumerate(c.baffles):  # a solid just above the water: the crest must not reach it
            x0, y0, x1, y1 = b.rectangle(c)
            xs = np.linspace(max(x0, 0.0), min(x1, L), 65)
            crest = float(np.max(h + s.amplitude * np.cos(s.mode * math.pi * xs / L)))
            if h - 0.5 * dx <= y0 < crest:
                _fail(src, ["initial_surface", "amplitude"], s.amplitude, f"the crest {_fmt(round(crest, 9))} m "
                      f"runs into baffles[{i}] (its lower face at {_fmt(y0)} m)")
        if 2.0 * L / s.mode < 4 * dx * (1 - 1e-9):
            _fail(src, ["initial_surface", "mode"], s.mode, f"wavelength 2 L / n = {_fmt(2.0 * L / s.mode)} m is "
                  f"shorter than 4 spacings ({_fmt(4 * dx)} m)")
    seen: dict[str, int] = {}
    for i, p in enumerate(c.probes):
        if not _NAME_RE.fullmatch(p.name):
            _fail(src, ["probes", i, "name"], p.name,
                  "must match [A-Za-z_][A-Za-z0-9_]* (it becomes a CSV column)")
        for col in probe_columns(p):
            if col in seen:
                also = "" if col == p.name else f" (its column {col!r})"
                _fail(src, ["probes", i, "name"], p.name,
                      f"duplicate probe name{also} (also probes[{seen[col]}])")
            seen[col] = i
        if isinstance(p, ForceProbe):
            m = FORCE_GROUP_RE.fullmatch(p.group)
            if not m:
                _fail(src, ["probes", i, "group"], p.group,
                      'expected "tank", "tank:left", "tank:right", "tank:bottom", "tank:lid" or "baffle:K" '
                      "(K the index in [[baffles]])")
            if m[2] is not None and int(m[2]) >= len(c.baffles):
                _fail(src, ["probes", i, "group"], p.group, f"no such baffle (the case has {len(c.baffles)})")
            if m[1] == "lid" and not c.tank.closed:
                _fail(src, ["probes", i, "group"], p.group, "the tank has no lid (tank.closed = false)")
        if isinstance(p, PressureProbe) and not (
                -tol <= p.position[0] <= L + tol and -tol <= p.position[1] <= H + tol):
            _fail(src, ["probes", i, "position"], p.position, tank)
        if isinstance(p, WaveGauge) and not -tol <= p.x <= L + tol:
            _fail(src, ["probes", i, "x"], p.x, f"outside the tank (0..{_fmt(L)})")


# ----------------------------------------------------------------- overrides and loading
def _parse_key(key: str) -> list:
    parts = re.sub(r"\[(\d+)\]", r".\1", key.strip()).split(".")
    if not all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*|\d+", p) for p in parts):
        raise ValueError
    return [int(p) if p.isdigit() else p for p in parts]


def _apply_override(data: dict, item: str, source: str):
    key, sep, raw = item.partition("=")
    if not sep:
        raise CaseError(f"{source}: --set {item!r}: expected KEY=VALUE")
    try:
        parsed = tomllib.loads("v = " + raw)
        value = parsed["v"] if len(parsed) == 1 else raw.strip()
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    try:
        tokens = _parse_key(key)
    except ValueError:
        raise CaseError(f"{source}: --set {key.strip()!r}: not a valid dotted key") from None
    head = f"{source}: --set {_dotted(tokens)} = {_fmt(value)}"
    tp, bad = _type_at(tokens)
    if tp is None:
        allowed = _allowed(tokens[:bad])
        hint = (" (reserved for a later version, not supported yet)" if bad == 0 and
                tokens[0] in _RESERVED else f" (allowed: {allowed})" if allowed else "")
        raise CaseError(f"{head}: unknown key {_fmt(_dotted(tokens[:bad + 1]))}{hint}",
                        key=_dotted(tokens))
    node: Any = data
    for i, tok in enumerate(tokens):
        last = i == len(tokens) - 1
        if isinstance(node, list) and isinstance(tok, int) and tok <= len(node):
            if tok == len(node):
                node.append({})
        elif isinstance(node, dict) and isinstance(tok, str):
            if tok not in node:
                is_list = typing.get_origin(_type_at(tokens[: i + 1])[0]) in (list, tuple)
                node[tok] = [] if is_list else {}
        elif isinstance(node, list) and isinstance(tok, int):
            raise CaseError(f"{head}: index {tok} out of range ({_dotted(tokens[:i])} has "
                            f"{len(node)} entries; index {len(node)} appends)", key=_dotted(tokens))
        else:
            raise CaseError(f"{head}: {_dotted(tokens[:i])} = {_fmt(node)} is not a "
                            f"{'table' if isinstance(tok, str) else 'array'}", key=_dotted(tokens))
        if last:
            node[tok] = value
        else:
            node = node[tok]


def _read_toml(path, source: str) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise CaseError(f"{source}: cannot read case file ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise CaseError(f"{source}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except tomllib.TOMLDecodeError as e:
        raise CaseError(f"{source}: TOML syntax error: {e}") from None


def _merge(base: dict, child: dict) -> dict:
    """child over base: tables merge key by key; arrays (of tables too) and values replace."""
    out = dict(base)
    for k, v in child.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _read_case_dict(path, source: str, seen: tuple = ()) -> dict:
    """The case file's table with its ``base = "other.toml"`` chain merged in (base first)."""
    data = _read_toml(path, source)
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str) or not base:
        _fail(source, ["base"], base, "expected the path of a case file (relative to this one)")
    base_path = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), base))
    if base_path in seen or base_path == os.path.abspath(path):
        _fail(source, ["base"], base, "the chain of base files comes back to itself")
    if not os.path.isfile(base_path):
        _fail(source, ["base"], base, f"no such file ({base_path})")
    return _merge(_read_case_dict(base_path, base_path, seen + (os.path.abspath(path),)), data)


def load_case(path, overrides: typing.Iterable[str] = ()) -> Case:
    """Read a TOML case file, apply ``--set KEY=VALUE`` overrides and validate it.

    A top-level ``base = "other.toml"`` (relative to this file) reads that case first and lays
    this one over it: tables merge key by key, arrays such as ``[[baffles]]`` or ``[[probes]]``
    replace the base's whole. Relative paths inside (a motion table) resolve from this file.
    """
    source = str(path)
    data = _read_case_dict(path, source)
    for item in overrides:
        _apply_override(data, item, source)
    return case_from_dict(data, source)


def case_to_dict(case: Case) -> dict:
    """The case as plain builtins (dicts, lists, tuples, scalars; probes carry ``kind``)."""
    return msgspec.to_builtins(case)


def dump_toml(case: Case) -> str:
    """Serialise a case to TOML text that reloads to an equal :class:`Case` (tomli-w)."""
    import tomli_w

    return tomli_w.dumps(case_to_dict(case))


# ----------------------------------------------------------------- derived quantities
def fluid_top(case: Case) -> float:
    """[m] h: the top of the highest fluid block (the still-water level of [initial_surface])."""
    return max(b.max[1] for b in case.fluid)


def effective_max_speed(case: Case) -> float:
    """[m/s] guards.max_speed, or 10*sqrt(2|g|H) when it is 0 (inf if g = 0)."""
    if case.guards.max_speed > 0:
        return case.guards.max_speed
    g = math.hypot(*case.fluid_properties.gravity)
    return 10.0 * math.sqrt(2.0 * g * case.tank.height) if g > 0 else math.inf


SNAPSHOTS_A_RUN = 100  # the default cadence of snapshots: about this many a run


def effective_snapshot_interval(case: Case) -> float:
    """[s] output.snapshot_interval, or when it is 0 the shortest whole number of output intervals
    that gives at most about SNAPSHOTS_A_RUN snapshots over the run (a 3 s run with outputs every
    5 ms: every 30 ms, 101 files, not 601)."""
    if case.output.snapshot_interval:
        return case.output.snapshot_interval
    dt = case.time.output_interval
    return dt * max(1, math.ceil(case.time.end / (SNAPSHOTS_A_RUN * dt) - 1e-9))


def baffle_min_rows(case: Case) -> int:
    """[-] Solid rows a baffle needs to be built as one solid: the fluid next to a face (dx/2 off it)
    reaches rows at depths k + 1/2 < support_ratio - 1/2, so each face needs ceil(support_ratio - 1)
    rows of its own (2 at the default 2.6) and the baffle twice that: then no fluid sees the far
    face's rows, which carry the other side's pressure (measured with a two-row baffle holding 0.2 m
    of water against 0.1 m: the force on it fell from 147 to -24 N/m and the run blew up at 0.44 s).
    A thinner baffle is a thin plate (builder.ThinPlate): each side gets rows of its own."""
    return 2 * math.ceil(case.particles.support_ratio - 1.0 - 1e-9)


def support_radius(case: Case) -> float:
    """[m] kernel support radius = support_ratio * spacing."""
    return case.particles.support_ratio * case.particles.spacing


MULTIGRID_MIN_FLUID = 10_000  # "auto" on the CPU: multigrid from this many fluid particles
MULTIGRID_MIN_FLUID_CUDA = 120_000  # "auto" on CUDA


def resolve_preconditioner(name: str, n_fluid: int, cuda: bool = False) -> str:
    """CG's preconditioner for ``[solver] preconditioner``: "auto" is the diagonal below
    MULTIGRID_MIN_FLUID fluid particles on the CPU (MULTIGRID_MIN_FLUID_CUDA on CUDA) and multigrid
    from there. CPU (sloshing case): at 4,320 fluid particles, smooth start, the diagonal's 14.6
    iterations a step cost less than the V-cycle's set-up and 3.9 iterations, 112 against 130 s for
    4 s; at 17k-289k, impulsive start, multigrid ran the step 1.8 to 2.9 times faster. NVIDIA H100
    (sloshing case, the first 20 steps): a V-cycle iteration costs about 210 us however small the
    grid (its launches), a diagonal one 19-22 us up to 150k: diagonal / multigrid 2.52 / 2.65 ms a
    step at 10k, 3.02 / 3.70 at 100k, 3.60 / 3.00 at 150k, 16.7 / 9.4 at 300k, 56.1 / 20.2 at 1M;
    the paper's tank at 5 mm (17,280) ran 5 s in 5.2 s with the diagonal, 12.6 s with multigrid
    (benchmarks/results/NOTES-perf.md)."""
    if name == "auto":
        return "multigrid" if n_fluid >= (MULTIGRID_MIN_FLUID_CUDA if cuda else MULTIGRID_MIN_FLUID) else "jacobi"
    return name


# ----------------------------------------------------------------- the case file reference
def _shown_default(value) -> str:
    """A default as the reference table writes it ("—": required)."""
    if value is msgspec.NODEFAULT:
        return "—"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{v:g}" for v in value) + "]"
    return f"{value:g}"


def _field_rows(cls, key: str) -> list[str]:
    rows = []
    for f in msgspec.inspect.type_info(cls).fields:
        desc = getattr(f.type, "extra_json_schema", None) or {}
        if "description" not in desc:
            raise ValueError(f"{cls.__name__}.{f.name}: no description in the schema")
        default = f.default if f.default_factory is msgspec.NODEFAULT else f.default_factory()
        text = desc["description"].replace("|", "\\|")
        rows.append(f"| `{key} {f.name}`".replace("` ", "`", 1 if not key else 0) + f" | {_shown_default(default)} | {text} |")
    return rows


def _kind_line(cls) -> str:
    """The docstring of a tagged table after its heading (``[[probes]] kind="x": ...``), one line."""
    doc = " ".join((cls.__doc__ or "").split())
    return doc.split(": ", 1)[1].replace("|", "\\|").replace("``", "`")


def reference_table() -> str:
    """The README's case file reference, a Markdown table generated from the schema's descriptions
    (tests/test_case_reference.py checks that the README holds it as it is)."""
    lines = ["| key | default | meaning |", "| --- | --- | --- |"]
    for f in msgspec.inspect.type_info(Case).fields:
        if f.name in ("name", "description"):
            lines += _field_rows_top(f)
    tagged = {"probes": (_Probe, [PressureProbe, WaveGauge, FrontProbe, ForceProbe]),
              "baffles": (_Baffle, [VerticalBaffle, HorizontalBaffle, PlateBaffle])}
    for name, sub in Case.__annotations__.items():
        if name in ("name", "description"):
            continue
        if name in tagged:
            base, kinds = tagged[name]
            base_fields = {f.name for f in msgspec.inspect.type_info(base).fields}
            for k in kinds:
                tag = msgspec.inspect.type_info(k).tag
                lines.append(f'| `[[{name}]] kind = "{tag}"` | | {_kind_line(k)} |')
                own = [r for r in _field_rows(k, f"[[{name}]]")
                       if r.split("`")[1].split()[-1] not in base_fields]
                lines += own
            lines += _field_rows(base, f"[[{name}]]")
            continue
        cls = {"time": Time, "particles": Particles, "tank": Tank, "fluid": FluidBlock,
               "fluid_properties": FluidProperties, "solver": Solver, "output": Output, "guards": Guards,
               "motion": Motion, "initial_surface": InitialSurface}[name]
        lines += _field_rows(cls, f"[[{name}]]" if name == "fluid" else f"[{name}]")
    return "\n".join(lines) + "\n"


def _field_rows_top(f) -> list[str]:
    desc = getattr(f.type, "extra_json_schema", None) or {}
    return [f"| `{f.name}` | {_shown_default(f.default)} | {desc['description']} |"]


"""The case schema: the msgspec Structs a case file is validated into, with each field's units and
meaning in its ``Meta(description=...)`` (the README's case reference is generated from them:
case_reference.py), and the quantities derived from a case. Loading, overrides and the checks that
name a key are in case_file.py; ``warpsph.config`` gathers all three. This module must not import Warp.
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

Pos = Annotated[float, Meta(gt=0)]
Vec2 = tuple[float, float]


class CaseError(Exception):
    """Invalid case input; ``str(err)`` is one line: ``file: key = value: problem``."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(" ".join(str(message).splitlines()))
        self.key = key


class _Table(msgspec.Struct, forbid_unknown_fields=True):
    """Base of all case tables: unknown keys are errors. A table's own checks (those that read no
    other table) are its ``__post_init__``, raising :func:`field_error`; the checks across tables
    are ``case_file._check``."""


def field_error(field: str, problem: str) -> ValueError:
    """The error a table's ``__post_init__`` raises for one of its keys: the loader names the key,
    its value and the problem on one line (``file: fluid[0].max = [0.1, 0.2]: problem``)."""
    return ValueError(f"{FIELD_ERROR}{field}: {problem}")


FIELD_ERROR = "field error: "


def _finite(*values) -> bool:
    """All finite (the loader reports a non-finite value itself, before any table's check)."""
    return all(math.isfinite(v) for v in values)


class Time(_Table):
    """[time]: simulated duration, output cadence and time-step limits."""
    end: Annotated[Pos, Meta(description="simulated end time [s]")]
    output_interval: Annotated[Pos, Meta(description="probe rows and snapshots every this [s]")]
    cfl: Annotated[float, Meta(gt=0, le=1, description="Courant number: dt <= cfl dx / max speed")] = 0.2
    dt_max: Annotated[Pos, Meta(description="upper bound on dt [s]")] = 1e-3
    viscous_number: Annotated[float, Meta(gt=0, le=0.5, description="dt <= viscous_number dx^2 / (nu + nu_t)")] = 0.125
    force_number: Annotated[float, Meta(gt=0, le=1, description="dt <= force_number sqrt(dx / g)")] = 0.25

    def __post_init__(self):
        if _finite(self.end, self.output_interval) and self.output_interval > self.end:
            raise field_error("output_interval", f"must not exceed time.end = {self.end!r}")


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

    def __post_init__(self):
        if _finite(*self.min, *self.max) and not all(lo < hi for lo, hi in zip(self.min, self.max)):
            raise field_error("max", f"must be greater than min [{self.min[0]!r}, {self.min[1]!r}]")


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
    shifting: Annotated[float, Meta(ge=0, le=1.0, description="the shift's coefficient: A of `shifting_model = \"default_step\"` and `\"fickian\"` (dr = -A h^2 sum V grad W_ij a step, at steps shorter than the default one times dt over it) and of `\"rate\"` (dr = -A h^2 (dt / 1 ms) sum V grad W_ij: A h^2 each millisecond), A of `\"velocity\"` (dr = -A h |u| dt sum V grad W_ij, Skillen et al. 2013) or eps of `\"paper\"` (0 to 0.1); 0 switches shifting off")] = 0.03
    shifting_model: Annotated[Literal["paper", "fickian", "velocity", "rate", "default_step"], Meta(description="`\"default_step\"`, `\"fickian\"`, `\"rate\"`, `\"velocity\"` or `\"paper\"` (above). `\"default_step\"` is the Fickian shift (Lind et al. 2012) at the step the default `time.cfl` and `dt_max` would take at the flow's speed (the step of `divergence_relaxation_time` and `divergence_relaxation_cfl`), and the same shift a second at shorter steps. The Fickian shift moves a particle A h^2 a step whatever dt, so four times as far a second at a quarter of the step: the gentle free wave at dt_max 0.25 ms broke in its fifth period with it (half swing 12.4 mm against 5.0) and holds with this (5.3 mm). `\"rate\"` (A h^2 each millisecond) holds that wave too but is a tenth of the Fickian shift in violent phases where the default step itself falls to 0.1 ms, which stopped the a/80 dam break at cfl 0.1; this one is the Fickian shift there (`docs/defaults.md`, `docs/time_step.md`). `\"velocity\"` is too weak where the flow is slow")] = "default_step"
    kernel_correction: Annotated[bool, Meta(description="Bonet-Lok corrected gradients")] = True
    correction_floor: Annotated[float, Meta(ge=0, le=1, description="on inner rows the correction B = (-M)^-1 inverts the moment matrix with its eigenvalues raised to at least this (its gain at most 1 / this in any direction; a full support: 1, a lattice's inner rows 0.9 and more, its top row 0.49, never floored); 0 = the exact inverse. In a disordered sheet two or three particles thick the exact inverse triples the push across the sheet and threw particles out of it; 0.6 calms those splashes (`docs/random_cases.md`) and brings the dam-break front's change from cfl 0.4 to 0.1 from 6.2 % to 2.8 % (`docs/time_step.md`); on a lattice or a block jittered by 0.2 spacings it binds nowhere (`tests/test_operators.py`)")] = 0.6
    free_surface_threshold: Annotated[float, Meta(gt=0, lt=2, description="free surface where div r is below this")] = 1.6
    surface_pressure: Annotated[Literal["depth", "zero"], Meta(description="free-surface particles take rho |g - a| dx/2, so p = 0 on the water's surface half a spacing above them; `\"zero\"`: p = 0 on the particles (the whole pressure field dx/2 low) (`docs/free_surface.md`)")] = "depth"
    max_shift: Annotated[float, Meta(ge=0, le=1, description="largest shift a step, in spacings")] = 0.2
    clamp_pressure: Annotated[bool, Meta(description="p = max(p, 0) on the fluid after each solve: the liquid takes no tension (no cavitation model)")] = True
    wall_iterations: Annotated[int, Meta(ge=1, le=20, description="solves a step, each followed by the walls' Neumann update")] = 3
    wall_iteration_tolerance: Annotated[float, Meta(ge=0, lt=1, description="tolerance of the solves before a step's last (0: `tolerance`); 1e-3 saved 32 % of the diagonal-preconditioned iterations on the sloshing case")] = 0.0
    divergence_relaxation: Annotated[float, Meta(gt=0, le=1, description="share of the divergence V^n still has that a step removes (1: the paper; lower is quieter but not incompressible, docs/sloshing.md)")] = 1.0
    divergence_relaxation_time: Annotated[float, Meta(ge=0, description="[s] the leftover divergence V^n still has is removed over this time at steps shorter than it: a step of dt removes min(1, dt / time) of it (the chunk cut short to land on an output time removes what its full step would), so at dt >= time the paper's full correction; with `divergence_relaxation_cfl` the time is also at most that Courant number's step. With both at their defaults (the defaults of `time.dt_max` and `time.cfl`) a run at the default step gets the full correction and a run at a shorter step the same correction a second. Why: at small steps the full correction gives inner rows among surface particles (the sheets a violent flow throws up) a pressure rho div / dt, a kick a step whatever dt, so more kicks a second the smaller the step: with it every step, the paper's sloshing case at 10 mm with the full correction (`divergence_relaxation = 1`) stops at cfl 0.1 (speed guard at 5.3-5.6 s, CPU and GPU) and the a/40 dam break at cfl 0.05; with these defaults that sloshing run reaches 19.3 s at cfl 0.1 on a GPU (cut, no guard) and the dam break at cfl 0.05 completes, and the gentle free wave holds at dt_max 0.5 ms (`docs/time_step.md`). Larger times relax gentle flows: 3.3 ms damps a gentle wave the more the smaller the step (5.8 % a period at 0.5 ms against 1.3 % at 1 ms). With `divergence_relaxation` below 1 a step removes the smaller of the two shares; 0 = off (the full correction every step)")] = 1.0e-3
    divergence_relaxation_cfl: Annotated[float, Meta(ge=0, le=1, description="[-] ties the time over which the leftover divergence is removed (`divergence_relaxation_time`) to the flow's speed: the time is at most this Courant number's step, divergence_relaxation_cfl dx / max speed (each chunk of steps, from the speed its step is taken from). At `time.cfl`'s default, steps at the default cfl get the full correction; 0 = off (the time is `divergence_relaxation_time` alone: at a/40, 3.65 mm, the dam break's cfl step is about 0.2 ms, so 1 ms alone would relax it at the default step)")] = 0.2
    density_relaxation_time: Annotated[float, Meta(ge=0, description="[s] the density-invariant term of the pressure equation's source (Asai et al. 2012's mixed form): where particles have spread or crowded, the source restores each particle's kernel sum in the layout the run starts from (a full lattice's, or a stretched wave's) over this time; 0 = off. Measured (`docs/volume.md`): 0.1 s turns the paper's no-baffle case's area growth over 20 periods at 20 mm (+2.5 %) into a loss (-1.3 %) with a quarter of the backstop's put-backs, but the quick stability map's sloshing row from stable to degraded (clustering 1.9 %)")] = 0.0
    volume_relaxation_time: Annotated[float, Meta(ge=0, description="[s] the volume term of the pressure equation's source: the fluid's area drift (`summary.json` `volume.area_drift`, measured after each chunk of steps) removed over this time by the same expansion or compression rate on every inner row; 0 = off (the fluid then gains 3-13 % of its area over the paper's 20 periods, finer spacings more). 0.5 s holds the paper's seven baffle cases at 10 and 7.5 mm to +0.1 to +0.6 % in area over 20 periods (`docs/volume.md`, `docs/study.md`); with the wall clip at 0.5 it damped the gentle free wave by about 2 % a period more, with the clip at 0.25 and the wall spring it changes that wave by less than 0.1 % a period (`docs/defaults.md`)")] = 0.5
    wall_damping: Annotated[float, Meta(ge=0, le=10, description="the wall term of the pressure equation's source, kappa: a fluid particle within `wall_damping_distance` of its nearest wall or dummy particle and closing on it at v_n gets the source of the expansion rate kappa v_n / y, y its gap to the wall's face (the rate its approach closes the gap at), so that its pressure slows the approach; one moving away gets nothing. 0 = off. 2 takes the dam break's put-backs of inner fluid from 804 to 11 with the clip narrowed to 0.25; free-surface particles it does not reach, and in a gentle wave it pumps as the clip does (`docs/walls.md`)")] = 0.0
    wall_damping_distance: Annotated[float, Meta(gt=0.5, le=2, description="in spacings: the reach of the wall term, as the distance to the nearest wall or dummy particle (a lattice's first row stands at 1, half a spacing off the face)")] = 1.0
    collision_distance: Annotated[float, Meta(ge=0, lt=1, description="fluid pairs that would end a step nearer than this (in spacings) while closing lose their closing speed (0 = off)")] = 0.5
    collision_restitution: Annotated[float, Meta(ge=0, le=1, description="share of the closing speed such a pair keeps, reversed: 1 (elastic) keeps the pair apart and its kinetic energy; 0.2 (the default until 2026-12-25) took 839 J/m out of the paper's sloshing case over 20 periods at 10 mm, 1 takes 1.4 J/m (its simultaneous pairs) and the dam-break front's change from cfl 0.4 to 0.1 at a/40 goes from 4.4 % to 1.2 % (CPU). The collisions cannot be switched off: with `collision_distance = 0` that case clusters at 3.8-3.9 s (free-surface pairs, which keep p and only the tangential shift, close along the normal; docs/walls.md)")] = 1.0
    plate_sight_band: Annotated[float, Meta(ge=0, le=2, description="in spacings: past a thin plate's free end, the band over which a pair's sight across the plate goes from blocked to clear (and, beyond the end, a particle's side from one to the other), so a particle creeping past the end meets no switch; 0: the hard sight line. The hard line let the two particles flanking a horizontal plate's end jump towards it in still water once the clip was narrowed to 0.25, which the band of 1 mends; but the band blunts the plate's sharp tip, where its damping lives: the paper's vertical plate of D/L = 0.5 at 15 mm takes 52 % of the wall probe's fluctuation off in two periods with it against 73 % with the hard line (0.25: 66 %, with one step through the plate in a sloshing run), so it is off by default (`docs/walls.md`)")] = 0.0
    wall_wet_band: Annotated[float, Meta(ge=0, le=2, description="in spacings: the band over which a wall particle goes from dry (left out, as air) to wet (its pressure extrapolated from the fluid, Eq. 18), by the height of its highest fluid neighbour against it (wet from level, dry from one spacing below). In the band the fluid sees that share of its volume, so a contact line moving up or down a wall meets no switch (`docs/walls.md`); 0: the hard switch at half a spacing below")] = 1.0
    wall_clip_distance: Annotated[float, Meta(ge=0.25, le=1, description="the wall backstop's clip (in spacings): a fluid particle nearer a solid than this loses its wall-ward velocity (counted: `wall_clips`); 0.25, the least, leaves only the put-back at a quarter spacing, and the wall spring (`wall_spring_frequency`) holds the fluid off instead. 0.5 (the default until 2026-12-25) sits where a lattice's first row stands and acts once a step: it pumps gentle flows (the free wave gains 3.5-3.9 % of its energy a period with 29,000-31,000 clips in six periods at 10 mm) and makes them chaotic (the wave's loss a period moved by 2.8 points with gravity changed by 1e-4), though it holds violent flows off the walls with fewer put-backs (`docs/walls.md`, `docs/defaults.md`)")] = 0.25
    wall_spring_frequency: Annotated[float, Meta(ge=0, le=5000, description="[1/s] omega of the wall spring: a fluid particle nearer a solid's face than `wall_spring_distance` gets, at the end of each step, the outward acceleration omega^2 (reach - distance) (counted: `wall_springs`, and its work in `energy_removed.spring`, negative when it adds energy). A force, not a clip: it acts below the lattice's first row (half a spacing off the face), so a gentle flow barely meets it (the free wave at 10 mm, six periods: 4,187 particle-steps of 3.6 million, 8e-6 of its 0.027 J/m taken out). The time step is held to 1 / omega (1 ms at 1000, the default `dt_max`). 1000 turns a particle coming in at 0.55 m/s at 3.65 mm spacing (3 m/s at 20 mm) before the put-back, and took the dam break's put-backs from 62 to 1 and the sloshing case's at 20 mm from 383 to 0 against the clip at 0.5 (`docs/walls.md`). Omega in 1/s is stiffer at coarse spacings: undamped, a still tank started jittered at 25 mm regains its order only to a median neighbour distance of 0.90 spacings; with `wall_spring_damping = 3` 0.97 (the clip at 0.5: 0.97). 0 = off")] = 1000.0
    wall_spring_damping: Annotated[float, Meta(ge=0, le=10, description="the wall spring's damping ratio zeta: within the spring's reach the velocity away from the face relaxes as with a dashpot of 2 zeta omega [1/s], taken implicitly (stable at any step). 0 leaves the spring conservative; 1 is critical damping in continuous time, but at the step's limit omega dt = 1 a particle released 0.1 spacings inside the reach still leaves at a tenth of the undamped speed, and 2-3 bring it to the reach line and no faster (3: a jittered still tank regains its order with the spring, `docs/walls.md`). Its loss is counted with the spring's work in `energy_removed.spring`")] = 3.0
    wall_spring_distance: Annotated[float, Meta(gt=0.25, le=0.5, description="in spacings: the wall spring's reach from a solid's face (the lattice's first row stands at 0.5; the put-back at 0.25). At 0.5 the spring meets the first row of a gentle wave and pumps it (`docs/walls.md`)")] = 0.4


class _Probe(_Table, tag_field="kind"):
    """Base of [[probes]]; ``name`` becomes a CSV column."""
    name: Annotated[str, Meta(description="the probe's CSV column (a force probe's: `<name>_fx`, `<name>_fy`)")]

    def __post_init__(self):
        if not _NAME_RE.fullmatch(self.name):
            raise field_error("name", "must match [A-Za-z_][A-Za-z0-9_]* (it becomes a CSV column)")


class PressureProbe(_Probe, tag="pressure"):
    """[[probes]] kind="pressure": gauge pressure [Pa] at a point of the tank (NaN with no fluid near)."""
    position: Annotated[Vec2, Meta(description="point of the tank [m] (tank frame); beside a thin plate it reads its own side (on a plate of no thickness: the +x or +y side)")]


class WaveGauge(_Probe, tag="wave_gauge"):
    """[[probes]] kind="wave_gauge": free-surface height [m] on the vertical line at x: the highest point
    where the fluid's kernel sum crosses 1/2 (spray is not read; NaN where dry)."""
    x: Annotated[float, Meta(description="station [m] (tank frame)")]


class FrontProbe(_Probe, tag="front"):
    """[[probes]] kind="front": the leading edge of the water [m] (the largest x of a fluid particle with
    enough fluid neighbours, plus dx/2: the dam break's surge front, not the spray ahead of it)."""
    direction: Annotated[Literal["+x", "-x"], Meta(description="`\"+x\"` or `\"-x\"`: the way the front travels")] = "+x"
    min_neighbors: Annotated[int, Meta(ge=0, description="a fluid particle counts only with at least this many fluid particles within 1.5 spacings (the water's edge: a lone particle, a pair or the last particle of a one-row film shed ahead of it is not read); 0: every fluid particle")] = 2


class ForceProbe(_Probe, tag="force"):
    """[[probes]] kind="force": the fluid's pressure force on a wall group [N/m, per unit depth], two
    columns ``<name>_fx``, ``<name>_fy``: the sum over the group's submerged wall particles of -p a, a the
    particle's wetted lattice faces (dx n on a flat wall, n into the fluid): the wall pushed out of the
    fluid is positive along the axes; each face's pressure is read half a spacing from its wall particle
    (still water: right wall +rho g H^2/2, bottom -rho g H L; tests/test_force_probes.py)."""
    group: Annotated[str, Meta(description="`\"tank\"`, `\"tank:left\"`, `\"tank:right\"`, `\"tank:bottom\"`, `\"tank:lid\"` or `\"baffle:K\"` (K the index in `[[baffles]]`, from 0)")] = "tank"

    def __post_init__(self):
        super().__post_init__()
        if not FORCE_GROUP_RE.fullmatch(self.group):
            raise field_error("group", 'expected "tank", "tank:left", "tank:right", "tank:bottom", "tank:lid" or '
                              '"baffle:K" (K the index in [[baffles]])')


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
    """[[baffles]] kind="plate": any rectangle [min, max], or a segment (min and max equal in x or in y: a
    plate of no thickness). Baffles are wall and dummy particles moving with the tank; no fluid is
    seeded inside; one that does not fit the tank is an error."""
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
    speed_warning: Annotated[float, Meta(ge=0, description="warn (`summary.json` `warnings`, the closing line) when the fluid ran faster than this many sqrt(2 g H_tank), the speed of a fall from the lid, at any guard check; 0 = off. 2, the stability map's line: a run can go on to its end with the water thrown about at several times any speed the flow has (the sloshing case at cfl 0.1 with the full correction: 10-15 m/s in a tank of 0.6 m, under the speed guard's 34 m/s; `docs/time_step.md`) and read as completed")] = 2.0
    max_outside_fraction: Annotated[float, Meta(ge=0, description="fraction of fluid allowed outside the tank")] = 0.0
    max_unconverged_steps: Annotated[int, Meta(ge=1, description="stop after this many steps in a row whose pressure solve did not converge")] = 20
    max_collapsed_fraction: Annotated[float, Meta(ge=0, le=1, description="stop when more than this share of the fluid has a neighbour nearer than dx/4 (clustering)")] = 0.02
    max_area_gain: Annotated[float, Meta(ge=0, description="stop when the fluid's wet area (the progress line's `area`, read at each output time) has grown by more than this share of its start [-]; 0 = off. A fluid that gained a sixth of itself is no longer the case asked for (`solver.volume_relaxation_time` keeps the area). Only a gain: a thin film at a coarse spacing reads less area than its particles hold (a dam break of 48 particles spread over the floor reads -16.5 %), so a loss is no sign of a broken run (`docs/random_cases.md`)")] = 0.15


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


# ----------------------------------------------------------------- derived quantities
def fluid_top(case: Case) -> float:
    """[m] h: the top of the highest fluid block (the still-water level of [initial_surface])."""
    return max(b.max[1] for b in case.fluid)


def fall_speed(case: Case) -> float:
    """[m/s] sqrt(2 |g| H), H the tank's height: the speed of a fall from the lid (0 if g = 0)."""
    return math.sqrt(2.0 * math.hypot(*case.fluid_properties.gravity) * case.tank.height)


def effective_max_speed(case: Case) -> float:
    """[m/s] guards.max_speed, or 10*sqrt(2|g|H) when it is 0 (inf if g = 0)."""
    if case.guards.max_speed > 0:
        return case.guards.max_speed
    v = fall_speed(case)
    return 10.0 * v if v > 0 else math.inf


def speed_warnings(case: Case, peak_speed: float) -> list[str]:
    """The warnings of a run whose fluid reached peak_speed [m/s] (guards.speed_warning; none when off
    or when g = 0)."""
    k, v = case.guards.speed_warning, fall_speed(case)
    if k <= 0 or v <= 0 or not peak_speed > k * v:
        return []
    return [f"the fluid reached {peak_speed:.3g} m/s, over {k:g} sqrt(2 g H) = {k * v:.3g} m/s "
            f"(guards.speed_warning): water thrown about faster than a fall from the lid; read the "
            "results with care (docs/time_step.md)"]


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



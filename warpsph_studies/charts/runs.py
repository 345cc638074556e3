"""Reading a finished run's folder (summary.json, probes.csv, the snapshot series, dump.npz) into host
arrays for the studies' measures. numpy and the standard library only: no Warp here."""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from warpsph.config import tomllib
from warpsph.io.outputs import read_probes
from warpsph.io.vtk import read_vtu


@dataclass
class RunCase:
    """What the measures need of a run's case, read from its case.resolved.toml as plain TOML (not
    validated: a run made by an older or newer warpsph still reads). SI units."""
    spacing: float
    length: float
    height: float
    closed: bool
    end: float
    density: float
    g: float        # |gravity| [m/s^2]
    depth: float    # the fluid's top h [m]

    @property
    def hydrostatic_scale(self) -> float:
        """rho |g| h [Pa]: the pressure scale the noise measures are divided by."""
        return self.density * self.g * self.depth


def run_case(run_dir: str) -> RunCase:
    """The case the run used (its case.resolved.toml)."""
    with open(os.path.join(run_dir, "case.resolved.toml"), "rb") as f:
        d = tomllib.load(f)
    fp = d.get("fluid_properties", {})
    return RunCase(spacing=float(d["particles"]["spacing"]), length=float(d["tank"]["length"]),
                   height=float(d["tank"]["height"]), closed=bool(d["tank"].get("closed", False)),
                   end=float(d["time"]["end"]), density=float(fp.get("density", 1000.0)),
                   g=math.hypot(*fp.get("gravity", (0.0, -9.81))),
                   depth=max(float(b["max"][1]) for b in d["fluid"]))


def probes(run_dir: str) -> dict:
    return read_probes(os.path.join(run_dir, "probes.csv"))


def snapshot_times(run_dir: str) -> list[tuple[float, str, str | None]]:
    """[(t, fluid file, walls file or None)] from particles.pvd, in time order."""
    pvd = os.path.join(run_dir, "particles.pvd")
    if not os.path.exists(pvd):
        return []
    by_t: dict[float, dict] = {}
    for ds in ET.parse(pvd).getroot().iter("DataSet"):
        f = ds.get("file")
        part = "fluid" if "_fluid_" in f else "walls" if "_walls_" in f else None
        if part:
            by_t.setdefault(float(ds.get("timestep")), {})[part] = os.path.join(run_dir, *f.split("/"))
    return [(t, d["fluid"], d.get("walls")) for t, d in sorted(by_t.items()) if "fluid" in d]


def frames(run_dir: str, max_frames: int = 40) -> list[dict]:
    """Particle states of the run: up to ``max_frames`` snapshots, evenly spread and always the first
    and last, then the state dumped where a guard stopped the run (dump.npz), if any. Each frame:
    {"t": s, "x": fluid (n, 2) m, "v": (n, 2) m/s, "p": (n,) Pa, "x_solid": wall and dummy (m, 2) or
    None}."""
    snaps = snapshot_times(run_dir)
    if len(snaps) > max_frames:
        keep = np.unique(np.round(np.linspace(0, len(snaps) - 1, max_frames)).astype(int))
        snaps = [snaps[k] for k in keep]
    out = []
    for t, fluid, walls in snaps:
        pts, data = read_vtu(fluid)
        xs = read_vtu(walls)[0][:, :2].astype(float) if walls else None
        out.append({"t": t, "x": pts[:, :2].astype(float), "v": data["velocity"][:, :2].astype(float),
                    "p": data["pressure"].astype(float), "x_solid": xs})
    dump = os.path.join(run_dir, "dump.npz")
    if os.path.exists(dump):
        with np.load(dump) as d:
            fl = d["kind"] == 0
            t = float(d["t"])
            if not out or t > out[-1]["t"] + 1e-12:
                out.append({"t": t, "x": d["x"][fl, :2].astype(float), "v": d["v"][fl, :2].astype(float),
                            "p": d["p"][fl].astype(float), "x_solid": d["x"][~fl, :2].astype(float)})
    return out


def tank_offset(frame: dict, first: dict) -> float:
    """The tank's horizontal displacement [m] since the first frame, from its wall and dummy particles
    (they move rigidly with the tank; 0 for a tank at rest or one solved in its own frame)."""
    a, b = frame.get("x_solid"), first.get("x_solid")
    if a is None or b is None or len(a) != len(b) or not len(a):
        return 0.0
    d = a[:, 0] - b[:, 0]
    d = d[np.isfinite(d)]
    return float(np.median(d)) if len(d) else 0.0

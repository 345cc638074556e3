"""Run-directory outputs: probe time series (CSV), atomic JSON, VTU snapshot series.

Everything is written so that a kill at any moment leaves readable files:
CSV rows are flushed + fsync'ed one by one, JSON/PVD files are replaced atomically.
"""

from __future__ import annotations

import json
import os
import re

import numpy as np

from .vtk import PvdWriter, write_text_atomic, write_vtu

__all__ = ["ProbeWriter", "read_probes", "write_json_atomic", "SnapshotSeries"]


def _meta_path(csv_path: str) -> str:
    stem = csv_path[:-4] if csv_path.endswith(".csv") else csv_path
    return stem + ".meta.json"


def _complete_lines(text: str) -> list[str]:
    """Lines of ``text`` without a trailing partial line (one not ended by a newline)."""
    lines = text.split("\n")
    return lines[:-1]  # last element is "" if text ends with "\n", else a partial line


class ProbeWriter:
    """Probe time series: ``probes.csv`` with header ``t,<name1>,<name2>,...``.

    One row per :meth:`write` (t [s], then one value per probe, ``%.9g``; NaN is
    written as ``nan``), flushed and fsync'ed each time.  Units go to a sidecar
    ``<stem>.meta.json``: ``{"t": "s", name: unit, ...}``.

    ``append=True`` continues an existing file (restart): its header must match
    ``names``; rows with t <= ``t_resume`` are kept (all rows if ``t_resume`` is
    None), later rows and any partial last line are dropped, then rows are appended.
    Without an existing file, ``append=True`` simply starts a new one.
    """

    def __init__(self, path, names: list[str], units: list[str], *,
                 append: bool = False, t_resume: float | None = None):
        self.path = os.fspath(path)
        self.names = [str(s) for s in names]
        if len(units) != len(self.names):
            raise ValueError(f"{len(self.names)} probe names but {len(units)} units")
        if len(set(self.names)) != len(self.names) or "t" in self.names:
            raise ValueError(f"probe names must be unique and not 't': {self.names}")
        for s in self.names:
            if not s or re.search(r"[,\s\"]", s):
                raise ValueError(f"probe name {s!r} must be non-empty, without commas, quotes or spaces")
        self.header = ",".join(["t"] + self.names)
        meta = {"t": "s"}
        meta.update(zip(self.names, (str(u) for u in units)))
        write_json_atomic(_meta_path(self.path), meta)

        kept = [self.header]
        if append and os.path.exists(self.path):
            with open(self.path, encoding="utf-8") as f:
                lines = _complete_lines(f.read())
            if not lines or lines[0].strip() != self.header:
                raise ValueError(f"{self.path}: header {lines[0] if lines else ''!r} "
                                 f"does not match {self.header!r}")
            for line in lines[1:]:
                fields = line.split(",")
                if len(fields) == len(self.names) + 1 and (t_resume is None or float(fields[0]) <= t_resume):
                    kept.append(line)
        write_text_atomic(self.path, "\n".join(kept) + "\n")
        self._f = open(self.path, "a", encoding="utf-8", newline="\n")

    def write(self, t: float, values) -> None:
        """Append one row: time t [s] and one value per probe (NaN allowed); flush + fsync."""
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        if values.size != len(self.names):
            raise ValueError(f"got {values.size} values for {len(self.names)} probes")
        self._f.write(",".join([repr(float(t))] + ["%.9g" % v for v in values]) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> "ProbeWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_probes(path) -> dict[str, np.ndarray]:
    """Read a probe CSV: {"t": (m,), name: (m,), ...} float64 columns (``nan`` -> NaN).

    A partial last line (from a kill mid-write) is ignored.
    """
    with open(os.fspath(path), encoding="utf-8") as f:
        lines = _complete_lines(f.read())
    names = lines[0].strip().split(",")
    rows = [line.split(",") for line in lines[1:] if line.strip()]
    rows = [r for r in rows if len(r) == len(names)]
    table = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
    return {name: table[:, j].copy() for j, name in enumerate(names)}


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def write_json_atomic(path, obj) -> None:
    """Write ``obj`` as JSON (indent 2, key order kept; numpy scalars/arrays allowed) atomically."""
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False, default=_json_default) + "\n")


class SnapshotSeries:
    """VTU snapshot series: ``<out_dir>/snapshots/<basename>_<part>_<index:05d>.vtu``.

    All files are listed in one ``<out_dir>/<basename>.pvd``; each part name
    (e.g. "fluid", "walls") gets its own PVD ``part`` number, in the order first
    seen, so several parts can share a timestep.  ``resume_time`` keeps existing
    PVD entries with time <= resume_time (restart).
    """

    def __init__(self, out_dir, basename: str = "particles", resume_time: float | None = None):
        self.out_dir = os.fspath(out_dir)
        self.basename = basename
        os.makedirs(os.path.join(self.out_dir, "snapshots"), exist_ok=True)
        self.pvd = PvdWriter(os.path.join(self.out_dir, basename + ".pvd"), resume_time=resume_time)
        self.parts: dict[str, int] = {}
        pat = re.compile(rf"^snapshots/{re.escape(basename)}_(.+)_\d+\.vtu$")
        for e in self.pvd.entries:
            m = pat.match(e["file"])
            if m:
                self.parts.setdefault(m.group(1), int(e["part"]))

    def write(self, index: int, time: float, points, point_data: dict | None = None,
              part_name: str = "fluid", *, allow_nonfinite: bool = False) -> str:
        """Write one part of snapshot ``index`` at ``time`` [s] (see :func:`write_vtu`); return its path."""
        if part_name not in self.parts:
            self.parts[part_name] = max(self.parts.values(), default=-1) + 1
        rel = f"snapshots/{self.basename}_{part_name}_{int(index):05d}.vtu"
        full = os.path.join(self.out_dir, *rel.split("/"))
        write_vtu(full, points, point_data, allow_nonfinite=allow_nonfinite)
        self.pvd.add(time, rel, part=self.parts[part_name])
        return full

"""Case files: TOML reading (with ``base =`` inheritance), ``--set`` overrides, validation with
key-naming errors, and the TOML writer.

Every problem -- missing file, TOML syntax, unknown key, wrong type, out-of-range value, inconsistent
geometry -- is raised as a one-line :class:`CaseError` naming the file, the dotted key
(``solver.pressure``, ``fluid[1].min``) and the offending value. This module must not import Warp.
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

from .schema import *  # noqa: F401,F403 - the schema's Structs
from .schema import _MISSING, _RESERVED, FIELD_ERROR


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
    if msg.startswith(FIELD_ERROR):  # a table's own check (schema.field_error): its key, value, problem
        field, problem = msg[len(FIELD_ERROR):].split(": ", 1)
        _fail(source, tokens + [field], _lookup(data, tokens + [field]), problem)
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
    """The checks across tables (each table's own are its ``__post_init__`` in schema.py), after
    msgspec's type and range checks."""
    _check_finite(case_to_dict(c), [], src)
    L, H, dx = c.tank.length, c.tank.height, c.particles.spacing
    tol = 1e-9 * max(L, H)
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
        for col in probe_columns(p):
            if col in seen:
                also = "" if col == p.name else f" (its column {col!r})"
                _fail(src, ["probes", i, "name"], p.name,
                      f"duplicate probe name{also} (also probes[{seen[col]}])")
            seen[col] = i
        if isinstance(p, ForceProbe):
            m = FORCE_GROUP_RE.fullmatch(p.group)  # its form is the probe's own check (schema.ForceProbe)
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


def apply_overrides(data: dict, overrides: typing.Iterable[str], source: str = "--set") -> dict:
    """Lay ``KEY=VALUE`` overrides (dotted keys, TOML values) over a case dict in place and return it;
    an unknown key or a malformed item raises :class:`CaseError` naming it."""
    for item in overrides:
        _apply_override(data, item, source)
    return data


def load_case(path, overrides: typing.Iterable[str] = ()) -> Case:
    """Read a TOML case file, apply ``--set KEY=VALUE`` overrides and validate it.

    A top-level ``base = "other.toml"`` (relative to this file) reads that case first and lays
    this one over it: tables merge key by key, arrays such as ``[[baffles]]`` or ``[[probes]]``
    replace the base's whole. Relative paths inside (a motion table) resolve from this file.
    """
    source = str(path)
    data = apply_overrides(_read_case_dict(path, source), overrides, source)
    return case_from_dict(data, source)


def case_to_dict(case: Case) -> dict:
    """The case as plain builtins (dicts, lists, tuples, scalars; probes carry ``kind``)."""
    return msgspec.to_builtins(case)


def dump_toml(case: Case) -> str:
    """Serialise a case to TOML text that reloads to an equal :class:`Case` (tomli-w)."""
    import tomli_w

    return tomli_w.dumps(case_to_dict(case))

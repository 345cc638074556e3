"""The case file reference (the README's table), generated from the schema's descriptions;
``python -m warpsph.case_reference`` prints it (tests/test_case_reference.py checks the README holds it)."""

from __future__ import annotations

import sys

import msgspec

from .schema import (Case, FluidBlock, FluidProperties, ForceProbe, FrontProbe, Guards, HorizontalBaffle,
                     InitialSurface, Motion, Output, Particles, PlateBaffle, PressureProbe, Solver, Tank, Time,
                     VerticalBaffle, WaveGauge, _Baffle, _Probe)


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


if __name__ == "__main__":
    sys.stdout.write(reference_table())

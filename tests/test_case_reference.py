"""The README's case file reference against the schema (warpsph/schema.py): every key of every
table has a row (its own, or named in backticks in its table's row), and a row of its own shows the
schema's default ("—" for a required key)."""

import os
import re

import msgspec
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _rows():
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    body = text.split("### Case file reference", 1)[1].split("\n\n", 2)[1]
    rows = []
    for line in body.splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if len(cells) == 3 and cells[0].startswith("`"):
            rows.append(cells)
    return rows


def _tables():
    from warpsph import config

    c = config
    return {"time": c.Time, "particles": c.Particles, "tank": c.Tank, "fluid_properties": c.FluidProperties,
            "solver": c.Solver, "output": c.Output, "guards": c.Guards, "motion": c.Motion,
            "initial_surface": c.InitialSurface}


def _shown(value) -> set[str]:
    """How a default may be written in the table."""
    if value is msgspec.NODEFAULT:
        return {"—"}
    if isinstance(value, bool):
        return {str(value).lower()}
    if isinstance(value, str):
        return {f'`"{value}"`', '`""`' if value == "" else f'"{value}"'}
    if isinstance(value, tuple):
        return {"[" + ", ".join(f"{v:g}" for v in value) + "]"}
    return {f"{value:g}", repr(value), f"{value:.1f}", f"{value:.0e}".replace("e-0", "e-")}


@pytest.mark.parametrize("table", sorted(_tables()))
def test_every_key_has_a_row_with_its_default(table):
    rows = _rows()
    cls = _tables()[table]
    info = msgspec.inspect.type_info(cls)
    mine = [r for r in rows if r[0].startswith(f"`[{table}]")]
    assert mine, f"no row for [{table}]"
    for f in info.fields:
        own = [r for r in mine if re.fullmatch(rf"`\[{table}\] {f.name}`", r[0])]
        if own:
            assert own[0][1] in _shown(f.default), f"[{table}] {f.name}: README says {own[0][1]}, the schema {f.default!r}"
            continue
        named = [r for r in mine if re.search(rf"\b{f.name}\b", r[0] + " " + r[2])]
        assert named, f"[{table}] {f.name} has no row in the README's case file reference"


def test_readme_reference_is_the_schema():
    """The README's table is the one generated from the schema's descriptions (units and meanings live
    once, in warpsph/schema.py): regenerate it with ``python -m warpsph.case_reference``."""
    from warpsph.config import reference_table

    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    assert reference_table() in text + "\n", "README's case file reference differs from the schema: regenerate it"


def test_every_field_has_units_and_meaning():
    """reference_table() raises on a field without a description; every table is in it."""
    from warpsph.config import reference_table

    table = reference_table()
    for key in ("[time] end", "[solver] clamp_pressure", '[[probes]] kind = "force"', "[[baffles]] thickness",
                "[[fluid]] min", "[initial_surface] seeding"):
        assert f"`{key}`" in table, key

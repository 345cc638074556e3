"""Tests of warpsph.config: schema, defaults, overrides, error messages, TOML round trip."""
import copy
import math

import pytest

from warpsph.config import (
    Case, CaseError, FrontProbe, PressureProbe, WaveGauge, case_from_dict, case_to_dict,
    dump_toml, effective_max_speed, effective_snapshot_interval, load_case, support_radius,
)

MINIMAL = {
    "time": {"end": 1, "output_interval": 0.01},
    "particles": {"spacing": 0.01},
    "tank": {"length": 1.0, "height": 0.5},
    "fluid": [{"min": [0, 0], "max": [0.4, 0.3]}],
}

MINIMAL_TOML = """\
name = "dam"
[time]
end = 1
output_interval = 0.01
[particles]
spacing = 0.01
[tank]
length = 1.0
height = 0.5
[[fluid]]
min = [0, 0]
max = [0.4, 0.3]
"""


def case(**patch):
    """MINIMAL with dotted-key patches, e.g. case(**{"solver.pressure": "gs"})."""
    d = copy.deepcopy(MINIMAL)
    for key, value in patch.items():
        *head, last = key.split(".")
        node = d
        for k in head:
            node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
        node[int(last) if last.isdigit() else last] = value
    return d


def error(d, **kw) -> str:
    with pytest.raises(CaseError) as ei:
        case_from_dict(d, **kw)
    msg = str(ei.value)
    assert "\n" not in msg and "\r" not in msg, msg
    return msg


@pytest.fixture
def case_file(tmp_path):
    p = tmp_path / "dam.toml"
    p.write_text(MINIMAL_TOML)
    return p


def test_minimal_case_defaults():
    c = case_from_dict(MINIMAL)
    assert isinstance(c, Case)
    assert c.time.end == 1.0 and isinstance(c.time.end, float)
    assert c.time.cfl == 0.2 and c.time.dt_max == 1e-3
    assert c.time.viscous_number == 0.125 and c.time.force_number == 0.25
    assert c.particles.support_ratio == 2.6 and c.particles.max_neighbors == 64
    assert c.fluid[0].min == (0.0, 0.0) and c.fluid[0].max == (0.4, 0.3)
    assert c.fluid_properties.density == 1000.0 and c.fluid_properties.gravity == (0.0, -9.81)
    assert c.fluid_properties.viscosity == 1e-6
    s = c.solver
    assert (s.pressure, s.tolerance, s.max_iterations, s.jacobi_omega) == ("cg", 1e-4, 500, 1.0)
    assert (s.turbulence, s.smagorinsky_constant, s.shifting, s.shifting_model) == ("laminar", 0.2, 0.03, "default_step")
    assert (s.collision_distance, s.collision_restitution) == (0.5, 1.0)
    assert s.kernel_correction is True and s.free_surface_threshold == 1.6 and s.max_shift == 0.2
    assert c.probes == []
    assert c.output.snapshots and c.output.walls and c.output.snapshot_interval == 0.0
    assert c.guards.max_speed == 0.0 and c.guards.max_unconverged_steps == 20
    assert effective_snapshot_interval(c) == 0.01
    assert effective_max_speed(c) == pytest.approx(10 * math.sqrt(2 * 9.81 * 0.5))
    assert support_radius(c) == pytest.approx(0.026)


def test_load_file(case_file):
    c = load_case(case_file)
    assert c.name == "dam" and c.tank.length == 1.0


def test_probes_tagged_union():
    c = case_from_dict(case(probes=[
        {"kind": "pressure", "name": "P1", "position": [1.0, 0.1]},
        {"kind": "wave_gauge", "name": "h_1", "x": 0.5},
        {"kind": "front", "name": "front"},
    ]))
    assert isinstance(c.probes[0], PressureProbe) and c.probes[0].position == (1.0, 0.1)
    assert isinstance(c.probes[1], WaveGauge) and c.probes[1].x == 0.5
    assert isinstance(c.probes[2], FrontProbe) and c.probes[2].direction == "+x"


@pytest.mark.parametrize("d, expect", [
    (case(initial_surface={"mode": 1, "wave": 2}), "initial_surface.wave = 2: unknown key"),
    (case(foo=1), "foo = 1: unknown key"),
    (case(**{"time.ends": 2}), "time.ends = 2: unknown key"),
    (case(**{"solver.presure": "cg"}), "solver.presure"),
    (case(**{"fluid.0.color": "blue"}), 'fluid[0].color = "blue"'),
    (case(probes=[{"kind": "front", "name": "f", "x": 1}]), "probes[0].x = 1: unknown key"),
])
def test_unknown_keys(d, expect):
    msg = error(d, source="cases/x.toml")
    assert msg.startswith("cases/x.toml: ") and expect in msg and "unknown key" in msg


@pytest.mark.parametrize("d, expect", [
    (case(**{"time.end": "x"}), 'time.end = "x": expected float, got str'),
    (case(**{"solver.kernel_correction": 1}), "solver.kernel_correction = 1: expected bool"),
    (case(**{"time.end": True}), "time.end = true: expected float, got bool"),
    (case(**{"particles.max_neighbors": 64.0}), "particles.max_neighbors = 64.0: expected int"),
    (case(**{"particles.max_neighbors": 8}), "particles.max_neighbors = 8: expected int >= 16"),
    (case(**{"time.end": -1}), "time.end = -1: expected float > 0"),
    (case(**{"time.cfl": 1.5}), "time.cfl = 1.5"),
    (case(**{"solver.tolerance": 1}), "solver.tolerance = 1"),
    (case(**{"fluid.0.min": [0, 0, 0]}), "fluid[0].min = [0, 0, 0]: expected array of length 2"),
    (case(**{"fluid.0.min": [0, "a"]}), 'fluid[0].min[1] = "a"'),
    (case(fluid=[]), "fluid = []: expected array of length >= 1"),
    (case(time=3), "time = 3: expected table"),
    (case(**{"time.end": math.inf}), "time.end = inf: must be finite"),
    (case(**{"fluid_properties.gravity": [math.nan, 0]}), "fluid_properties.gravity[0] = nan"),
])
def test_wrong_types_and_ranges(d, expect):
    assert expect in error(d)


def test_missing_required():
    d = case()
    del d["time"]["end"]
    assert "time.end: missing required key" in error(d)
    d = case()
    del d["tank"]
    assert "tank: missing required key" in error(d)


def test_bad_enum():
    msg = error(case(**{"solver.pressure": "gs"}), source="cases/x.toml")
    assert msg == 'cases/x.toml: solver.pressure = "gs": expected one of "jacobi", "cg"'
    msg = error(case(probes=[{"kind": "thermometer", "name": "t"}]))
    assert ('probes[0].kind = "thermometer": '
            'expected one of "pressure", "wave_gauge", "front"') in msg
    assert 'probes[0].direction = "up"' in error(
        case(probes=[{"kind": "front", "name": "f", "direction": "up"}]))


@pytest.mark.parametrize("patch, expect", [
    ({"fluid.0.max": [1.2, 0.3]}, "fluid[0].max = [1.2, 0.3]: outside the tank (0..1.0, 0..0.5)"),
    ({"fluid.0.min": [-0.1, 0.0]}, "fluid[0].min = [-0.1, 0.0]: outside the tank"),
    ({"fluid.0.max": [0.4, 0.6]}, "fluid[0].max = [0.4, 0.6]: outside the tank"),
    ({"fluid.0.min": [0.2, 0.0], "fluid.0.max": [0.1, 0.0]},
     "fluid[0].max = [0.1, 0.0]: must be greater than min [0.2, 0.0]"),
    ({"fluid.0.min": [0.1, 0.1], "fluid.0.max": [0.1, 0.3]}, "fluid[0].max = [0.1, 0.3]: must be"),
    ({"fluid.0.max": [0.005, 0.3]}, "smaller than one particle spacing"),
    ({"particles.spacing": 0.5},
     "particles.spacing = 0.5: too coarse for tank 1.0 x 0.5 m (need at least 4 spacings across)"),
    ({"time.output_interval": 2.0}, "time.output_interval = 2.0: must not exceed time.end"),
    ({"output.snapshot_interval": -1.0}, "output.snapshot_interval = -1.0"),
])
def test_semantic_checks(patch, expect):
    assert expect in error(case(**patch))


@pytest.mark.parametrize("probes, expect", [
    ([{"kind": "front", "name": ""}], 'probes[0].name = "": must match'),
    ([{"kind": "front", "name": "a b"}], 'probes[0].name = "a b": must match'),
    ([{"kind": "front", "name": "1a"}], 'probes[0].name = "1a"'),
    ([{"kind": "front", "name": "f"}, {"kind": "wave_gauge", "name": "f", "x": 0.1}],
     'probes[1].name = "f": duplicate probe name'),
    ([{"kind": "pressure", "name": "p", "position": [1.1, 0.0]}],
     "probes[0].position = [1.1, 0.0]: outside the tank"),
    ([{"kind": "wave_gauge", "name": "g", "x": -0.5}], "probes[0].x = -0.5: outside the tank"),
])
def test_probe_checks(probes, expect):
    assert expect in error(case(probes=probes))


def test_probe_on_boundary_is_fine():
    c = case_from_dict(case(probes=[{"kind": "pressure", "name": "p", "position": [1.0, 0.5]},
                                    {"kind": "wave_gauge", "name": "g", "x": 0}]))
    assert c.probes[1].x == 0.0


def test_zero_gravity_allowed():
    c = case_from_dict(case(**{"fluid_properties.gravity": [0, 0]}))
    assert c.fluid_properties.gravity == (0.0, 0.0)


def test_overrides(case_file):
    c = load_case(case_file, ["solver.pressure=jacobi", "particles.spacing=0.02",
                              "fluid[0].max=[0.1,0.2]", "fluid.0.min=[0.05, 0]",
                              "output.walls=false", "name=my case", "time.end = 2"])
    assert c.solver.pressure == "jacobi"
    assert c.particles.spacing == 0.02
    assert c.fluid[0].max == (0.1, 0.2) and c.fluid[0].min == (0.05, 0.0)
    assert c.output.walls is False and c.name == "my case" and c.time.end == 2.0


def test_override_appends_table(case_file):
    c = load_case(case_file, ["probes[0].kind=front", "probes[0].name=tip",
                              "fluid[1].min=[0.6,0]", "fluid[1].max=[0.9,0.1]"])
    assert c.probes == [FrontProbe(name="tip")] and len(c.fluid) == 2


@pytest.mark.parametrize("item, expect", [
    ("solver.presure=cg", '"solver.presure"'),
    ("time.foo.bar=1", '"time.foo"'),
    ("initial_surface.wave=1", '"initial_surface.wave"'),
    ("fluid[5].min=[0,0]", "index 5 out of range (fluid has 1 entries"),
    ("time.end.x=1", "unknown key \"time.end.x\""),
    ("solver", "expected KEY=VALUE"),
    ("solver..x=1", "not a valid dotted key"),
])
def test_override_errors(case_file, item, expect):
    with pytest.raises(CaseError) as ei:
        load_case(case_file, [item])
    msg = str(ei.value)
    assert msg.startswith(str(case_file)) and expect in msg and "\n" not in msg


def test_override_value_validated(case_file):
    with pytest.raises(CaseError, match=r"particles\.spacing = \"abc\": expected float"):
        load_case(case_file, ["particles.spacing=abc"])


def test_toml_syntax_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[time]\nend = 1\noutput_interval = = 2\n")
    with pytest.raises(CaseError) as ei:
        load_case(p)
    msg = str(ei.value)
    assert str(p) in msg and "line 3" in msg and "\n" not in msg


def test_missing_file(tmp_path):
    with pytest.raises(CaseError, match="nope.toml: cannot read"):
        load_case(tmp_path / "nope.toml")


def test_round_trip(tmp_path):
    d = case(name='tricky "name"\n\ttab', description="ünïcode",
             probes=[{"kind": "pressure", "name": "P1", "position": [1.0, 0.1]},
                     {"kind": "wave_gauge", "name": "g", "x": 0.5},
                     {"kind": "front", "name": "f", "direction": "-x"}],
             fluid=[{"min": [0, 0], "max": [0.4, 0.3]}, {"min": [0.6, 0], "max": [1.0, 0.1]}],
             **{"solver.pressure": "jacobi", "fluid_properties.viscosity": 1e-6,
                "guards.max_speed": 12.5, "output.walls": False})
    c = case_from_dict(d)
    text = dump_toml(c)
    p = tmp_path / "rt.toml"
    p.write_text(text, encoding="utf-8")
    assert load_case(p) == c
    assert case_to_dict(load_case(p)) == case_to_dict(c)
    c0 = case_from_dict(MINIMAL)
    assert case_from_dict(__import__("tomllib").loads(dump_toml(c0))) == c0


def test_motion_table(tmp_path):
    d = case(motion={"kind": "sine", "amplitude": 0.01, "period": 1.4, "ramp": 0.5})
    c = case_from_dict(d)
    assert c.motion.kind == "sine" and c.motion.frame == "inertial"
    table = tmp_path / "x.csv"
    table.write_text("# t, x\n0,0\n1,0.01\n2,0\n")
    c2 = case_from_dict(case(motion={"kind": "table", "table": str(table)}))
    assert c2.motion.table == str(table)
    with pytest.raises(CaseError) as ei:
        case_from_dict(case(motion={"kind": "table", "table": str(tmp_path / "missing.csv")}))
    assert "motion.table" in str(ei.value)
    with pytest.raises(CaseError) as ei:
        case_from_dict(case(motion={"kind": "table"}))
    assert "motion.table" in str(ei.value)


def test_default_snapshot_cadence_about_a_hundred_a_run():
    from conftest import make_case

    """snapshot_interval = 0: the shortest whole number of output intervals giving at most about 100
    snapshots (a 3 s run with outputs every 5 ms writes 101, not 601); a short run: every output."""
    c = make_case(time={"end": 3.0, "output_interval": 0.005})
    assert effective_snapshot_interval(c) == pytest.approx(0.03)
    assert effective_snapshot_interval(make_case(time={"end": 0.1, "output_interval": 0.01})) == pytest.approx(0.01)
    assert effective_snapshot_interval(make_case(time={"end": 3.0, "output_interval": 0.005},
                                                 output={"snapshot_interval": 0.5})) == 0.5


def test_auto_preconditioner_by_device():
    """"auto": multigrid from 10,000 fluid particles on the CPU, from 120,000 on CUDA (where a V-cycle
    iteration's launches cost more than a hundred diagonal iterations below that: measured on an H100)."""
    from warpsph.config import resolve_preconditioner

    assert resolve_preconditioner("auto", 9_999) == "jacobi" and resolve_preconditioner("auto", 10_000) == "multigrid"
    assert resolve_preconditioner("auto", 100_000, cuda=True) == "jacobi"
    assert resolve_preconditioner("auto", 120_000, cuda=True) == "multigrid"
    assert resolve_preconditioner("multigrid", 100, cuda=True) == "multigrid"

"""Tests for warpsph.io: VTU/PVD writers and readers, probe CSV, atomic JSON."""

import json
import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from warpsph.io.outputs import ProbeWriter, SnapshotSeries, read_probes, write_json_atomic
from warpsph.io.vtk import PvdWriter, read_vtu, write_vtu


def _sample(n=37, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.random((n, 2))
    data = {
        "pressure": rng.standard_normal(n),                       # float64 scalar
        "density": rng.random(n).astype(np.float32),              # float32 scalar
        "id": np.arange(n, dtype=np.int32),
        "kind": (np.arange(n) % 3).astype(np.uint8),
        "flag": (np.arange(n) % 2 - 1).astype(np.int8),
        "velocity": rng.standard_normal((n, 2)).astype(np.float32),  # 2-vector
        "normal": rng.standard_normal((n, 3)),
    }
    return pts, data


def test_vtu_round_trip(tmp_path):
    pts, data = _sample()
    path = tmp_path / "p.vtu"
    write_vtu(path, pts, data)
    assert not os.path.exists(str(path) + ".tmp")
    p, d = read_vtu(path)
    assert p.shape == (len(pts), 3)
    np.testing.assert_array_equal(p[:, :2], pts)
    np.testing.assert_array_equal(p[:, 2], 0.0)
    assert set(d) == set(data)
    for k in ("pressure", "density", "id", "kind", "flag", "normal"):
        assert d[k].dtype == data[k].dtype
        np.testing.assert_array_equal(d[k], data[k])
    v = d["velocity"]
    assert v.shape == (len(pts), 3) and v.dtype == np.float32
    np.testing.assert_array_equal(v[:, :2], data["velocity"])
    np.testing.assert_array_equal(v[:, 2], 0.0)


def test_vtu_is_valid_xml(tmp_path):
    pts, data = _sample(n=11)
    path = tmp_path / "p.vtu"
    write_vtu(path, pts, data)
    root = ET.parse(path).getroot()
    assert root.get("type") == "UnstructuredGrid"
    assert root.get("header_type") == "UInt64"
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == "11" and piece.get("NumberOfCells") == "11"
    vel = [e for e in piece.findall("PointData/DataArray") if e.get("Name") == "velocity"][0]
    assert vel.get("NumberOfComponents") == "3" and vel.get("format") == "binary"
    types = [e for e in piece.findall("Cells/DataArray") if e.get("Name") == "types"][0]
    assert types.get("type") == "UInt8"


def test_vtu_3d_points_and_empty(tmp_path):
    pts = np.arange(12, dtype=np.float32).reshape(4, 3)
    write_vtu(tmp_path / "a.vtu", pts, {})
    p, d = read_vtu(tmp_path / "a.vtu")
    assert p.dtype == np.float32 and d == {}
    np.testing.assert_array_equal(p, pts)
    write_vtu(tmp_path / "e.vtu", np.zeros((0, 2)), {"x": np.zeros(0)})
    p, d = read_vtu(tmp_path / "e.vtu")
    assert p.shape == (0, 3) and d["x"].shape == (0,)


def test_vtu_refuses_nonfinite(tmp_path):
    pts, data = _sample(n=5)
    data["pressure"][2] = np.nan
    with pytest.raises(ValueError, match="pressure"):
        write_vtu(tmp_path / "bad.vtu", pts, data)
    assert not os.path.exists(tmp_path / "bad.vtu")
    pts2 = pts.copy()
    pts2[0, 0] = np.inf
    with pytest.raises(ValueError):
        write_vtu(tmp_path / "bad.vtu", pts2, {})
    write_vtu(tmp_path / "ok.vtu", pts, data, allow_nonfinite=True)
    _, d = read_vtu(tmp_path / "ok.vtu")
    assert np.isnan(d["pressure"][2])


def test_vtu_bad_shape(tmp_path):
    with pytest.raises(ValueError):
        write_vtu(tmp_path / "x.vtu", np.zeros((3, 2)), {"a": np.zeros(4)})
    with pytest.raises(ValueError):
        write_vtu(tmp_path / "x.vtu", np.zeros((3, 4)), {})


def test_pvd_lists_all_steps(tmp_path):
    pvd = PvdWriter(tmp_path / "run.pvd")
    for i in range(4):
        pvd.add(0.1 * i, f"snapshots/f_{i:05d}.vtu", part=0)
        pvd.add(0.1 * i, f"snapshots/w_{i:05d}.vtu", part=1)
        ds = ET.parse(tmp_path / "run.pvd").getroot().findall("Collection/DataSet")  # valid after each add
        assert len(ds) == 2 * (i + 1)
    ds = ET.parse(tmp_path / "run.pvd").getroot().findall("Collection/DataSet")
    assert [float(e.get("timestep")) for e in ds[::2]] == [0.1 * i for i in range(4)]
    assert [e.get("part") for e in ds[:2]] == ["0", "1"]
    assert not os.path.exists(str(tmp_path / "run.pvd") + ".tmp")
    resumed = PvdWriter(tmp_path / "run.pvd", resume_time=0.15)
    assert len(resumed.entries) == 4


def test_snapshot_series(tmp_path):
    series = SnapshotSeries(tmp_path)
    pts, data = _sample(n=8)
    for i in range(3):
        series.write(i, 0.5 * i, pts, data, part_name="fluid")
        series.write(i, 0.5 * i, pts[:3], {}, part_name="walls")
    assert (tmp_path / "snapshots" / "particles_walls_00002.vtu").exists()
    ds = ET.parse(tmp_path / "particles.pvd").getroot().findall("Collection/DataSet")
    assert len(ds) == 6
    assert ds[0].get("file") == "snapshots/particles_fluid_00000.vtu" and ds[0].get("part") == "0"
    assert ds[1].get("file") == "snapshots/particles_walls_00000.vtu" and ds[1].get("part") == "1"
    for e in ds:
        p, _ = read_vtu(tmp_path / e.get("file"))
        assert len(p) in (8, 3)
    again = SnapshotSeries(tmp_path, resume_time=0.5)
    assert again.parts == {"fluid": 0, "walls": 1} and len(again.pvd.entries) == 4


def test_probe_writer(tmp_path):
    path = tmp_path / "probes.csv"
    with ProbeWriter(path, ["p_left", "h_mid"], ["Pa", "m"]) as pw:
        pw.write(0.0, [1.5, 0.25])
        pw.write(0.01, [float("nan"), 0.125])
        pw.write(0.02, np.array([3.0, 1e-7], dtype=np.float32))
    lines = path.read_text().splitlines()
    assert lines[0] == "t,p_left,h_mid"
    assert lines[2].split(",")[1] == "nan"
    meta = json.loads((tmp_path / "probes.meta.json").read_text())
    assert meta == {"t": "s", "p_left": "Pa", "h_mid": "m"}
    cols = read_probes(path)
    assert list(cols) == ["t", "p_left", "h_mid"]
    np.testing.assert_array_equal(cols["t"], [0.0, 0.01, 0.02])
    assert cols["p_left"][0] == 1.5 and math.isnan(cols["p_left"][1])
    assert np.float32(cols["h_mid"][2]) == np.float32(1e-7)  # %.9g round-trips float32


def test_probe_append_truncates(tmp_path):
    path = tmp_path / "probes.csv"
    with ProbeWriter(path, ["a"], ["m"]) as pw:
        for i in range(5):
            pw.write(0.1 * i, [float(i)])
    with open(path, "a") as f:
        f.write("0.5,9")  # partial line left by a kill
    with ProbeWriter(path, ["a"], ["m"], append=True, t_resume=0.2) as pw:
        pw.write(0.25, [42.0])
    cols = read_probes(path)
    np.testing.assert_array_equal(cols["t"], [0.0, 0.1, 0.2, 0.25])
    np.testing.assert_array_equal(cols["a"], [0.0, 1.0, 2.0, 42.0])
    with pytest.raises(ValueError, match="header"):
        ProbeWriter(path, ["b"], ["m"], append=True)


def test_probe_bad_names(tmp_path):
    with pytest.raises(ValueError):
        ProbeWriter(tmp_path / "p.csv", ["a,b"], ["m"])
    with pytest.raises(ValueError):
        ProbeWriter(tmp_path / "p.csv", ["a", "a"], ["m", "m"])
    with pytest.raises(ValueError):
        ProbeWriter(tmp_path / "p.csv", ["a"], [])


def test_write_json_atomic(tmp_path):
    path = tmp_path / "summary.json"
    obj = {"z": 1, "a": [1.0, 2.0], "n": np.int64(3), "arr": np.arange(3)}
    write_json_atomic(path, obj)
    assert not os.path.exists(str(path) + ".tmp")
    assert os.listdir(tmp_path) == ["summary.json"]
    back = json.loads(path.read_text())
    assert list(back) == ["z", "a", "n", "arr"] and back["arr"] == [0, 1, 2]
    assert path.read_text().startswith('{\n  "z"')

"""benchmarks/dt_sweep.py: the shipped cases at several steps, one record a run, a bad override refused."""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the project root

from benchmarks import dt_sweep  # noqa: E402


def test_dt_sweep_records_each_run_and_skips_those_done(tmp_path, capsys):
    out, work = tmp_path / "sweep.jsonl", tmp_path / "runs"
    args = ["--cases", "cases/still_tank.toml", "--cfls", "0.2", "0.4", "--end", "0.05", "--out", str(out),
            "--work", str(work)]
    assert dt_sweep.main(args) == 0
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert sorted(r["cfl"] for r in rows) == [0.2, 0.4]
    assert all(r["status"] == "completed" and r["t_reached"] >= 0.05 - 1e-9 and r["steps"] > 0 for r in rows)
    assert "2 of 2 runs completed" in capsys.readouterr().out
    assert dt_sweep.main(args) == 0  # again: nothing run, the same two rows
    assert len(out.read_text().splitlines()) == 2


def test_dt_sweep_refuses_a_bad_override(tmp_path, capsys):
    assert dt_sweep.main(["--cases", "cases/still_tank.toml", "--set", "time.cfl=-1", "--out",
                          str(tmp_path / "x.jsonl")]) == 2
    assert "time.cfl" in capsys.readouterr().err
    assert dt_sweep.main(["--cases", "cases/still_tank.toml", "--end", "0.01", "--out", str(tmp_path / "x.jsonl")]) == 2
    assert "time.output_interval" in capsys.readouterr().err
    assert not (tmp_path / "x.jsonl").exists()

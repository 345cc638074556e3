"""The peers' driver (benchmarks/peers): a tiny SPlisHSPlasH dam break, when the extra is installed
(``pip install -e ".[peers]"``); skipped otherwise."""

import importlib.util
import math

import pytest

pytestmark = pytest.mark.skipif(importlib.util.find_spec("pysplishsplash") is None,
                                reason="pysplishsplash not installed (the peers extra)")


def test_splishsplash_dam_break_record():
    from benchmarks.peers import splishsplash

    rec = splishsplash.run("dfsph", ratio=10, end=0.06, max_error=0.1, threads=1)
    assert rec["status"] == "completed", rec.get("stderr_tail")
    assert rec["particles"]["fluid"] > 150 and rec["steps"] > 5 and rec["wall_s"] > 0
    t, front = rec["t"], rec["front"]
    assert len(t) == len(front) >= 5
    assert 0.9 * 0.146 < front[0] < 1.1 * 0.146  # the column's edge (its seeding stops short of a by up to dx)
    assert front[-1] > front[0]  # the column collapses and the front moves out
    assert math.isnan(rec["ko_front_error"]["mean_abs"])  # 0.06 s does not reach K&O's T = 3

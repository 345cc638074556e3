"""Shared fixtures: Warp on the CPU, small cases built from dicts."""

import copy
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data")  # the reference data, with their sources (data/README.md)


def _warp():
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    wp.init()
    return wp


@pytest.fixture(scope="session")
def wp():
    return _warp()


def cuda_available() -> bool:
    try:
        return _warp().is_cuda_available()
    except Exception:  # noqa: BLE001 - no Warp build for CUDA here
        return False


BASE_CASE = {
    "name": "test",
    "time": {"end": 0.1, "output_interval": 0.05},
    "particles": {"spacing": 0.025},
    "tank": {"length": 0.8, "height": 0.4},
    "fluid": [{"min": [0.0, 0.0], "max": [0.8, 0.3]}],
    "output": {"snapshots": False},
}


def make_case(**tables):
    """A Case from BASE_CASE with whole tables replaced or merged: make_case(solver={"pressure": "jacobi"})."""
    from warpsph.config import case_from_dict

    d = copy.deepcopy(BASE_CASE)
    for key, value in tables.items():
        if isinstance(value, dict) and isinstance(d.get(key), dict):
            d[key].update(value)
        else:
            d[key] = value
    return case_from_dict(d)


@pytest.fixture
def case_factory():
    return make_case

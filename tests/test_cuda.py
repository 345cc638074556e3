"""The same case on cuda and on cpu gives the same physics (skipped without a CUDA device)."""

import numpy as np
import pytest

from conftest import cuda_available, make_case

pytestmark = pytest.mark.cuda


@pytest.mark.skipif(not cuda_available(), reason="no CUDA device")
@pytest.mark.parametrize("preconditioner", ["jacobi", "multigrid"])
def test_cuda_matches_cpu(wp, preconditioner):
    """Both preconditioners (multigrid: tile sums, capture_if and the one-thread coarsest solve in the
    captured step on CUDA) and CUDA's slot-major lists give the CPU's physics."""
    from warpsph.simulation import Simulation

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.2, 0.3]}], solver={"preconditioner": preconditioner},
                     probes=[{"name": "front", "kind": "front"},
                             {"name": "p", "kind": "pressure", "position": [0.0, 0.05]}])
    out = {}
    for device in ("cpu", "cuda"):
        sim = Simulation(case, device)
        sim.advance(0.05)
        out[device] = sim.probe_values()
    # float32 sums in another order: agreement to 1e-3 of the value (measured on an H100: 1e-4)
    assert out["cuda"]["front"] == pytest.approx(out["cpu"]["front"], rel=1e-3)
    assert out["cuda"]["p"] == pytest.approx(out["cpu"]["p"], rel=1e-3)
    assert np.isfinite(out["cuda"]["p"])

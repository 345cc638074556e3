"""The step runs without the host: chunks of steps whose inputs (dt, the tank's states) go to the
device once, and whose PPE log comes back once. Warp 1.19 records a capture on the CPU too and
replays it without Python: replaying the captured step must give the plain step's numbers bit for
bit (a host value read or written inside the step would be frozen into the capture and differ)."""

import hashlib

import numpy as np

from conftest import make_case

# a tank that starts swaying at once: the PPE works every step, and the tank's state changes each step
SWAY = {"kind": "sine", "amplitude": 0.01, "period": 0.8}


def _run(use_graph: bool, frame: str = "inertial", preconditioner: str = "auto"):
    from warpsph.simulation import Simulation

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.2]}], motion={**SWAY, "frame": frame},
                     particles={"spacing": 0.04}, solver={"preconditioner": preconditioner})
    sim = Simulation(case, "cpu")
    sim.stepper.use_graph = use_graph
    sim.advance(0.013)  # a chunk of 10 and a shorter last chunk of another dt
    sim.advance(0.03)
    d = sim.state.numpy()
    digest = hashlib.sha1(b"".join(d[k].tobytes() for k in ("x", "v", "p"))).hexdigest()
    return digest, list(sim.ppe_iterations), sim.state.step, sim.state.t


def test_captured_step_matches_plain_step_bit_for_bit(wp):
    plain, captured = _run(False), _run(True)
    assert plain[2] > 10 and sum(plain[1]) > 0  # several chunks, and the PPE iterated
    assert captured == plain


def test_captured_step_with_multigrid(wp):
    """The V-cycle (conditional first cycle, set-up once a step) replays as captured, bit for bit."""
    plain, captured = _run(False, preconditioner="multigrid"), _run(True, preconditioner="multigrid")
    assert sum(plain[1]) > 0 and captured == plain


def test_captured_step_in_the_tank_frame(wp):
    assert _run(True, "tank") == _run(False, "tank")


def test_chunk_log_counts_each_step(wp):
    """The log read after a chunk gives each step's iterations, as solving step by step does."""
    from warpsph.simulation import Simulation

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.2, 0.3]}], particles={"spacing": 0.04})
    a, b = Simulation(case, "cpu"), Simulation(case, "cpu")
    dt = 5e-4
    steps = []
    for _ in range(4):
        a.stepper.step(a.state, dt)
        steps.append(a.stepper.pressure_iterations)
    b.stepper.begin_chunk(dt)
    b.stepper.run_steps(b.state, 4)
    its, ok = b.stepper.chunk_log(4)
    assert its == steps and all(ok) and sum(its) > 0
    assert np.array_equal(a.state.p.numpy(), b.state.p.numpy())


def test_slot_major_neighbour_lists_give_the_same_step(wp):
    """The GPU's neighbour layout (slot k of every particle together) gives the CPU layout's numbers
    bit for bit: the same pairs summed in the same order, only stored elsewhere."""
    from warpsph.simulation import Simulation

    out = {}
    for layout in ("particle", "slot"):
        case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.2]}], motion=SWAY,
                         particles={"spacing": 0.04, "neighbor_layout": layout})
        sim = Simulation(case, "cpu")
        assert sim.model.neighbor_layout == layout
        sim.advance(0.02)
        d = sim.state.numpy()
        from warpsph.solver import readback

        table = readback.neighbor_table(sim.solver)
        count = sim.solver.nbr_count.numpy()
        lists = [sorted(table[i, :count[i]]) for i in range(sim.model.n)]
        out[layout] = (b"".join(d[k].tobytes() for k in ("x", "v", "p")), list(sim.ppe_iterations), lists)
    assert sum(out["slot"][1]) > 0 and out["slot"] == out["particle"]


def test_step_from_one_state_into_another(wp):
    """newton's form, step(state_in, state_out, control): stepping from a State into another one gives
    what stepping it in place gives, bit for bit, and leaves state_in as it was; a Control other than
    the solver's own is refused (its arrays are bound into the solver at set-up)."""
    import pytest

    from warpsph.control import Control
    from warpsph.simulation import Simulation

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.2, 0.3]}], particles={"spacing": 0.04})
    a, b = Simulation(case, "cpu"), Simulation(case, "cpu")
    dt = 5e-4
    a.stepper.step(a.state, dt)  # in place
    before = b.state.numpy()
    out = b.model.state()
    b.control.begin_chunk(dt)
    b.solver.step(b.state, out, b.control)
    for k in ("x", "v", "p"):
        assert np.array_equal(out.numpy()[k], a.state.numpy()[k]), k
        assert np.array_equal(b.state.numpy()[k], before[k]), k
    with pytest.raises(ValueError, match="Control it was built with"):
        b.solver.step(b.state, b.state, Control(b.device))

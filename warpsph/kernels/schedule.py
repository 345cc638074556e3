"""A chunk of steps on the device: the step counter, the tank's states by step, the PPE log.

The runner writes a chunk's worth of inputs once (dt, the tank's state at the end of each step) and
reads the log once after it; the steps in between read and write only device memory, so that they
can run as one captured CUDA graph replayed step after step. ``counter[0]`` is the step's index in
the chunk: ``select_tank_state`` reads it at the start of a step, ``record_solve`` files each PPE
solve under it, ``next_step`` advances it at the end.
"""

import warp as wp

from .boundary import TANK_ACCELERATION, TANK_DISPLACEMENT, TANK_SLOTS, TANK_VELOCITY

wp.set_module_options({"enable_backward": False})

# the PPE log, (LOG_SLOTS * steps,) int32: a step's entries at LOG_SLOTS * k + slot
LOG_ITERATIONS = wp.constant(0)  # its solves' iterations, summed
LOG_UNCONVERGED = wp.constant(1)  # its solves that stopped above the tolerance
LOG_SLOTS = wp.constant(2)


@wp.kernel
def select_tank_state(
    counter: wp.array(dtype=wp.int32),
    schedule: wp.array(dtype=wp.vec2),
    # outputs
    tank: wp.array(dtype=wp.vec2),
):
    """One thread: tank (3,) = the coming step's displacement [m], velocity [m/s], acceleration
    [m/s^2] (slots boundary.TANK_*) from schedule, shape (TANK_SLOTS * steps,), TANK_SLOTS entries a
    step (x components; y = 0)."""
    k = counter[0]
    tank[TANK_DISPLACEMENT] = schedule[TANK_SLOTS * k + TANK_DISPLACEMENT]
    tank[TANK_VELOCITY] = schedule[TANK_SLOTS * k + TANK_VELOCITY]
    tank[TANK_ACCELERATION] = schedule[TANK_SLOTS * k + TANK_ACCELERATION]


@wp.kernel
def record_solve(
    scalars: wp.array(dtype=float),
    counter: wp.array(dtype=wp.int32),
    count_slot: int,
    residual_slot: int,
    target_slot: int,
    # outputs
    log: wp.array(dtype=wp.int32),
):
    """One thread, after a PPE solve: the step's LOG_ITERATIONS += its iterations (scalars[count_slot]),
    its LOG_UNCONVERGED += 1 if it stopped above the tolerance (scalars[residual_slot] >
    scalars[target_slot]), the step k = counter[0]. log: shape (LOG_SLOTS * steps,)."""
    k = LOG_SLOTS * counter[0]
    log[k + LOG_ITERATIONS] = log[k + LOG_ITERATIONS] + int(scalars[count_slot])
    if scalars[residual_slot] > scalars[target_slot]:
        log[k + LOG_UNCONVERGED] = log[k + LOG_UNCONVERGED] + 1


@wp.kernel
def next_step(counter: wp.array(dtype=wp.int32)):
    """One thread, the last launch of a step: counter[0] += 1."""
    counter[0] = counter[0] + 1

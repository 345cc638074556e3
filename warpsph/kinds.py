"""The particle kinds, one source for the builder (numpy) and the kernels (``kernels/common.py``
makes Warp constants of them). Stored per particle as int32; particles are ordered
[fluid | wall | dummy]."""

FLUID, WALL, DUMMY = 0, 1, 2

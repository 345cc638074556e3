"""Warp kernels of the ISPH step, one module per stage.

Every module sets ``enable_backward=False``: warpsph needs no gradients, and skipping the adjoint code
halves compile times.
"""

"""warpsph: incompressible SPH (ISPH) for liquid sloshing in moving tanks, on NVIDIA Warp.

Public API: ``load_case`` (a TOML case file -> Case), ``Simulation`` (build, advance, read probes and
particles), ``Run`` (a simulation writing its outputs), ``CaseError`` and ``Unstable``.
"""

__version__ = "0.1.0"

from .config import CaseError, load_case  # noqa: E402

__all__ = ["CaseError", "Run", "Simulation", "Unstable", "load_case", "__version__"]


def __getattr__(name):  # Warp is imported only when a simulation is wanted
    if name in ("Simulation", "Run", "Unstable"):
        from . import runner

        return getattr(runner, name)
    raise AttributeError(name)

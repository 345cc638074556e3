"""The ISPH time step and its pressure solvers."""

from .isph import ISPHSolver
from .pressure import PRESSURE_SOLVERS, PressureSolver

__all__ = ["ISPHSolver", "PRESSURE_SOLVERS", "PressureSolver"]

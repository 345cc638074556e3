"""``warpsph chart accuracy|stability``: speed against accuracy, and stability where methods fail.

accuracy.py and stability.py hold each study's matrix of runs and its measures (metrics.py the
measures themselves, runs.py the reading of a run's folder); pool.py runs a matrix, N ``warpsph run``
processes at a time, one JSON record per run; plots.py (matplotlib) and tables.py (markdown) draw
from the records alone; command.py is the command. Only the worker processes import Warp.
"""

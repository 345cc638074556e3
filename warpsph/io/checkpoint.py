"""Checkpoints: every evolving array and scalar of a run, in one .npz written atomically.

No Warp here: the runner hands host arrays in and takes them back out.
"""

from __future__ import annotations

import os

import numpy as np

FORMAT = 1


def save_checkpoint(path, arrays: dict, scalars: dict) -> None:
    """Write ``path`` (an .npz) whole or not at all: to path.tmp.npz, then os.replace."""
    tmp = str(path) + ".tmp.npz"
    payload = {f"a_{k}": np.asarray(v) for k, v in arrays.items()}
    payload.update({f"s_{k}": np.asarray(v) for k, v in scalars.items()})
    payload["format"] = np.asarray(FORMAT)
    np.savez(tmp, **payload)
    os.replace(tmp, path)


def load_checkpoint(path) -> tuple[dict, dict]:
    """(arrays, scalars) as written by save_checkpoint; scalars come back as Python numbers or lists."""
    with np.load(path) as data:
        if int(data["format"]) != FORMAT:
            raise ValueError(f"{path}: checkpoint format {int(data['format'])}, expected {FORMAT}")
        arrays = {k[2:]: data[k] for k in data.files if k.startswith("a_")}
        scalars = {k[2:]: data[k].tolist() for k in data.files if k.startswith("s_")}
    return arrays, scalars

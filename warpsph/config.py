"""Case files: typed TOML schema, ``--set`` overrides, validation with key-naming errors.

A case is a TOML file (SI units throughout) validated into the msgspec Structs of schema.py; reading,
overrides and the key-naming checks are case_file.py, the README's reference table case_reference.py.
This module gathers them (``from warpsph.config import load_case, Case, ...``). No Warp here.
"""

from .case_file import *  # noqa: F401,F403
from .case_file import case_from_dict, case_to_dict, dump_toml, load_case, tomllib  # noqa: F401
from .schema import *  # noqa: F401,F403


def reference_table() -> str:
    """The README's case file reference (case_reference.reference_table; imported here on use, so
    that ``python -m warpsph.case_reference`` runs it as a fresh module)."""
    from .case_reference import reference_table as table

    return table()

"""``python -m warpsph.case_reference``: print the case file reference (the README's table), generated
from the schema's descriptions in config.py."""

import sys

from .config import reference_table

if __name__ == "__main__":
    sys.stdout.write(reference_table())

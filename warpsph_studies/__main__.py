"""``python -m warpsph_studies study|chart ...`` (see cli.py)."""

from .cli import main

raise SystemExit(main())

"""The reference data travel with the project: every data file the repository names exists in data/,
parses as numbers, and data/README.md gives its source."""

import os
import re
import subprocess

import numpy as np

from conftest import DATA, ROOT


def _named_data_files() -> set[str]:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    if not files:  # not a git checkout: walk the tree
        files = [os.path.relpath(os.path.join(d, f), ROOT) for d, _, fs in os.walk(ROOT) for f in fs]
    names = set()
    for rel in files:
        if not rel.endswith((".py", ".md", ".toml")) or rel.startswith("data/"):
            continue
        with open(os.path.join(ROOT, rel), encoding="utf-8", errors="replace") as f:
            names |= set(re.findall(r"\bdata/([\w.-]+\.csv)", f.read()))
    return names


def test_every_named_data_file_is_in_the_repository():
    named = _named_data_files()
    assert "koshizuka-oka-1996-front.csv" in named  # the dam break's reference is named somewhere
    missing = sorted(n for n in named if not os.path.exists(os.path.join(DATA, n)))
    assert not missing, f"named but not in data/: {missing}"


def test_data_files_parse_and_have_a_source():
    readme = open(os.path.join(DATA, "README.md"), encoding="utf-8").read()
    for name in sorted(os.listdir(DATA)):
        if name.endswith(".csv"):
            with open(os.path.join(DATA, name), encoding="utf-8") as f:
                rows = [line.strip().split(",") for line in f if line.strip() and not line.startswith("#")]
            numbers = np.array([[float(v) for v in r] for r in rows[1:]])  # the first row is the header
            assert numbers.size and np.isfinite(numbers).all(), name
            assert f"`{name}`" in readme, f"{name} has no row in data/README.md"

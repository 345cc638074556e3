"""The package layout: the core (warpsph) is the simulator; the studies (warpsph_studies) build on it.

The core never imports the studies or their dependencies (Dask, matplotlib); nothing in an installed
package reads a git checkout or edits sys.path; the studies' commands reach the core's command line
only through the ``warpsph.commands`` entry point.
"""

import ast
import os
import subprocess
import sys

from conftest import ROOT

STUDY_ONLY = ("warpsph_studies", "distributed", "dask", "matplotlib")


def _sources(package):
    top = os.path.join(ROOT, package)
    for folder, _, files in os.walk(top):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                yield os.path.relpath(path, ROOT), open(path, encoding="utf-8").read()


def _imports(text):
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module


def test_core_never_imports_the_studies():
    bad = [(rel, mod) for rel, text in _sources("warpsph") for mod in _imports(text)
           if mod.split(".")[0] in STUDY_ONLY]
    assert not bad, f"the core imports study-only modules: {bad}"


def test_running_a_case_loads_no_study_module():
    code = ("import sys, warpsph.cli, warpsph.runner, warpsph.simulation; "
            f"print([m for m in sys.modules if m.split('.')[0] in {STUDY_ONLY!r}])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env=dict(os.environ, PYTHONPATH=ROOT), timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


def test_installed_packages_read_no_checkout():
    bad = []
    for package in ("warpsph", "warpsph_studies"):
        for rel, text in _sources(package):
            if "sys.path.insert" in text or "sys.path.append" in text or '"git"' in text:
                bad.append(rel)
    assert not bad, f"sys.path edits or git calls in: {bad}"


def test_the_studies_commands_come_from_the_entry_point(monkeypatch):
    from warpsph import cli

    monkeypatch.setattr(cli, "_plugins", lambda: [])
    choices = cli._parser()._subparsers._group_actions[0].choices
    assert set(choices) == {"run", "check", "view"}
    from warpsph_studies.cli import register

    monkeypatch.setattr(cli, "_plugins", lambda: [register])
    assert {"study", "chart"} <= set(cli._parser()._subparsers._group_actions[0].choices)


def test_without_the_studies_extra_the_core_runs_and_study_says_what_to_install(tmp_path):
    """Dask made unimportable (as on an install with the viewer extra only): `warpsph check` works,
    `warpsph study` stops with one line naming the extra (exit 2), no traceback."""
    code = ("import sys; sys.modules['distributed'] = None; from warpsph.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    env = dict(os.environ, PYTHONPATH=ROOT)
    ok = subprocess.run([sys.executable, "-c", code, "check", os.path.join(ROOT, "cases", "still_tank.toml")],
                        capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert ok.returncode == 0, ok.stderr
    st = subprocess.run([sys.executable, "-c", code, "study", os.path.join(ROOT, "cases", "paper"), "--spacing", "0.05",
                         "--end", "0.1", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")],
                        capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    lines = [x for x in st.stderr.splitlines() if "CUDA" not in x]
    assert st.returncode == 2 and lines == [
        'warpsph: warpsph study needs distributed (the studies extra): python3 -m pip install -e ".[studies]"'], st.stderr

"""Fuzzing the case loader: hundreds of malformed case files, each must end with exit code 2 and one
line naming the problem, never a traceback (issue 7)."""

import copy
import io
import contextlib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from warpsph.cli import main
from warpsph.config import case_from_dict, dump_toml

BASE = {
    "name": "fuzz",
    "time": {"end": 0.1, "output_interval": 0.05},
    "particles": {"spacing": 0.05},
    "tank": {"length": 0.8, "height": 0.4},
    "fluid": [{"min": [0.0, 0.0], "max": [0.4, 0.3]}],
    "solver": {"pressure": "cg", "tolerance": 1e-4},
    "probes": [{"name": "p1", "kind": "pressure", "position": [0.8, 0.1]},
               {"name": "g", "kind": "wave_gauge", "x": 0.2}],
}
BAD_VALUES = ["x", True, False, -1, 0, -0.5, 1e300, [1], [1, 2, 3], {"a": 1}, 2.5, "nan", [], "cg!"]


def _leaves(d, path=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(d, list) and d and isinstance(d[0], dict):
        for i, v in enumerate(d):
            yield from _leaves(v, path + (i,))
    else:
        yield path


LEAVES = list(_leaves(BASE))


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _delete(d, path):
    for k in path[:-1]:
        d = d[k]
    if isinstance(d, dict):
        d.pop(path[-1], None)


mutation = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(LEAVES), st.sampled_from(BAD_VALUES)),
    st.tuples(st.just("delete"), st.sampled_from(LEAVES), st.none()),
    st.tuples(st.just("unknown"), st.sampled_from([(), ("time",), ("solver",), ("fluid", 0), ("probes", 1)]),
              st.sampled_from(["colour", "dt", "Spacing"])),
)


def _text(d):
    """TOML text of a dict whose values may be of any type (msgspec would refuse to dump bad ones)."""
    import json

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(float(v)) if isinstance(v, float) else str(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + "}"
        return json.dumps(str(v))

    lines = []
    for k, v in d.items():
        if not isinstance(v, (dict, list)) or (isinstance(v, list) and not (v and isinstance(v[0], dict))):
            lines.append(f"{k} = {val(v)}")
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {val(x)}" for kk, x in v.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines.append(f"[[{k}]]")
                lines += [f"{kk} = {val(x)}" for kk, x in item.items()]
    return "\n".join(lines) + "\n"


def _run_check(path):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(["check", str(path)])
        except SystemExit as exit_:
            code = exit_.code
    return code, err.getvalue()


def test_base_case_is_valid():
    case_from_dict(BASE)
    assert dump_toml(case_from_dict(BASE))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutations=st.lists(mutation, min_size=1, max_size=3),
       garble=st.one_of(st.none(), st.tuples(st.integers(0, 400), st.sampled_from(["[", "=", "\"", "]]", "\n=", "x ="]))))
def test_malformed_cases_exit_2_with_one_line(tmp_path, wp, mutations, garble):
    d = copy.deepcopy(BASE)
    for kind, path, value in mutations:
        try:
            if kind == "set":
                _set(d, path, value)
            elif kind == "delete":
                _delete(d, path)
            else:
                _set(d, path + ("colour",) if path else ("colour",), 1)
        except (KeyError, IndexError, TypeError):
            pass
    text = _text(d)
    if garble is not None:
        at, junk = garble
        at = min(at, len(text))
        text = text[:at] + junk + text[at:]
    path = tmp_path / "case.toml"
    path.write_text(text)
    code, err = _run_check(path)
    assert "Traceback" not in err
    if code != 0:  # some mutations leave a valid case (a bool where a bool goes): fine
        assert code == 2, err
        lines = [ln for ln in err.splitlines() if ln.strip() and "CUDA" not in ln]
        assert len(lines) == 1, err
        assert str(path.name) in lines[0] or "case.toml" in lines[0]

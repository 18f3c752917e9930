"""The scene-file parser, fuzzed through the command line: random TOML documents, and valid
scenes with one key broken. Every failure is exit 2 with one line ``ssao-ref: error: ...``
(naming the broken key), no traceback, nothing written; a document that parses renders."""

import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ssao_ref.cli import main


# ------------------------------------------------------------------------------ TOML text
def _toml_string(text: str) -> str:
    """A TOML basic string: JSON's escapes, plus DEL (U+007F), which TOML forbids raw and
    JSON leaves as it is."""
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_string(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml_text(doc: dict) -> str:
    """A TOML document for ``doc`` (every table inline: the same data once parsed)."""
    return "".join(f"{_toml_string(k)} = {_toml_value(v)}\n" for k, v in doc.items())


# ------------------------------------------------------------------------------ strategies
KEYS = ["name", "description", "camera", "mesh", "effects", "width", "height", "eye", "target",
        "up", "fov_y_deg", "near", "far", "primitive", "file", "extents", "radius", "size",
        "scale", "rotate_deg", "translate", "subdivisions", "sections", "gbuffer", "hbao",
        "reference", "blur", "layers", "guard_band", "samples", "box", "sphere", "plane"]
keys = st.sampled_from(KEYS) | st.text(min_size=1, max_size=8)
scalars = (
    st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from([0, 1, 2, 3, -1, 0.5, 1e9, "box", "sphere", "plane", "mesh", "heightfield"])
    | st.text(max_size=10)
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4),
    max_leaves=12,
)


documents = st.dictionaries(keys, values, max_size=5)

VALID = {
    "name": "fuzz",
    "camera": {"width": 8, "height": 6, "eye": [0.0, 1.0, 3.0], "target": [0.0, 0.0, 0.0],
               "fov_y_deg": 60.0, "near": 0.1, "far": 50.0},
    "mesh": [
        {"primitive": "box", "extents": [2.0, 0.1, 2.0], "translate": [0.0, -0.05, 0.0]},
        {"primitive": "sphere", "radius": 0.5, "subdivisions": 1, "scale": 1.0,
         "rotate_deg": [0.0, 30.0, 0.0]},
    ],
    "effects": {"gbuffer": {"layers": 1, "guard_band": 0}, "hbao": {"radius": 0.3, "steps": 4},
                "blur": {"radius": 3}},
}


def _paths(node, prefix=()):
    """Every (path, key) in the valid document, path a tuple of keys and list indices."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


PATHS = [p for p in _paths(VALID)]


@st.composite
def broken_scenes(draw):
    """The valid scene with one key replaced by a random value, removed, or joined by an
    unknown key; returns the document and the key the message must name."""
    doc = json.loads(json.dumps(VALID))
    path = draw(st.sampled_from(PATHS))
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    action = draw(st.sampled_from(["replace", "replace", "delete", "unknown"]))
    if action == "replace":
        parent[key] = draw(values)
        named = key
    elif action == "delete":
        del parent[key]
        named = key
    else:
        target = parent[key] if isinstance(parent[key], dict) else parent
        extra = draw(st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=3, max_size=8)
                     .filter(lambda k: k not in KEYS))
        target[extra] = draw(scalars)
        named = extra
    return doc, named, path


# ------------------------------------------------------------------------------ the property
def _run(doc, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "scene.toml"
        scene.write_text(toml_text(doc), encoding="utf-8")
        out = Path(tmp) / "out"
        code = main(["render", str(scene), "--out", str(out), "--effects", "gbuffer", "--size", "8x6", "--quiet"])
        captured = capsys.readouterr()
        written = sorted(p.name for p in out.iterdir()) if out.exists() else []
    return code, captured.err.strip().splitlines(), written


def _check_failure(code, err, written):
    assert code == 2, (code, err)
    assert len(err) == 1 and err[0].startswith("ssao-ref: error: "), err
    assert written == [], written


_SETTINGS = settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
                     deadline=None)


@_SETTINGS
@given(documents)
def test_random_toml_documents_fail_in_one_line_or_render(capsys, doc):
    code, err, written = _run(doc, capsys)
    if code == 0:
        assert "result.npz" in written
    else:
        _check_failure(code, err, written)


@_SETTINGS
@given(broken_scenes())
def test_a_broken_key_is_named_in_the_one_line_message(capsys, case):
    doc, named, path = case
    code, err, written = _run(doc, capsys)
    if code == 0:  # the new value happens to be valid (a number where a number goes, ...)
        assert "result.npz" in written
        return
    _check_failure(code, err, written)
    # the message names the key, or (for a key that is not a string-keyed table entry, or a
    # deleted [[mesh]]) the table or list entry it sits in
    names = {str(named)} | {str(k) for k in path if isinstance(k, str)}
    if isinstance(named, int) or named in ("mesh",):
        names |= {"mesh"}
    assert any(n in err[0] for n in names), (err[0], named, path)


def test_the_valid_scene_renders(capsys):
    code, err, written = _run(VALID, capsys)
    assert code == 0 and "result.npz" in written, err


@pytest.mark.parametrize("text", ["[[mesh]\n", "camera = {width = }\n", "\x00"])
def test_invalid_toml_is_one_line(tmp_path, capsys, text):
    scene = tmp_path / "s.toml"
    scene.write_text(text)
    assert main(["render", str(scene), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not valid TOML" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("value", [[], {}, ["box"]])
def test_primitive_that_is_not_a_string_is_named(capsys, value):
    doc = json.loads(json.dumps(VALID))
    doc["mesh"][0]["primitive"] = value
    code, err, written = _run(doc, capsys)
    _check_failure(code, err, written)
    assert "mesh[0].primitive" in err[0]

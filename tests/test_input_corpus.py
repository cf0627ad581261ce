"""Shipped recipes and profiles, damaged every way a file can be (flipped bytes, truncation,
characters YAML forbids, deep nesting, huge and non-finite numbers, a wrong type at any field):
each is accepted, or refused with exit 2 and a message naming the file, without a traceback
and without writing anything. No case is special: the boundary that reads a user's file is."""

from __future__ import annotations

import os
import re

import pytest
import yaml
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.errors import InputError
from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import load_recipe

# quick to load, and between them every dimension kind and most optimisers
RECIPES = [ROOT / "recipes" / "quickstart.yaml", ROOT / "recipes" / "millirobot" / "freq_sweep_robot1.yaml",
           *sorted((ROOT / "recipes" / "quadratot").glob("bump_*.yaml")), ROOT / "recipes" / "quadratot" / "sim_random.yaml"]
PROFILES = sorted((ROOT / "hardware_profiles").glob("*.yaml"))
FORBIDDEN = [chr(c) for c in (*range(0, 9), 11, 12, *range(14, 32), 0x7F, 0xFFFE, 0xFFFF)]
NUMBERS = ["9" * 5000, "-" + "9" * 4400, "0x" + "f" * 5000, "1.0e+400", ".inf", "-.inf", ".nan", "1e400", "inf",
           "nan", "1e-400", "99999999999999999999999", "0o777777777777777777777777"]
WRONG = [[], {}, "text", -1, None, True, 1.5, 10**30, "9" * 400, {"kind": "nosuch"}, [[[]]], "2h", ""]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A folder that looks like the project to relative paths in recipes, and nothing else."""
    folder = tmp_path_factory.mktemp("corpus")
    for name in ("recipes", "hardware_profiles"):
        (folder / name).symlink_to(ROOT / name)
    return folder


def _positions(text: str, pattern: str) -> list[re.Match]:
    return list(re.finditer(pattern, text))


@st.composite
def damaged(draw) -> tuple[str, bytes]:
    source = draw(st.sampled_from(RECIPES + PROFILES))
    raw = source.read_bytes()
    text = raw.decode()
    how = draw(st.sampled_from(["flip", "truncate", "forbidden", "nest", "number", "retype"]))
    at = draw(st.integers(0, len(raw) - 1))
    if how == "flip":
        out = raw[:at] + bytes([draw(st.integers(0, 255))]) + raw[at + 1:]
    elif how == "truncate":
        out = raw[:at]
    elif how == "forbidden":
        out = (text[:at] + draw(st.sampled_from(FORBIDDEN)) + text[at:]).encode("utf-8", "surrogatepass")
    elif how == "nest":
        values = _positions(text, r"(?<=: )[^\s#{}\[\],][^\n#,}]*") or _positions(text, r"$")
        match = draw(st.sampled_from(values))
        depth = draw(st.sampled_from([39, 41, 300, 5000]))
        opener, closer = draw(st.sampled_from([("[", "]"), ("{a: ", "}")]))
        out = (text[:match.start()] + opener * depth + "1" + closer * depth + text[match.end():]).encode()
    elif how == "number":
        numbers = _positions(text, r"(?<![\w.])-?\d+(\.\d+)?(?![\w.])") or _positions(text, r"$")
        match = draw(st.sampled_from(numbers))
        out = (text[:match.start()] + draw(st.sampled_from(NUMBERS)) + text[match.end():]).encode()
    else:
        out = _retyped(yaml.safe_load(text), draw)
    return ("recipe" if source in RECIPES else "profile", out)


def _retyped(data, draw) -> bytes:
    paths = list(_paths(data, ()))
    path = draw(st.sampled_from(paths))
    target = data
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = draw(st.sampled_from(WRONG))
    return yaml.safe_dump(data, sort_keys=False).encode()


def _paths(data, prefix):
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        yield prefix + (key,)
        yield from _paths(value, prefix + (key,))


def _refused_cleanly(result, path) -> bool:
    """exit 0, or exit 2 with the file named, one screen, no traceback; True if refused."""
    output = result.output + result.stderr
    assert "Traceback" not in output and "internal error" not in output, output
    assert result.exit_code in (0, 2), output
    if result.exit_code == 2:
        assert str(path) in result.stderr, result.stderr
        assert len(result.stderr.splitlines()) <= 24, result.stderr
    return result.exit_code == 2


@settings(max_examples=int(os.environ.get("GAITCTL_CORPUS_EXAMPLES", "60")), deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                 HealthCheck.too_slow])
@given(case=damaged())
def test_a_damaged_file_is_accepted_or_refused_with_exit_2(workspace, monkeypatch, case):
    monkeypatch.chdir(workspace)
    kind, content = case
    path = workspace / f"damaged-{kind}.yaml"
    path.write_bytes(content)
    before = sorted(os.listdir(workspace))
    runner = CliRunner()
    if kind == "recipe":
        if _refused_cleanly(runner.invoke(app, ["validate", str(path)]), path):
            assert _refused_cleanly(runner.invoke(app, ["run", str(path), "--quiet"]), path)
    else:
        try:
            load_profile(path)
        except InputError as exc:
            assert all(p.file == str(path) for p in exc.problems), exc
    assert sorted(os.listdir(workspace)) == before  # nothing written: no results/, no run directory


@pytest.mark.parametrize("value", [[], "text", None, -1, "9" * 400], ids=["list", "text", "null", "negative", "digits"])
def test_a_wrong_value_at_any_field_of_the_quickstart_recipe(tmp_path, monkeypatch, value):
    monkeypatch.chdir(tmp_path)
    data = yaml.safe_load((ROOT / "recipes" / "quickstart.yaml").read_text())
    for path in _paths(data, ()):
        changed = yaml.safe_load((ROOT / "recipes" / "quickstart.yaml").read_text())
        target = changed
        for part in path[:-1]:
            target = target[part]
        target[path[-1]] = value
        recipe = tmp_path / "changed.yaml"
        recipe.write_text(yaml.safe_dump(changed, sort_keys=False))
        try:
            load_recipe(recipe)
        except InputError as exc:
            assert all(p.file == str(recipe) for p in exc.problems), exc
            assert len(exc.problems) <= 20
    assert os.listdir(tmp_path) == ["changed.yaml"]

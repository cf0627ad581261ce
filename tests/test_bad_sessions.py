"""Malformed session files: exit 2, file and line and field named, nothing touched."""

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app

RECIPE = """name: r
robot: {kind: function, target: "helpers:bump"}
space: {dimensions: {x: {low: 0, high: 1}}}
optimiser: {kind: random}
budget: {trials: 2}
"""

GOOD = {"name": "name: night", "rig": "rig: rigs/sim.yaml", "queue": "queue:\n  - recipe: r.yaml"}


def session(**replace):
    parts = {**GOOD, **replace}
    return "\n".join(v for v in parts.values() if v) + "\n"


CASES = [
    ("empty", "", "file is empty", None),
    ("a-list", "- name: night\n", "a session file is a mapping", 1),
    ("unknown-key", session() + "windows: {}\n", "unknown field 'windows'; did you mean 'window'?", 5),
    ("missing-name", session(name=""), "missing required field 'name'", 1),
    ("missing-rig", session(rig=""), "missing required field 'rig'", 1),
    ("missing-queue", session(queue=""), "missing required field 'queue'", 1),
    ("empty-queue", session(queue="queue: []"), "at least 1 item", 3),
    ("queue-item-typo", session(queue="queue:\n  - {recipes: r.yaml}"), "unknown field 'recipes'", 4),
    ("recipe-missing", session(queue="queue:\n  - recipe: nope.yaml"), "nope.yaml is not a valid recipe", 4),
    ("recipe-invalid", session(queue="queue:\n  - recipe: broken.yaml"), "broken.yaml:5:", None),
    ("seed-negative", session(queue="queue:\n  - {recipe: r.yaml, seeds: [1, -2]}"), "greater than or equal to 0", 4),
    ("seeds-not-list", session(queue="queue:\n  - {recipe: r.yaml, seeds: 3}"), "valid list", 4),
    ("repeats-zero", session(queue="queue:\n  - {recipe: r.yaml, repeats: 0}"), "greater than or equal to 1", 4),
    ("time-unquoted", session() + "window: {start: 22:00}\n", "write times of day in quotes", 5),
    ("time-invalid", session() + "window: {stop: '25:00'}\n", "expected a local time", 5),
    ("policy-unknown", session() + "failure: {on_failure: retry}\n", "'continue' or 'stop'", 5),
    ("retries-negative", session() + "failure: {max_retries: -1}\n", "greater than or equal to 0", 5),
    ("rig-missing", session(rig="rig: rigs/nope.yaml"), "no such file", 2),
    ("rig-invalid", session(rig="rig: rigs/broken-rig.yaml"), "broken-rig.yaml:2:7: kind: unknown profile kind 'laser'", 2),
    ("rig-wait-text", session() + "rig_wait: soon\n", "expected a duration", 5),
    ("duplicate-key", session() + "name: again\n", "duplicate key 'name'", 5),
    ("python-tag", session(name="name: !!python/name:os.system"), "YAML tag", 1),
    ("other-rig", session(queue="queue:\n  - recipe: coil.yaml"), "runs on rig 'millirobot-coils-sim', but this session holds rig 'sim'", 4),
    ("name-slash", session(name="name: a/b"), "should match pattern", 1),
    ("set-out-of-range", session(queue="queue:\n  - recipe: r.yaml\n    set: {budget.trials: 0}"),
     "budget.trials: Input should be greater than or equal to 1", 5),
    ("set-unknown-field", session(queue="queue:\n  - recipe: r.yaml\n    set:\n      optimiser.xii: 1"),
     "optimiser.xii: unknown field 'xii'", 6),
    ("time-with-offset", session() + "window: {start: '22:00+02:00'}\n", "a local time without a UTC offset", 5),
    ("window-empty", session() + "window: {start: '22:00', stop: '22:00'}\n", "start and stop are both 22:00", 5),
    ("output-dated", session(queue="queue:\n  - recipe: r.yaml\n    set: {output: 'results/{date}/x'}"),
     "names a new directory each time", 4),
    ("results-under-a-file", session() + "results: r.yaml/summaries\n", "r.yaml/summaries is under", 5),
    ("seed-twice", session(queue="queue:\n  - {recipe: r.yaml, seeds: [7, 7]}"), "as this entry does", 4),
    ("same-run-twice", session(queue="queue:\n  - {recipe: r.yaml, seeds: [7]}\n  - {recipe: r.yaml, seeds: [7]}"),
     "as queue entry 1 does", 5),
]


@pytest.mark.parametrize("case_id, content, fragment, line", CASES, ids=[c[0] for c in CASES])
def test_malformed_session(tmp_path, monkeypatch, case_id, content, fragment, line):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rigs").mkdir()
    (tmp_path / "rigs" / "sim.yaml").write_text("rig: sim\nkind: sim\n")
    (tmp_path / "rigs" / "broken-rig.yaml").write_text("rig: x\nkind: laser\n")
    (tmp_path / "r.yaml").write_text(RECIPE)
    (tmp_path / "broken.yaml").write_text(RECIPE.replace("trials: 2", "trials: -2"))
    (tmp_path / "coil.yaml").write_text(RECIPE.replace('{kind: function, target: "helpers:bump"}',
                                                       f"{{kind: millirobot, profile: {ROOT}/hardware_profiles/millirobot_sim.yaml}}")
                                        .replace("{x: {low: 0, high: 1}}", "{B_max: 10, f: 11, alpha1: 30, alpha2: 60}"))
    path = tmp_path / f"{case_id}.yaml"
    path.write_text(content)
    before = sorted(p.name for p in tmp_path.iterdir())
    for command in (["session", "run", str(path)], ["session", "run", str(path), "--dry-run"],
                    ["session", "install", str(path), "--cron", "0 22 * * *", "--print"]):
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 2, result.stdout + result.stderr
        where = f"{path}:{line}:" if line else ""
        assert where in result.stderr and fragment in result.stderr, result.stderr
        assert "Traceback" not in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written

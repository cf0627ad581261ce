from __future__ import annotations

import os
import tempfile
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# rig locks of the tests (and of the processes they start) stay out of the user's home
os.environ["GAITCTL_LOCK_DIR"] = tempfile.mkdtemp(prefix="gaitctl-test-locks-")
# and so do the cached results of the reports they make (gaitctl.core.cache)
os.environ["GAITCTL_CACHE_DIR"] = tempfile.mkdtemp(prefix="gaitctl-test-cache-")


@pytest.fixture
def write(tmp_path):
    """write(text, name) -> path of a dedented file in the test's folder."""
    def _write(text: str, name: str = "recipe.yaml") -> Path:
        path = tmp_path / name
        path.write_text(textwrap.dedent(text).lstrip())
        return path
    return _write


BASIC = """
name: basic
seed: 4
robot: {kind: function, target: "helpers:bump"}
space:
  dimensions:
    x: {low: 0, high: 1, unit: mm}
    y: {low: 0, high: 1, step: 0.1}
  constraints: ["x + y >= 0.3"]
optimiser: {kind: random}
budget: {trials: 12}
"""


@pytest.fixture
def basic_recipe(write):
    return write(BASIC)

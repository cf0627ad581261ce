"""docs/biped.md's section "contact" is what recipes/biped/contact_study.py computes now: the
first steps of one of its walks, walked again, are the ones the full walk took when the section
was written (contact_study.json, written with it)."""

import hashlib
import importlib.util
import json

import pytest
from conftest import ROOT

from gaitctl.report.docsections import section_body


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("contact_study", ROOT / "recipes" / "biped" / "contact_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_check_was_written_with_the_section_on_the_page(script):
    stored = json.loads(script.CHECK.read_text())
    body = section_body(ROOT / "docs" / "biped.md", "contact", script.SCRIPT)
    assert hashlib.sha256(body.encode()).hexdigest() == stored["section_sha256"]
    assert {k: stored[k] for k in script.CHECKED} == script.CHECKED
    assert f"seed {stored['seed']}." in body


def test_the_first_steps_of_the_checked_walk_are_what_the_full_walk_took(script):
    stored = json.loads(script.CHECK.read_text())
    now = script.checked_walk(stored["seed"])
    assert now["walked"] == stored["walked"]
    assert [sorted(c) for c in now["counts"]] == [sorted(c) for c in stored["counts"]]
    for then, again in zip(stored["counts"], now["counts"]):
        assert again == pytest.approx(then, rel=1e-6, abs=1e-9)
    assert any(c.get("flights") for c in now["counts"])  # the walk hops: the figures it checks are not all zero

"""docs/biped.md's section "contact" is what recipes/biped/contact_study.py computes now: the
first steps of one of its walks, walked again, are the ones the full walk took when the section
was written (contact_study.json, written with it)."""

import hashlib
import json

import pytest
from conftest import ROOT
from helpers import recipe_script

from gaitctl.report.docsections import section_body


@pytest.fixture(scope="module")
def script():
    return recipe_script("biped", "contact_study")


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


def test_the_figures_the_prose_rests_on_are_counted_from_the_walks_and_the_logs(script):
    from collections import Counter

    from gaitctl.systems.biped.tiles import passive

    built, half = script.VARIANTS[0][0], script.VARIANTS[6][0]
    hopping = {"steps": [{"longest flight ms": 18, "hop mm": 0.8}] * 3 + [{"longest flight ms": 0, "hop mm": 0.0}],
               "totals": Counter({"flights": 4, "flights after a slew": 3})}
    still = {"steps": [{"longest flight ms": 0, "hop mm": 0.0}] * 4, "totals": Counter()}
    walks = {("hand-designed", 0.2, built): hopping, ("hand-designed", 0.2, half): still}
    logs = {"feedback": {"runs": 1, "steps": [1, 3, 0], "slips": [9, 1, 0], "zero normal": [2, 0, 0],
                         "falls": [0, 1, 3]}}
    assert script.findings(walks, logs, 4, {"w = 0": passive()}) == [
        "Walks in which half the steps or more have a flight, the servo at full speed: 1; their longest flights "
        "18 - 18 ms, at most 0.8 mm high; 75 - 75 % of their flights within 30 ms of a servo target moving at full "
        "speed.",
        "Steps of 4 with a flight: hand-designed from 0.2 rad/s 3 as built, 0 at half speed.",
        "The largest change of command between neighbouring tiles: w = 0 0.00 rad; the servo's target moves "
        "0.062 rad in a control period.",
        "Logged runs of `feedback.yaml`: steps started below 0.6 rad/s are 25 % (1 of 4) of the steps, 90 % (9 of "
        "10) of the slip ticks and 100 % (2 of 2) of the steps with zero normal force; steps started at 1.2 rad/s "
        "or more 75 % (3 of 4) of the falls."]

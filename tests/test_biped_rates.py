"""docs/biped.md's section "rates" is the table recipes/biped/rates.py makes of the figures it
stored beside it (recipes/biped/rates.json), and rates.py reads those figures from a campaign's
runs as their logs have them."""

import json

import numpy as np
import pytest
from conftest import ROOT
from helpers import recipe_script

from gaitctl.core.recipe import load_recipe
from gaitctl.report.docsections import section_body
from gaitctl.runs.runner import run
from gaitctl.runs.sources import read_run


@pytest.fixture(scope="module")
def rates():
    return recipe_script("biped", "rates")


def test_the_page_shows_the_table_of_the_stored_figures(rates):
    stored = json.loads(rates.FIGURES.read_text())
    assert section_body(ROOT / "docs" / "biped.md", "rates", rates.SCRIPT) == rates.section(stored)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A campaign's folder of three short runs on the frontal model: two rates (one the recipes'), one of them twice."""
    folder = tmp_path_factory.mktemp("biped_rates")
    for label, sigma, eta_w, seed in (("s0.02-e2", 0.02, 2.0, 11), ("s0.04-e1", 0.04, 1.0, 11),
                                      ("s0.04-e1", 0.04, 1.0, 12)):
        recipe = load_recipe(ROOT / "recipes" / "biped" / "flat.yaml",
                             {"seed": seed, "robot.model": "frontal", "budget.trials": 6,
                              "optimiser.sigma": sigma, "optimiser.eta_w": eta_w})
        run(recipe, folder / "flat" / label / f"seed-{seed}")
    return folder


def test_each_runs_figures_are_its_logs_average_cost_and_the_table_ranks_them(rates, campaign):
    figures = {**rates.per_run(campaign, campaign), "computed": "2026-12-25"}
    assert sorted(figures["runs"]) == ["0.02, 2", "0.04, 1"]
    for runs in figures["runs"].values():
        for entry in runs:
            scores = read_run(campaign / entry["run"]).state.scores
            assert entry["cost"] == pytest.approx(-np.mean(scores), rel=1e-12)  # a step's score is its cost negated
            assert entry["clears"] is None  # 6 steps neither meet nor miss a criterion judged at step 100
    assert [r["seed"] for r in figures["runs"]["0.04, 1"]] == [11, 12]
    means = {label: np.mean([r["cost"] for r in runs]) for label, runs in figures["runs"].items()}
    best = min(means, key=means.get)
    rows = rates.table(figures).splitlines()
    assert rows[2].startswith(f"| **{best} (the lowest mean cost") and f"{means[best]:.4f}" in rows[2]
    assert "(the recipes' rates)" in rates.table(figures)
    assert json.loads(json.dumps(figures)) == figures  # what main stores beside the section


def test_a_campaign_not_yet_complete_is_said_so(rates, campaign, tmp_path):
    figures = {**rates.per_run(campaign, campaign), "computed": "2026-12-25"}
    assert figures["planned"] is None and "The campaign's 3 runs:" in rates.section(figures)
    assert "the grid in sigma" in rates.section(figures)
    figures["planned"] = 5  # as campaign.json plans them
    assert "3 of the campaign's 5 runs:" in rates.section(figures)
    assert "the part of the grid run so far in sigma" in rates.section(figures)

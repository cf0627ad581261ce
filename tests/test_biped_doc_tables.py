"""docs/biped.md's tables of the two models' parameters, their calibrations and the learner's
options are what recipes/biped/update_docs.py computes now from the code and its
calibration files, and they leave out no parameter."""

import json
from dataclasses import fields

import pytest
from conftest import ROOT
from helpers import recipe_script

from gaitctl.report.docsections import section_body
from gaitctl.systems.biped.actor_critic import ActorCriticConfig
from gaitctl.systems.biped.body3d import Body3D
from gaitctl.systems.biped.model import Body


@pytest.fixture(scope="module")
def script():
    return recipe_script("biped", "update_docs")


SECTIONS = ["frontal-parameters", "frontal-calibration", "body3d-parameters", "calibration-3d", "learner-options"]


@pytest.mark.parametrize("section", SECTIONS)
def test_the_page_shows_what_the_code_and_its_calibrations_give(script, section):
    page = section_body(ROOT / "docs" / "biped.md", section, script.SCRIPT)
    assert page == script.PARAMETERS[section](ROOT), f"run python {script.SCRIPT} --parameters"


def test_every_parameter_and_option_has_a_row(script):
    assert sorted(script.PARAMETERS) == sorted(SECTIONS)
    assert sorted(name for name, *_ in script.FRONTAL) == sorted(f.name for f in fields(Body))
    shown = [name for names, *_ in script.BODY3D for name in names]
    assert sorted(shown + list(script.BODY3D_NOT_SHOWN)) == sorted(f.name for f in fields(Body3D))
    assert sorted(script.OPTIONS) == sorted(ActorCriticConfig.model_fields)


def test_the_frontal_bodys_calibrated_defaults_are_the_calibrations(script):
    fitted = json.loads((ROOT / "docs" / "biped_calibration.json").read_text())["fitted"]
    for name, _, shown, _ in script.FRONTAL:
        if name in fitted:
            assert shown.format(getattr(Body(), name)) == shown.format(fitted[name]), name

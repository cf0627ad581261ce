"""Whether constraints leave room, decided exactly by a mixed-integer program, not sampled."""

import pytest

from gaitctl.core.feasibility import room_problem
from gaitctl.core.space import ParameterSpace, SpaceSpec

MIXED = {"a": {"low": 0, "high": 1}, "k": {"low": 0, "high": 10, "step": 1},
         "f": {"segments": [{"low": 0.5, "high": 2, "step": 0.5}, {"low": 4, "high": 8, "step": 2}]},
         "c": [1, 5, 9], "g": ["trot", "pace"], "z": 2}


def room(dimensions, constraints):
    spec = SpaceSpec.model_validate({"dimensions": dimensions, "constraints": constraints})
    return room_problem(ParameterSpace.from_spec(spec))


@pytest.mark.parametrize("constraints, expected", [
    (["amplitude + phase <= -1"], "no parameter set"),
    (["amplitude + phase <= 0"], "only a boundary"),
    (["amplitude - phase >= 0", "amplitude - phase <= 0"], "only a boundary"),
    (["amplitude + phase < 0.001"], None),
    (["amplitude + phase >= 1.999", "amplitude >= 0.9995"], None),
    (["amplitude + phase > 2"], "the constraints"),  # empty or a boundary within the solver's tolerance
    ([], None),
])
def test_continuous_spaces(constraints, expected):
    problem = room({"amplitude": {"low": 0, "high": 1}, "phase": {"low": 0, "high": 1}}, constraints)
    assert (problem is None) if expected is None else (expected in problem)


@pytest.mark.parametrize("constraints, expected", [
    (["a + k <= 0.5", "f >= 4", "c + f >= 17", "a >= 0.2"], None),  # k = 0, f = 8, c = 9
    (["a + k <= 0.5", "f >= 4", "c + f >= 17", "a >= 0.6"], "no parameter set"),
    (["a + k <= 0.5", "f >= 4", "c + f >= 17", "a >= 0.5"], "only a boundary"),
    (["f >= 2.2", "f <= 3.9"], "no parameter set"),  # between the segments: no grid value
    (["c >= 2", "c <= 4"], "no parameter set"),  # between the choices
    (["k >= 3.5", "k <= 3.9"], "no parameter set"),  # between the steps
    (["z + a >= 2.5", "k - 2 * a >= 8.4"], None),
    (["z + a >= 2.5", "k - 2 * a >= 9.4"], "no parameter set"),
    (["z + a >= 3.5"], "no parameter set"),
])
def test_mixed_spaces_take_only_grid_values(constraints, expected):
    problem = room(MIXED, constraints)
    assert (problem is None) if expected is None else (expected in problem)


def test_a_grid_too_large_to_list_is_decided_by_the_program():
    big = {f"d{i}": {"low": 0, "high": 999, "step": 1} for i in range(4)}
    assert "no parameter set" in room(big, ["d0 + d1 >= 1999"])
    assert room(big, ["d0 + d1 >= 1998"]) is None

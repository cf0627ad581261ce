import numpy as np
import pytest
from conftest import ROOT
from pydantic import ValidationError

from gaitctl.core.recipe import load_recipe
from gaitctl.core.space import ParameterSpace, SpaceSpec


def space(dimensions, constraints=()):
    return ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": dimensions, "constraints": list(constraints)}))


def test_millirobot_recipe_space_has_the_papers_203520_parameter_sets():
    experiment = load_recipe(ROOT / "recipes" / "millirobot_space.yaml")
    s = experiment.space
    assert s.grid_size() == 203_520
    assert s.dimensions["f"].values() == [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0,
                                         14.0, 16.0, 18.0, 20.0]
    grid = s.grid()
    a1, a2 = grid[:, s.names.index("alpha1")], grid[:, s.names.index("alpha2")]
    assert (a2 - a1 >= 3).all() and ((a2 - a1) == 3).any()
    assert s.unit("B_max") == "mT" and s.unit("f") == "Hz"


def test_stepped_grid_uses_exact_values_and_integers_when_possible():
    s = space({"a": {"low": 5, "high": 12, "step": 1}, "b": {"low": 0, "high": 1, "step": 0.1}})
    assert s.dimensions["a"].values() == list(range(5, 13))
    assert s.dimensions["b"].values()[3] == 0.3  # not 0.30000000000000004
    assert s.grid_size() == 8 * 11


def test_step_must_divide_the_range():
    with pytest.raises(ValidationError, match="whole number of steps"):
        space({"a": {"low": 0, "high": 1, "step": 0.3}})


def test_piecewise_segments_join_without_duplicates_and_must_ascend():
    s = space({"f": {"segments": [{"low": 0.5, "high": 2, "step": 0.5}, {"low": 2, "high": 6, "step": 2}]}})
    assert s.dimensions["f"].values() == [0.5, 1.0, 1.5, 2.0, 4.0, 6.0]
    with pytest.raises(ValidationError, match="ascend"):
        space({"f": {"segments": [{"low": 2, "high": 6, "step": 2}, {"low": 0.5, "high": 2, "step": 0.5}]}})


def test_shorthands_fixed_and_choices():
    s = space({"k": 7, "gait": ["trot", "pace"], "x": {"low": 0, "high": 1}})
    assert s.free == ["gait", "x"]
    assert not s.is_discrete
    assert s.decode(np.array([0.99, 0.5])) == {"k": 7, "gait": "pace", "x": 0.5}


def test_constraints_filter_the_grid_exactly():
    s = space({"a": {"low": 0, "high": 9, "step": 1}, "b": {"low": 0, "high": 9, "step": 1}}, ["a + b <= 9"])
    assert s.grid_size() == 55
    assert all(p["a"] + p["b"] <= 9 for p in (s.point(i) for i in range(s.grid_size())))


def test_sample_is_uniform_over_the_feasible_grid():
    s = space({"a": {"low": 0, "high": 3, "step": 1}, "b": {"low": 0, "high": 3, "step": 1}}, ["b - a >= 1"])
    rng = np.random.default_rng(0)
    counts = {}
    for _ in range(6000):
        p = s.sample(rng)
        counts[(p["a"], p["b"])] = counts.get((p["a"], p["b"]), 0) + 1
    assert len(counts) == s.grid_size() == 6
    assert max(counts.values()) / min(counts.values()) < 1.25


def test_continuous_sampling_respects_constraints():
    s = space({"x": {"low": 0, "high": 1}, "y": {"low": 0, "high": 1}}, ["x + y <= 0.5"])
    rng = np.random.default_rng(1)
    points = [s.sample(rng) for _ in range(200)]
    assert all(p["x"] + p["y"] <= 0.5 + 1e-12 for p in points)


def test_encode_decode_round_trip_on_every_grid_point():
    s = space({"a": {"low": 5, "high": 12, "step": 1},
               "f": {"segments": [{"low": 0.5, "high": 2, "step": 0.25}, {"low": 2, "high": 20, "step": 2}]},
               "c": ["x", "y", "z"], "d": 3})
    for i in range(s.grid_size()):
        p = s.point(i)
        u = s.encode(p)
        assert ((0 <= u) & (u <= 1)).all()
        assert s.decode(u) == p


def test_decode_clips_into_the_cube():
    s = space({"x": {"low": -1, "high": 1}})
    assert s.decode(np.array([3.0])) == {"x": 1.0}
    assert s.decode(np.array([-3.0])) == {"x": -1.0}


def test_violation_names_the_problem():
    s = space({"a": {"low": 0, "high": 3, "step": 1}, "b": {"low": 0, "high": 3, "step": 1}}, ["b - a >= 1"])
    assert s.violation({"a": 0, "b": 1}) is None
    assert "b - a >= 1" in s.violation({"a": 2, "b": 1})
    assert "not a value" in s.violation({"a": 0.5, "b": 1})
    assert "missing ['b']" in s.violation({"a": 0})
    assert "not a value" in s.violation({"a": True, "b": 1})


def test_a_grid_too_large_to_list_is_counted_sampled_and_indexed_arithmetically():
    s = space({f"d{i}": {"low": 0, "high": 999, "step": 1} for i in range(8)})  # 1e24 points
    assert s.grid_size() == s.grid_total() == 1000**8
    assert "1,000,000,000,000,000,000,000,000 points" in s.enumeration_problem()
    with pytest.raises(ValueError, match="more than the 50,000,000 that can be listed"):
        s.flat_indices()
    point = s.sample(np.random.default_rng(0))
    assert s.violation(point) is None
    row = s.row(point)
    assert row > 2**63 and s.point(row) == point  # past int64: numpy's ravel would overflow
    assert s.point(s.grid_size() - 1) == {f"d{i}": 999 for i in range(8)}


def test_a_large_constrained_grid_is_sampled_by_rejection():
    s = space({f"d{i}": {"low": 0, "high": 999, "step": 1} for i in range(4)}, ["d0 + d1 <= 500"])
    points = [s.sample(np.random.default_rng(i)) for i in range(20)]
    assert all(p["d0"] + p["d1"] <= 500 for p in points)


@pytest.mark.parametrize("dimension, message", [
    ({"low": 0, "high": 1, "step": 1e-9}, "1,000,000,001 values"),
    ({"low": 0, "high": 1e308, "step": 1e-308}, "too many values"),
    ({"low": 0, "high": float("inf"), "step": 1}, "must be finite"),
    ({"segments": [{"low": 0, "high": 0.6, "step": 1e-6}, {"low": 1, "high": 1.6, "step": 1e-6}]}, "1,200,002 values"),
    ({"low": -1e308, "high": 1e308}, "finite bounds and width"),
])
def test_dimensions_too_fine_or_too_wide_are_refused(dimension, message):
    with pytest.raises(ValidationError, match=message):
        space({"x": dimension})

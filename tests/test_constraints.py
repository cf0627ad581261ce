import re

import numpy as np
import pytest

from gaitctl.core.constraints import ConstraintSyntaxError, parse_constraint

NAMES = ["alpha1", "alpha2", "B_max"]


@pytest.mark.parametrize("text, coefficients, op, bound", [
    ("alpha2 - alpha1 >= 3", {"alpha2": 1.0, "alpha1": -1.0}, ">=", 3.0),
    ("2*alpha1 + alpha2/2 < 10 - B_max", {"alpha1": 2.0, "alpha2": 0.5, "B_max": 1.0}, "<", 10.0),
    ("-(alpha1 - 3) <= alpha2 * 2", {"alpha1": -1.0, "alpha2": -2.0}, "<=", -3.0),
    ("alpha1 > 3 * (alpha2 - 1)", {"alpha1": 1.0, "alpha2": -3.0}, ">", -3.0),
])
def test_linear_forms(text, coefficients, op, bound):
    c = parse_constraint(text, NAMES)
    assert c.coefficients == pytest.approx(coefficients)
    assert (c.op, c.bound) == (op, pytest.approx(bound))


@pytest.mark.parametrize("text, message", [
    ("alpha1 * alpha2 >= 3", "not linear"),
    ("alpha1 ** 2 >= 3", "not allowed"),
    ("alpha3 - alpha1 >= 3", "did you mean 'alpha2'"),
    ("alpha1 >= 1 >= 0", "one comparison"),
    ("alpha1 == 3", "one comparison"),
    ("alpha1 + 3", "one comparison"),
    ("__import__('os').system('true') >= 0", "not allowed"),
    ("alpha1 / (alpha2 - 1) >= 0", "divide only by a non-zero number"),
    ("alpha1 / 0 >= 0", "divide only by a non-zero number"),
    ("3 >= 2", "does not involve"),
    ("alpha1 - alpha1 >= 0", "does not involve"),
    ("alpha1 >=", "cannot parse"),
    ("True + alpha1 >= 0", "not allowed"),
    ("alpha1 + alpha2 <= 1e400", "must be finite"),
    ("alpha1 <= " + "9" * 400, "must be finite"),
    ("1e200 * 1e200 * alpha1 <= 1", "must be finite"),
    ("gait + alpha1 <= 1", "dimension 'gait' is not numeric"),
])
def test_rejections(text, message):
    with pytest.raises(ConstraintSyntaxError, match=re.escape(message)):
        parse_constraint(text, NAMES, ["gait"])


def test_vectorised_check_with_strictness():
    c = parse_constraint("alpha2 - alpha1 > 3", NAMES)
    result = c.satisfied({"alpha1": np.array([10, 10, 10]), "alpha2": np.array([12, 13, 14])})
    assert result.tolist() == [False, False, True]

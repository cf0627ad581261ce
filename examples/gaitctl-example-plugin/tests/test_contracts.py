"""The plugin meets gaitctl's contracts: pytest collects the suites' test_ methods."""

from gaitctl.testing import OptimiserContract, RobotContract


class TestCoordinateSearch(OptimiserContract):
    kind = "coordinate"  # the entry point's name
    options = {"step": 0.25}


class TestSpringHopper(RobotContract):
    kind = "spring_hopper"
    space_spec = {"dimensions": {"stiffness": {"low": 100, "high": 2000, "unit": "N/m"},
                                 "angle": {"low": 5, "high": 35, "step": 0.5, "unit": "deg"}}}

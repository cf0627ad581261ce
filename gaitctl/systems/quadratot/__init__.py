"""The QuadraTot quadruped: its SineModel5 parameter space and its logs."""

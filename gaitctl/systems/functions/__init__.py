"""Standard test functions (Branin, Hartmann-6, Rosenbrock) and the robot that is any Python callable."""

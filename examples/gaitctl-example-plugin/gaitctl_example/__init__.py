"""An example gaitctl plugin: a coordinate-search optimiser and a simulated spring hopper."""

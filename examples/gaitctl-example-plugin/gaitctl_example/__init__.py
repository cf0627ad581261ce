"""An example gaitctl plugin: a coordinate-search optimiser, a simulated spring hopper and its
bench's hardware-profile kind."""

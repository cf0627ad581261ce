"""Layer 2, runs: the trial loop, the log, a run's state and identity, repair, locks, signals and
progress. It imports only the core."""

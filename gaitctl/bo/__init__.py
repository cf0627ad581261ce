"""Layer 3, Bayesian optimisation's mathematics: GP posteriors on a grid and with fitted
hyperparameters, acquisition search, and the priors taken from earlier runs, behind the `bayesian`
optimiser. It imports the core and runs."""

"""Campaigns: a matrix of recipes, optimisers, seeds, robot variants and budgets as ordinary runs
under one folder (`expand`), run in parallel (`execute`) and reported together (`report`)."""

# The standard problems: gaitctl's Bayesian optimisation beside random search and Optuna's TPE
# (pip install -e '.[optuna]'), five seeds each. The optima come from the problems themselves.
#   python -m gaitctl campaign run recipes/campaigns/functions.yaml
#   python -m gaitctl campaign report results/campaigns/functions
name: functions
problems:
  - recipe: recipes/functions/branin.yaml
  - recipe: recipes/functions/hartmann6_noisy.yaml
optimisers:
  - {kind: random}
  - {kind: bayesian}
  - {kind: optuna_tpe}
seeds: {start: 1, count: 5}
evaluations: 30

# gaitctl's Bayesian optimisation beside its peers (Optuna's TPE and GP samplers, scikit-optimize's
# gp_minimize), random search and Nelder-Mead: on the simulated millirobot (robot 2, with and
# without robot 1's transferred prior), the simulated QuadraTot (SineModel5) and the standard
# problems; ten seeds, 50 evaluations, compared after 20 and after 50 (docs/campaign.md).
#   python -m pip install -e '.[optuna,skopt]'
#   python -m gaitctl campaign run recipes/campaigns/bo_peers.yaml
#   python -m gaitctl campaign report results/campaigns/bo_peers --at 20,50
name: bo_peers
description: Bayesian optimisation and its peers on the papers' robots and the standard problems
problems:
  - recipe: recipes/millirobot/no_prior_robot2.yaml
    name: millirobot-robot2
    set: {confirm.repeats: 0}
    optimisers: [random, nelder_mead, bayesian, optuna_tpe, optuna_gp, skopt_gp, bayesian-paper]
  - recipe: recipes/millirobot/prior_robot2.yaml
    name: millirobot-robot2-prior
    set: {confirm.repeats: 0}
    optimisers: [bayesian-prior, bayesian-paper-prior]
  - recipe: recipes/quadratot/sim_random.yaml
    name: quadratot-sine5
    optimisers: [random, nelder_mead, bayesian, optuna_tpe, optuna_gp, skopt_gp]
  - {recipe: recipes/functions/branin.yaml, set: {confirm.repeats: 0}, optimisers: [random, nelder_mead, bayesian, optuna_tpe, optuna_gp, skopt_gp]}
  - {recipe: recipes/functions/hartmann6.yaml, set: {confirm.repeats: 0}, optimisers: [random, nelder_mead, bayesian, optuna_tpe, optuna_gp, skopt_gp]}
  - recipe: recipes/functions/hartmann6_noisy.yaml
    set: {confirm.repeats: 0, measure.repeats: 1}
    optimisers: [random, nelder_mead, bayesian, optuna_tpe, optuna_gp, skopt_gp]
optimisers:
  - {kind: random}
  - {kind: nelder_mead}
  - {kind: bayesian}                  # the recommended configuration: what kind: bayesian gives
  - {kind: optuna_tpe}
  - {kind: optuna_gp}
  - {kind: skopt_gp}
  # the millirobot paper's fixed rules and hand-tuned start, without and with robot 1's prior
  - name: bayesian-paper
    kind: bayesian
    mode: paper
    noise_variance:
      from_repeats: {run: results/millirobot/freq-sweep/robot2, recipe: recipes/millirobot/freq_sweep_robot2.yaml}
    initial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}]
  - name: bayesian-paper-prior
    kind: bayesian
    mode: paper
    noise_variance:
      from_repeats: {run: results/millirobot/freq-sweep/robot2, recipe: recipes/millirobot/freq_sweep_robot2.yaml}
    prior_mean:
      from_runs:
        - {run: results/millirobot/prior-generation/robot1, recipe: recipes/millirobot/prior_generation.yaml}
    initial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}]
  - name: bayesian-prior
    kind: bayesian
    prior_mean:
      from_runs:
        - {run: results/millirobot/prior-generation/robot1, recipe: recipes/millirobot/prior_generation.yaml}
seeds: {start: 1, count: 10}
evaluations: 50

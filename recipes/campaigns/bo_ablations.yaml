# The fitted mode of `bayesian`, one choice at a time (docs/bayesian.md): each entry changes one
# option of the recommended configuration, on the standard problems, the simulated millirobot and
# (three of the choices) the simulated QuadraTot; ten seeds, 50 evaluations, compared after 20
# and after 50.
#   python -m gaitctl campaign run recipes/campaigns/bo_ablations.yaml
#   python -m gaitctl campaign report results/campaigns/bo_ablations --at 20,50
name: bo_ablations
description: the fitted mode of bayesian, one choice at a time
problems:
  - {recipe: recipes/functions/branin.yaml, set: {confirm.repeats: 0}}
  - {recipe: recipes/functions/hartmann6.yaml, set: {confirm.repeats: 0}}
  - {recipe: recipes/functions/hartmann6_noisy.yaml, set: {confirm.repeats: 0, measure.repeats: 1}}
  - {recipe: recipes/millirobot/no_prior_robot2.yaml, name: millirobot-robot2, set: {confirm.repeats: 0}}
  - recipe: recipes/quadratot/sim_random.yaml      # a trial is a 12 s MuJoCo simulation: three choices
    name: quadratot-sine5
    optimisers: [recommended, rbf-kernel, sobol-design, short-design]
optimisers:
  - {kind: bayesian, name: recommended}
  - {kind: bayesian, name: rbf-kernel, kernel: rbf}                   # squared-exponential, not Matern 5/2
  - {kind: bayesian, name: no-priors, length_scale_prior: false}      # plain maximum likelihood
  - {kind: bayesian, name: observed-incumbent, incumbent: observed}   # EI on the best noisy reading
  - {kind: bayesian, name: sobol-design, design: sobol}               # a scrambled Sobol design, not uniform draws
  - {kind: bayesian, name: short-design, initial_design: 5}           # 5 design points, not 10
  - {kind: bayesian, name: one-restart, restarts: 1}                  # one start of the fit
seeds: {start: 1, count: 10}
evaluations: 50

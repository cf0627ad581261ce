# The fitted mode of `bayesian`, one choice at a time (docs/bayesian.md): each entry changes one
# option of the recommended configuration, on the standard problems and the simulated millirobot;
# ten seeds, 50 evaluations, compared after 20 and after 50.
#   python -m gaitctl campaign run recipes/campaigns/bo_ablations.yaml
#   python -m gaitctl campaign report results/campaigns/bo_ablations --at 20,50
name: bo_ablations
description: the fitted mode of bayesian, one choice at a time
problems:
  - {recipe: recipes/functions/branin.yaml, set: {confirm.repeats: 0}}
  - {recipe: recipes/functions/hartmann6.yaml, set: {confirm.repeats: 0}}
  - {recipe: recipes/functions/hartmann6_noisy.yaml, set: {confirm.repeats: 0, measure.repeats: 1}}
  - {recipe: recipes/millirobot/no_prior_robot2.yaml, name: millirobot-robot2, set: {confirm.repeats: 0}}
optimisers:
  - {kind: bayesian, name: recommended}
  - {kind: bayesian, name: no-priors, length_scale_prior: false}      # plain maximum likelihood
  - {kind: bayesian, name: observed-incumbent, incumbent: observed}   # EI on the best noisy reading
  - {kind: bayesian, name: random-design, design: random}             # no Sobol design
  - {kind: bayesian, name: one-restart, restarts: 1}                  # one start of the fit
seeds: {start: 1, count: 10}
evaluations: 50

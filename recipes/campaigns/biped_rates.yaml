# The biped learner's exploration sigma and policy rate eta_w, which the paper does not give,
# chosen by the learner's own objective (the average cost per step, eq. 5-6, over the first
# 1,000 steps) on seeds 11-20, which no reproduction reports (docs/biped.md). eta_v stays 0.1.
#   python -m gaitctl campaign run recipes/campaigns/biped_rates.yaml
#   python recipes/biped/rates.py results/campaigns/biped_rates
name: biped_rates
description: sigma and eta_w of actor_critic by its average cost, seeds 11-20
problems:
  - {recipe: recipes/biped/flat.yaml, name: flat}
optimisers:
  - {kind: actor_critic, name: s0.005-e1, sigma: 0.005, eta_w: 1.0}
  - {kind: actor_critic, name: s0.005-e2, sigma: 0.005, eta_w: 2.0}
  - {kind: actor_critic, name: s0.005-e4, sigma: 0.005, eta_w: 4.0}
  - {kind: actor_critic, name: s0.005-e8, sigma: 0.005, eta_w: 8.0}
  - {kind: actor_critic, name: s0.01-e1, sigma: 0.01, eta_w: 1.0}
  - {kind: actor_critic, name: s0.01-e2, sigma: 0.01, eta_w: 2.0}
  - {kind: actor_critic, name: s0.01-e4, sigma: 0.01, eta_w: 4.0}
  - {kind: actor_critic, name: s0.01-e8, sigma: 0.01, eta_w: 8.0}
  - {kind: actor_critic, name: s0.02-e0.5, sigma: 0.02, eta_w: 0.5}
  - {kind: actor_critic, name: s0.02-e1, sigma: 0.02, eta_w: 1.0}
  - {kind: actor_critic, name: s0.02-e2, sigma: 0.02, eta_w: 2.0}
  - {kind: actor_critic, name: s0.02-e4, sigma: 0.02, eta_w: 4.0}
  - {kind: actor_critic, name: s0.02-e8, sigma: 0.02, eta_w: 8.0}
  - {kind: actor_critic, name: s0.04-e0.5, sigma: 0.04, eta_w: 0.5}   # the best so far was at sigma's edge
  - {kind: actor_critic, name: s0.04-e1, sigma: 0.04, eta_w: 1.0}
  - {kind: actor_critic, name: s0.04-e2, sigma: 0.04, eta_w: 2.0}
  - {kind: actor_critic, name: s0.04-e4, sigma: 0.04, eta_w: 4.0}     # the best again at sigma's edge, and at eta_w's for 0.04
  - {kind: actor_critic, name: s0.08-e0.5, sigma: 0.08, eta_w: 0.5}
  - {kind: actor_critic, name: s0.08-e1, sigma: 0.08, eta_w: 1.0}
  - {kind: actor_critic, name: s0.08-e2, sigma: 0.08, eta_w: 2.0}
seeds: {start: 11, count: 10}
evaluations: 1000

# gaussian_hill_climb on the Gaussian bump QuadraTot tuned SVR on (peak 100, width 20% of each range, random centre), from QuadraTot's starting vector (a);
# sessions/quadratot_comparison.yaml runs it from (a), (b) and (c) with 10 seeds each.
name: quadratot-bump-gaussian-hill-climb
seed: 1
robot: {kind: function, target: "gaitctl.systems.quadratot.bump:RandomBump", arguments: {peak: 100, width: 0.2}}
space:
  dimensions:
    amplitude: {low: 0, high: 400, unit: "servo units"}
    wavelength: {low: 0.5, high: 8, unit: "s"}
    scale: {low: -2, high: 2, unit: ""}
    front_back: {low: -1, high: 1, unit: ""}
    left_right: {low: -1, high: 1, unit: ""}
optimiser: {kind: gaussian_hill_climb, start: {amplitude: 216.73579793812775, wavelength: 7.08660578460662, scale: 1.9633554978872967, front_back: 0.028244936922466657, left_right: -0.4280237296255107}, start_vector: a, patience: 0.5}
budget: {trials: 60}
output: "results/quadratot/bump/gaussian_hill_climb/a/seed-{seed}"

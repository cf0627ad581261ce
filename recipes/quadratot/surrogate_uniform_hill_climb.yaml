# uniform_hill_climb on the QuadraTot surrogate (a GP of the real robot's 2010 logs, body lengths per minute; docs/quadratot.md),
# from QuadraTot's starting vector (a), its optimiser section the one of sim_uniform_hill_climb.yaml.
name: quadratot-surrogate-uniform-hill-climb
seed: 1
robot: {kind: quadratot_surrogate}
space:
  dimensions:
    amplitude: {low: 0, high: 400, unit: "servo units"}
    wavelength: {low: 0.5, high: 8, unit: "s"}
    scale: {low: -2, high: 2, unit: ""}
    front_back: {low: -1, high: 1, unit: ""}
    left_right: {low: -1, high: 1, unit: ""}
optimiser: {kind: uniform_hill_climb, start: {amplitude: 216.73579793812775, wavelength: 7.08660578460662, scale: 1.9633554978872967, front_back: 0.028244936922466657, left_right: -0.4280237296255107}, start_vector: a, patience: 0.5}
budget: {trials: 40}
output: "results/quadratot/surrogate/uniform_hill_climb/a/seed-{seed}"

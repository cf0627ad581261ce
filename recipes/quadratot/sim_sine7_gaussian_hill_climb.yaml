# gaussian_hill_climb over SineModel7 on the MuJoCo QuadraTot: SineModel5's five parameters and
# the outer joints' and the back legs' phase shifts (rad), from starting vector (a) with both
# phases at zero (where SineModel7 is SineModel5).
name: quadratot-sim-sine7-gaussian-hill-climb
seed: 1
robot: {kind: quadratot, model: sine7}
space:
  dimensions:
    amplitude: {low: 0, high: 400, unit: "servo units"}
    wavelength: {low: 0.5, high: 8, unit: "s"}
    scale: {low: -2, high: 2, unit: ""}
    front_back: {low: -1, high: 1, unit: ""}
    left_right: {low: -1, high: 1, unit: ""}
    outer_phase: {low: -3.14159, high: 3.14159, unit: "rad"}
    back_phase: {low: -3.14159, high: 3.14159, unit: "rad"}
optimiser:
  kind: gaussian_hill_climb
  start: {amplitude: 216.73579793812775, wavelength: 7.08660578460662, scale: 1.9633554978872967, front_back: 0.028244936922466657, left_right: -0.4280237296255107, outer_phase: 0, back_phase: 0}
  start_vector: a
  patience: 0.5
budget: {trials: 40}
output: "results/quadratot/sim-sine7/gaussian_hill_climb/a/seed-{seed}"

# HyperNEAT on the MuJoCo QuadraTot: neat-python evolves CPPNs that paint the weights of a
# substrate network driving the nine servos (12 genomes a generation, one genome a trial).
# sessions/quadratot_comparison.yaml runs it with 10 seeds.
name: quadratot-sim-hyperneat
seed: 1
robot: {kind: quadratot, model: cppn}
space:
  dimensions:
    weights: {structured: true, description: "9 x 3 substrate weights, servo by input"}
    genome: {structured: true, description: "the CPPN that painted them"}
optimiser: {kind: hyperneat, population: 12}
budget: {trials: 48}
output: "results/quadratot/sim/hyperneat/seed-{seed}"

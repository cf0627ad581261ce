# Every QuadraTot strategy from the three starting vectors, 10 seeds per cell (1-10 from (a), 11-20 from (b), 21-30 from (c), so no two cells share random draws): first on the
# Gaussian bump (fast), then on the MuJoCo simulator. Report with
#   gaitctl report results/quadratot/bump --format md   and   ... results/quadratot/sim
name: quadratot-comparison
rig: hardware_profiles/quadratot_sim.yaml
queue:
- recipe: recipes/quadratot/bump_random.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/bump/random/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/bump_random.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/bump/random/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/bump_random.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/bump/random/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/bump_uniform_hill_climb.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/bump/uniform_hill_climb/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/bump_uniform_hill_climb.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/bump/uniform_hill_climb/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/bump_uniform_hill_climb.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/bump/uniform_hill_climb/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/bump_gaussian_hill_climb.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/bump/gaussian_hill_climb/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/bump_gaussian_hill_climb.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/bump/gaussian_hill_climb/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/bump_gaussian_hill_climb.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/bump/gaussian_hill_climb/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/bump_policy_gradient.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/bump/policy_gradient/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/bump_policy_gradient.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/bump/policy_gradient/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/bump_policy_gradient.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/bump/policy_gradient/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/bump_nelder_mead.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/bump/nelder_mead/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/bump_nelder_mead.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/bump/nelder_mead/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/bump_nelder_mead.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/bump/nelder_mead/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/bump_linear_regression.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/bump/linear_regression/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/bump_linear_regression.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/bump/linear_regression/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/bump_linear_regression.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/bump/linear_regression/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/bump_svr.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/bump/svr/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/bump_svr.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/bump/svr/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/bump_svr.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/bump/svr/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_random.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/sim/random/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/sim_random.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/sim/random/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/sim_random.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/sim/random/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_uniform_hill_climb.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/sim/uniform_hill_climb/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/sim_uniform_hill_climb.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/sim/uniform_hill_climb/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/sim_uniform_hill_climb.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/sim/uniform_hill_climb/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_gaussian_hill_climb.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/sim/gaussian_hill_climb/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/sim_gaussian_hill_climb.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/sim/gaussian_hill_climb/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/sim_gaussian_hill_climb.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/sim/gaussian_hill_climb/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_policy_gradient.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/sim/policy_gradient/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/sim_policy_gradient.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/sim/policy_gradient/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/sim_policy_gradient.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/sim/policy_gradient/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_nelder_mead.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/sim/nelder_mead/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/sim_nelder_mead.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/sim/nelder_mead/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/sim_nelder_mead.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/sim/nelder_mead/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_linear_regression.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/sim/linear_regression/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/sim_linear_regression.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/sim/linear_regression/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/sim_linear_regression.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/sim/linear_regression/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_svr.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
  set:
    output: results/quadratot/sim/svr/a/seed-{seed}
    optimiser.start:
      amplitude: 216.73579793812775
      wavelength: 7.08660578460662
      scale: 1.9633554978872967
      front_back: 0.028244936922466657
      left_right: -0.4280237296255107
    optimiser.start_vector: a
- recipe: recipes/quadratot/sim_svr.yaml
  seeds:
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  - 18
  - 19
  - 20
  set:
    output: results/quadratot/sim/svr/b/seed-{seed}
    optimiser.start:
      amplitude: 201.180602
      wavelength: 1.820672
      scale: 1.616585
      front_back: -0.403862
      left_right: 0.75118
    optimiser.start_vector: b
- recipe: recipes/quadratot/sim_svr.yaml
  seeds:
  - 21
  - 22
  - 23
  - 24
  - 25
  - 26
  - 27
  - 28
  - 29
  - 30
  set:
    output: results/quadratot/sim/svr/c/seed-{seed}
    optimiser.start:
      amplitude: 90.16160807905904
      wavelength: 2.0936276321011063
      scale: 0.40692057680126537
      front_back: 0.7016852711054744
      left_right: 0.29694496659796576
    optimiser.start_vector: c
- recipe: recipes/quadratot/sim_hyperneat.yaml
  seeds:
  - 1
  - 2
  - 3
  - 4
  - 5
  - 6
  - 7
  - 8
  - 9
  - 10
failure:
  on_failure: continue
  max_retries: 1

"""HyperNEAT (QuadraTot): neat-python evolves CPPNs; each CPPN paints the connection weights
of a small substrate network, the gait controller, from the positions of its nodes.

Substrate: three input nodes (sin and cos of the gait phase, and a bias) on a line behind the
robot, and one output node per servo at the servo's place on the body (inner joints half way
out along each diagonal, outer joints at its end, the centre hip in the middle). The weight
from input j to output i is the CPPN's output for (x_j, y_j, x_i, y_i), expressed only above
`threshold`. One genome is one trial; after a generation's last tell, NEAT breeds the next.

A trial's parameters are `weights` (9 x 3, what the robot runs: `model: cppn`) and `genome`
(the CPPN itself, so the log holds every genome). neat-python draws from Python's global
`random`; each use here is seeded from (seed, generation) and the global state restored, so
the optimiser remains a pure function of its tells and a resumed run breeds the same genomes.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.extras import Extra
from gaitctl.core.optimiser import Optimiser
from gaitctl.core.space import Fixed, ParameterSpace, Structured
from gaitctl.core.trial import FinishedTrial

INPUTS = [(-1.0, -1.5), (0.0, -1.5), (1.0, -1.5)]  # sin phase, cos phase, bias
_LEGS = [(1, 1), (1, -1), (-1, 1), (-1, -1)]  # front left, front right, back left, back right
OUTPUTS = [(0.5 * x, 0.5 * y) for x, y in _LEGS] + [(1.0 * x, 1.0 * y) for x, y in _LEGS] + [(0.0, 0.0)]
DIMENSIONS = ("weights", "genome")


NEAT = Extra("quadratot", ("neat",), "neat-python")


class HyperNEATConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    population: int = Field(12, ge=2, le=500, description="genomes per generation")
    threshold: float = Field(0.2, ge=0, lt=1, description="CPPN outputs below this express no connection")
    weight_scale: float = Field(3.0, gt=0, description="largest substrate weight")


@contextmanager
def _seeded(*key: int) -> Iterator[None]:
    state = random.getstate()
    random.seed(int(np.random.SeedSequence(list(key)).generate_state(1)[0]))
    try:
        yield
    finally:
        random.setstate(state)


class HyperNEAT(Optimiser):
    handles_structured = True
    Config = HyperNEATConfig

    @classmethod
    def needs(cls, config: HyperNEATConfig) -> tuple[Extra, ...]:
        return (NEAT,)

    @classmethod
    def check(cls, config: HyperNEATConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        wanted = [n for n in DIMENSIONS if not isinstance(space.dimensions.get(n), Structured)]
        others = [n for n, d in space.dimensions.items() if n not in DIMENSIONS and not isinstance(d, Fixed)]
        if wanted or others:
            return [((), "hyperneat searches a space of exactly two structured dimensions, "
                          "weights: {structured: true} and genome: {structured: true}")]
        return []

    def __init__(self, config: HyperNEATConfig | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        import neat

        self._neat = neat
        path = resources.files(__package__) / "hyperneat.ini"
        self.neat_config = neat.Config(neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet,
                                       neat.DefaultStagnation, str(path))
        self.neat_config.pop_size = self.config.population
        self.generation = 0
        with _seeded(seed, 6, 0):
            self.population = neat.Population(self.neat_config)
        self._members = sorted(self.population.population.items())
        self._told = 0

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        _, genome = self._members[self._told]
        return {"weights": self.substrate_weights(genome), "genome": serialise(genome)}

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        _, genome = self._members[self._told]
        genome.fitness = trial.score if trial.score is not None else min(
            [t.score for t in self.completed] or [0.0])
        self._told += 1
        if self._told == len(self._members):
            self._breed()

    def describe(self) -> dict[str, Any]:
        return {"population": self.config.population, "substrate": {"inputs": INPUTS, "outputs": OUTPUTS}}

    def substrate_weights(self, genome) -> list[list[float]]:
        network = self._neat.nn.FeedForwardNetwork.create(genome, self.neat_config)
        c = self.config
        weights = []
        for xo, yo in OUTPUTS:
            row = []
            for xi, yi in INPUTS:
                value = float(np.clip(network.activate([xi, yi, xo, yo])[0], -1.0, 1.0))
                strength = (abs(value) - c.threshold) / (1 - c.threshold)
                row.append(round(float(np.sign(value) * c.weight_scale * strength), 12) if abs(value) > c.threshold else 0.0)
            weights.append(row)
        return weights

    def _breed(self) -> None:
        population, config = self.population, self.neat_config
        with _seeded(self.seed, 6, self.generation + 1):
            population.population = population.reproduction.reproduce(config, population.species,
                                                                      config.pop_size, population.generation)
            if not population.species.species:
                population.population = population.reproduction.create_new(config.genome_type, config.genome_config,
                                                                           config.pop_size)
            population.species.speciate(config, population.population, population.generation)
        population.generation += 1
        self.generation += 1
        self._members = sorted(population.population.items())
        self._told = 0


def serialise(genome) -> dict[str, Any]:
    """A CPPN genome as plain JSON: its nodes and its connections."""
    return {
        "key": genome.key,
        "nodes": {str(k): {"activation": n.activation, "aggregation": n.aggregation, "bias": n.bias,
                           "response": n.response} for k, n in sorted(genome.nodes.items())},
        "connections": [{"in": k[0], "out": k[1], "weight": c.weight, "enabled": c.enabled}
                        for k, c in sorted(genome.connections.items())],
    }

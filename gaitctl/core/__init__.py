"""Layer 1, the core: the recipe model, parameter spaces and constraints, YAML sources and located
errors, hardware profiles, the registry, and the interfaces every optimiser, robot and tracker
implements. It imports nothing else of gaitctl."""

"""The physics-free core: the plugin hooks and registry, the phase and law contracts, parameters,
scenarios (TOML into frozen objects) and the model cross-checks made before any mesh exists."""

"""The ball world: pure functions of `(key, state, action, params)`, one idea a module.

params (EnvParams), state (EnvState), geometry, dynamics (motion and collision), rewards, sensing (the
detector), render (the egocentric image), features (a flat sensor), scenarios (episode generators),
environment (the bundle with gymnax's step contract), spaces, registry (named scenarios).
"""

"""A trained policy outside training: loading a run's policy (run_policy), naming one for the comparison
(methods: a planner, a run folder or `pretrained:NAME`), the policies shipped with the package (pretrained),
and serialized programs for a robot (export) with their loader that needs only jax (loader).
"""

"""Adapters to the libraries around jaxplan, each an optional extra.

- `jaxplan.compat.gymnasium`: `GymnasiumEnv` and `GymnasiumVectorEnv`, for SB3, CleanRL and
  anything else that speaks Gymnasium (`pip install jaxplan[gymnasium]`).
- `jaxplan.compat.gymnax`: gymnax environments by name for the trainer (`gymnax:CartPole-v1`)
  and `LegacyStep`, the five-value step of gymnax 0.x that rejax and PureJaxRL expect
  (`pip install jaxplan[gymnax]`).

The ball world needs no adapter for gymnax 1.x: its step is gymnax's, and its spaces are
gymnax's classes once gymnax is imported (`jaxplan.world.spaces`).
"""

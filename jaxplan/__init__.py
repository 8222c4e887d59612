"""jaxplan: local trajectory planning among moving obstacles with deep Q-learning, in JAX."""

from jaxplan import dynamics, geometry, render, rewards, scenarios, spaces
from jaxplan.dynamics import ObstacleMotion, bouncing_motion
from jaxplan.environment import Environment
from jaxplan.params import EnvParams
from jaxplan.registry import make, register, registered
from jaxplan.render import egocentric_image
from jaxplan.state import EnvState, new_state

__all__ = [
    "EnvParams", "EnvState", "Environment", "ObstacleMotion", "bouncing_motion", "dynamics",
    "egocentric_image", "geometry", "make", "new_state", "register", "registered", "render",
    "rewards", "scenarios", "spaces",
]
__version__ = "0.1.0"

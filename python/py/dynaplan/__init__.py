"""dynaplan from Python: Gymnasium environments over the batched household world
(:class:`VectorEnv`, :class:`Env`) and the data engine's jobs (:func:`evaluate`,
:func:`synthesize`, :func:`compare`, :func:`merge`, :func:`replay`); ``dynaplan.ray`` runs
sharded synthesis on a Ray cluster. See docs/python.md."""

import gymnasium as _gym

from .agents import Request
from .env import Env, VectorEnv
from .jobs import compare, evaluate, merge, replay, synthesize
from .spaces import ActionSpace, ContextSpace, ImageSpace

__all__ = [
    "ActionSpace",
    "ContextSpace",
    "Env",
    "ImageSpace",
    "Request",
    "VectorEnv",
    "compare",
    "evaluate",
    "merge",
    "replay",
    "synthesize",
]

# `gymnasium.make("dynaplan/Env-v0", **options)`, `gymnasium.make_vec("dynaplan/Env-v0", n, **options)`.
if "dynaplan/Env-v0" not in _gym.registry:
    _gym.register(
        id="dynaplan/Env-v0",
        entry_point="dynaplan.env:Env",
        vector_entry_point="dynaplan.env:VectorEnv",
        nondeterministic=False,
    )

"""dynaplan from Python: Gymnasium environments over the batched household world
(:class:`VectorEnv`, :class:`Env`) and the data engine's jobs (:func:`evaluate`,
:func:`synthesize`, :func:`compare`, :func:`merge`, :func:`replay`); ``dynaplan.ray`` runs
sharded synthesis on a Ray cluster. See docs/python.md."""

import os as _os
from pathlib import Path as _Path

# The engine's assets: $DYNAPLAN_ASSETS if set, else the copy inside this package (a wheel
# carries it; in a checkout it is a link to assets/), so an installed package works from any
# folder. The engine reads the variable (jobs, replay and environments alike); set here, it is
# also what subprocesses such as the `dynaplan` CLI see.
_BUNDLED = _Path(__file__).resolve().parent / "assets"
if not _os.environ.get("DYNAPLAN_ASSETS") and (_BUNDLED / "robots" / "humanoid.urdf").is_file():
    _os.environ["DYNAPLAN_ASSETS"] = str(_BUNDLED)

import gymnasium as _gym  # noqa: E402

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

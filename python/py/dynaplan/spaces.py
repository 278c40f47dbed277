"""Gymnasium spaces of dynaplan's observations and actions.

The context a planner is given is a JSON object (a dict), not an array, and an action is the
text of a primitive call or a ``{"primitive", "args"}`` dict: both get a space of their own
that checks the shape of its members and samples plausible ones.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

# The built-in primitives and their arities (SPEC section 3); plugins may add more, which the
# engine accepts as actions like any other.
PRIMITIVES: dict[str, int] = {
    "GRASP": 1,
    "PLACE_ON_TOP": 2,
    "PLACE_INSIDE": 2,
    "NAVIGATE_TO": 1,
    "RELEASE": 0,
    "OPEN": 1,
    "CLOSE": 1,
    "TOGGLE_ON": 1,
    "TOGGLE_OFF": 1,
    "WAIT": 0,
    "WAIT_FOR_COOKED": 1,
    "WAIT_FOR_WASHED": 1,
    "WAIT_FOR_FROZEN": 1,
    "WIPE": 2,
    "CUT": 1,
    "SOAK_UNDER": 2,
    "SOAK_INSIDE": 2,
    "FILL_WITH": 2,
    "POUR_INTO": 2,
    "SPREAD": 2,
    "DONE": 0,
}

# Fields every planner context has (SPEC section 4).
CONTEXT_FIELDS = ("task_instruction", "goal_condition", "object_list")


class ContextSpace(spaces.Space):
    """Planner contexts: JSON objects with the contract's fields."""

    def __init__(self, seed: int | np.random.Generator | None = None):
        super().__init__(shape=None, dtype=None, seed=seed)

    @property
    def is_np_flattenable(self) -> bool:
        return False

    def contains(self, x: Any) -> bool:
        return isinstance(x, dict) and all(k in x for k in CONTEXT_FIELDS)

    def sample(self, mask: Any = None, probability: Any = None) -> dict:
        # A context-shaped dict: the space cannot invent a world.
        return {
            "task_instruction": "",
            "goal_condition": "",
            "object_list": [],
        }

    def __repr__(self) -> str:
        return "ContextSpace()"

    def __eq__(self, other: Any) -> bool:
        return isinstance(other, ContextSpace)


class ImageSpace(spaces.Space):
    """RGB images (uint8, H x W x 3) whose longer side is at most ``max_side`` pixels: the
    semantic map keeps the floor plan's aspect ratio, so its shape differs between scenes."""

    def __init__(self, max_side: int, seed: int | np.random.Generator | None = None):
        self.max_side = int(max_side)
        super().__init__(shape=None, dtype=np.uint8, seed=seed)

    @property
    def is_np_flattenable(self) -> bool:
        return False

    def contains(self, x: Any) -> bool:
        return (
            isinstance(x, np.ndarray)
            and x.dtype == np.uint8
            and x.ndim == 3
            and x.shape[2] == 3
            and 0 < max(x.shape[0], x.shape[1]) <= self.max_side
        )

    def sample(self, mask: Any = None, probability: Any = None) -> np.ndarray:
        s = self.max_side
        return self.np_random.integers(0, 256, size=(s, s, 3), dtype=np.uint8)

    def __repr__(self) -> str:
        return f"ImageSpace(max_side={self.max_side})"

    def __eq__(self, other: Any) -> bool:
        return isinstance(other, ImageSpace) and other.max_side == self.max_side


class ActionSpace(spaces.Space):
    """Actions: the primitive call as text (``"GRASP(apple.n.01_1)"``) or a dict
    ``{"primitive": "GRASP", "args": ["apple.n.01_1"]}``. Membership checks the form only:
    whether the call is executable is the world's business (an invalid step, with its reason)."""

    def __init__(self, objects: list[str] | None = None, seed: int | np.random.Generator | None = None):
        self.objects = list(objects or [])
        super().__init__(shape=None, dtype=None, seed=seed)

    @property
    def is_np_flattenable(self) -> bool:
        return False

    def contains(self, x: Any) -> bool:
        if isinstance(x, str):
            return True
        return (
            isinstance(x, dict)
            and isinstance(x.get("primitive"), str)
            and isinstance(x.get("args", []), (list, tuple))
        )

    def sample(self, mask: Any = None, probability: Any = None) -> str:
        names = list(PRIMITIVES)
        name = names[int(self.np_random.integers(len(names)))]
        pool = self.objects or ["robot"]
        args = [pool[int(self.np_random.integers(len(pool)))] for _ in range(PRIMITIVES[name])]
        return f"{name}({', '.join(args)})"

    def __repr__(self) -> str:
        return "ActionSpace()"

    def __eq__(self, other: Any) -> bool:
        return isinstance(other, ActionSpace)


def action_text(action: Any) -> str:
    """The text the engine reads for ``action``: a string as it is, a dict as JSON, anything
    else as its ``repr`` (which the engine then reports as an invalid step, with the reason)."""
    import json

    if isinstance(action, str):
        return action
    if isinstance(action, dict):
        try:
            return json.dumps(action, default=str)
        except (TypeError, ValueError):
            return repr(action)
    return repr(action)

"""Python planners inside the engine's jobs.

A planner is a callable that receives every episode waiting for a decision at once, as a list
of :class:`Request` (the context dict, exactly what a chat model would be sent, and its images
as PNG bytes), and returns one action per request, in order: the primitive call as text
(``"GRASP(apple.n.01_1)"``), a ``{"primitive", "args"}`` dict, or ``None`` (no answer). An
exception, a wrong number of answers or a ``None`` is an *agent fault* of the episodes
concerned: a PARSE_ERROR step counted in the episode's ``agent.faults``; the run goes on.
"""

from __future__ import annotations

import json
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from .spaces import action_text


@dataclass(frozen=True)
class Request:
    """One episode waiting for its next action."""

    episode: int
    step: int
    context: dict
    images: dict[str, bytes]


Planner = Callable[[list[Request]], Sequence[Any]]


def _fault(e: BaseException) -> str:
    last = traceback.extract_tb(e.__traceback__)[-1:] if e.__traceback__ else []
    where = f" at {last[0].filename}:{last[0].lineno}" if last else ""
    return f"python agent raised {type(e).__name__}: {e}{where}"


def engine_hook(planner: Planner) -> Callable[[list[tuple]], list[tuple[str, bool]]]:
    """The function the engine calls: requests in, ``(text, is_fault)`` pairs out."""

    def hook(items: list[tuple]) -> list[tuple[str, bool]]:
        reqs = [Request(e, s, json.loads(c), dict(imgs)) for e, s, c, imgs in items]
        try:
            answers = list(planner(reqs))
        except Exception as e:  # an agent fault, counted per episode
            return [(_fault(e), True)] * len(reqs)
        if len(answers) != len(reqs):
            msg = f"python agent returned {len(answers)} actions for {len(reqs)} episodes"
            return [(msg, True)] * len(reqs)
        return [
            ("python agent returned no action", True) if a is None else (action_text(a), False)
            for a in answers
        ]

    return hook

"""Gymnasium environments over one batched dynaplan world.

``VectorEnv`` is a ``gymnasium.vector.VectorEnv`` whose sub-environments are the slots of one
engine world (stepped together, in one call into the engine); ``Env`` is a single
``gymnasium.Env``. See ``docs/python.md`` for observations, actions, rewards and infos.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from . import _native
from .spaces import ActionSpace, ContextSpace, ImageSpace, action_text

try:  # contexts are large JSON objects: orjson decodes them several times faster
    from orjson import loads as _loads
except ImportError:  # pragma: no cover - the package depends on orjson; json works too
    _loads = json.loads

# Infos of every step, with their numpy dtypes (vector infos are arrays with `_key` masks).
INFO_FIELDS = {
    "episode": np.int64,
    "step": np.int64,
    "status": object,
    "reason": object,
    "message": object,
    "goal_progress": np.float64,
    "success": np.bool_,
    "srs": np.float64,
    "end": object,
    "state_hash": object,
}


def world_options(
    *,
    split: str | None = None,
    combos: list[int] | None = None,
    seed: int = 0,
    perturb: str | None = None,
    observability: str = "observed",
    min_visible_pixels: int = 4,
    semantic_map: bool = True,
    scene_graph: bool = True,
    episodic: bool = True,
    k: int = 5,
    images: bool = True,
    map_size: int = 224,
    view_size: tuple[int, int] = (224, 224),
    symbolic: bool = False,
    jitter: float = 0.0,
    clutter: int = 0,
    threads: int = 1,
    record: str | None = None,
    assets: str | None = None,
    splits: str | None = None,
    agent: str = "python",
) -> dict:
    """The options of a world, as the engine reads them (the CLI's flags of ``dynaplan run``)."""
    return {
        "split": split,
        "combos": combos,
        "seed": int(seed),
        "perturb": perturb,
        "memory": {
            "observability": observability,
            "min_visible_pixels": int(min_visible_pixels),
            "semantic_map": semantic_map,
            "scene_graph": scene_graph,
            "episodic": episodic,
            "k": int(k),
            "images": images,
            "map_size": int(map_size),
            "view_size": [int(view_size[0]), int(view_size[1])],
        },
        "symbolic": symbolic,
        "jitter": float(jitter),
        "clutter": int(clutter),
        "threads": int(threads),
        "record": None if record is None else str(record),
        "assets": None if assets is None else str(assets),
        "splits": None if splits is None else str(splits),
        "agent": agent,
    }


class _Slots:
    """The engine world and what Python keeps per slot: the last observation's data (so a
    terminal step can return it again, as new objects) and the last goal progress."""

    def __init__(self, num_envs: int, options: dict):
        self.options = options
        mem = options["memory"]
        self.images = bool(mem["images"])
        self.map_on = self.images and bool(mem["semantic_map"])
        self.frames_on = self.images and bool(mem["episodic"])
        self.view_hw = (int(mem["view_size"][1]), int(mem["view_size"][0]))
        self.map_size = int(mem["map_size"])
        self.world = _native.World(json.dumps(options), num_envs, options["agent"], self.images)
        self.num_envs = num_envs
        self.last_obs: list[Any] = [None] * num_envs
        self.episode = [-1] * num_envs
        self.progress = [0.0] * num_envs

    def observation_space(self) -> spaces.Dict:
        d: dict[str, spaces.Space] = {"context": ContextSpace()}
        if self.images:
            h, w = self.view_hw
            view = spaces.Box(0, 255, (h, w, 3), np.uint8)
            d["egocentric"] = view
            if self.map_on:
                d["semantic_map"] = ImageSpace(self.map_size)
            if self.frames_on:
                d["episodic_frames"] = spaces.Sequence(view, stack=True)
        return spaces.Dict(d)

    def start(self, j: int) -> None:
        ended = self.world.start(j)
        if ended is not None:
            t = json.loads(ended)
            raise RuntimeError(f"episode {t['episode']} cannot be grounded: {t.get('ground_error')}")
        self.progress[j] = self.world.initial_progress(j)

    def capture(self, j: int) -> None:
        """Keep slot j's current context and images (as the engine holds them now)."""
        ctx = self.world.context(j)
        if ctx is None:
            raise RuntimeError(f"slot {j} has no live episode")
        images = self.world.images(j) if self.images else []
        self.last_obs[j] = (ctx[2], images)
        self.episode[j] = int(ctx[0])

    def obs(self, j: int) -> dict:
        """Slot j's last observation, built anew (no object shared with an earlier one)."""
        text, images = self.last_obs[j]
        out: dict[str, Any] = {"context": _loads(text)}
        if not self.images:
            return out
        arrays = {n: np.frombuffer(b, np.uint8).reshape(h, w, 3) for n, h, w, b in images}
        out["egocentric"] = arrays["egocentric"]
        if self.map_on:
            out["semantic_map"] = arrays["semantic_map"]
        if self.frames_on:
            frames = [a for n, a in arrays.items() if n.startswith("egocentric_before_step_")]
            h, w = self.view_hw
            out["episodic_frames"] = np.stack(frames) if frames else np.zeros((0, h, w, 3), np.uint8)
        return out

    def outcome(self, j: int, step: dict | None, traj: dict | None) -> tuple[float, dict]:
        """Reward (change in goal progress) and infos of slot j's step."""
        info: dict[str, Any] = {"episode": self.episode[j], "step": 0}
        reward = 0.0
        if step is not None:
            reward = float(step["progress"]) - self.progress[j]
            self.progress[j] = float(step["progress"])
            info.update(
                step=int(step["step"]),
                status=step["status"],
                reason=step.get("reason"),
                message=step.get("message"),
                state_hash=step.get("state_hash"),
            )
        info["goal_progress"] = self.progress[j]
        if traj is not None:
            info.update(
                episode=int(traj["episode"]),
                success=bool(traj["success"]),
                srs=float(traj["srs"]),
                end=traj.get("end"),
                agent=traj.get("agent"),
            )
        return reward, info


def _ended(traj_text: str | None) -> dict | None:
    return None if traj_text is None else _loads(traj_text)


def batch_infos(infos: list[dict]) -> dict[str, Any]:
    """Vector infos (Gymnasium's layout): per key, an array over the envs and a ``_key`` mask of
    the envs that have it."""
    out: dict[str, Any] = {}
    n = len(infos)
    keys = list(dict.fromkeys(k for i in infos for k in i))
    for k in keys:
        mask = np.array([k in i for i in infos], dtype=np.bool_)
        vals = [i.get(k) for i in infos]
        dtype = INFO_FIELDS.get(k, object)
        if dtype is object:
            arr = np.empty(n, dtype=object)
            for j, v in enumerate(vals):
                arr[j] = v
        else:
            arr = np.zeros(n, dtype=dtype)
            for j, v in enumerate(vals):
                if v is not None:
                    arr[j] = v
        out[k] = arr
        out["_" + k] = mask
    return out


class VectorEnv(gym.vector.VectorEnv):
    """``num_envs`` episodes stepped together in one dynaplan world (Gymnasium 1.x API).

    Slot ``j``'s ``n``-th episode since a seeded reset is episode ``j + n * num_envs`` of the
    run seeded ``seed``, so a ``reset(seed=S)`` followed by one episode per slot runs exactly
    the episodes of ``dynaplan run --seed S --episodes num_envs``. Autoreset is
    ``NEXT_STEP``: the step after a slot's episode ended starts its next episode (that slot's
    action is ignored, its reward is 0 and ``terminated``/``truncated`` are False).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **options: Any):
        self._slots = _Slots(int(num_envs), world_options(**options))
        self.num_envs = int(num_envs)
        self.single_observation_space = self._slots.observation_space()
        self.single_action_space = ActionSpace()
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=np.bool_)
        self._closed_world = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError("seed: one run seed (an int) for the whole world; episodes differ by index")
        super().reset(seed=seed)
        self._slots.world.reset(None if seed is None else int(seed))
        for j in range(self.num_envs):
            self._slots.start(j)
        self._slots.world.advance()
        self._autoreset[:] = False
        infos = []
        for j in range(self.num_envs):
            self._slots.capture(j)
            infos.append(self._slots.outcome(j, None, None)[1])
        return self._batch([self._slots.obs(j) for j in range(self.num_envs)]), batch_infos(infos)

    def step(self, actions):
        if len(actions) != self.num_envs:
            raise ValueError(f"expected {self.num_envs} actions, got {len(actions)}")
        restarted = self._autoreset.copy()
        for j in range(self.num_envs):
            if restarted[j]:
                self._slots.start(j)
            else:
                self._slots.world.answer(j, action_text(actions[j]))
        ended = [_ended(t) for t in self._slots.world.advance()]
        rewards = np.zeros(self.num_envs, dtype=np.float64)
        terminated = np.zeros(self.num_envs, dtype=np.bool_)
        truncated = np.zeros(self.num_envs, dtype=np.bool_)
        infos = []
        for j in range(self.num_envs):
            traj = ended[j]
            if restarted[j]:
                self._slots.capture(j)
                _, info = self._slots.outcome(j, None, None)
            elif traj is not None:
                step = traj["steps"][-1] if traj["steps"] else None
                rewards[j], info = self._slots.outcome(j, step, traj)
                truncated[j] = traj.get("end") == "max_steps"
                terminated[j] = not truncated[j]
            else:
                self._slots.capture(j)
                step = _loads(self._slots.world.last_step(j))
                rewards[j], info = self._slots.outcome(j, step, None)
            infos.append(info)
        self._autoreset = terminated | truncated
        obs = self._batch([self._slots.obs(j) for j in range(self.num_envs)])
        return obs, rewards, terminated, truncated, batch_infos(infos)

    def _batch(self, items: list[dict]) -> dict:
        out: dict[str, Any] = {}
        for key in self.single_observation_space.spaces:
            vals = [o[key] for o in items]
            out[key] = np.stack(vals) if key == "egocentric" else tuple(vals)
        return out

    def close_extras(self, **kwargs: Any) -> None:
        if not self._closed_world:
            self._slots.world.close()
            self._closed_world = True


class Env(gym.Env):
    """One dynaplan episode at a time (a ``gymnasium.Env``), with the options of
    :class:`VectorEnv`. Episode ``n`` after ``reset(seed=S)`` is episode ``n`` of the run seeded
    ``S``; after an episode ends, ``reset()`` starts the next one."""

    metadata = {"render_modes": []}

    def __init__(self, **options: Any):
        self._slots = _Slots(1, world_options(**options))
        self.observation_space = self._slots.observation_space()
        self.action_space = ActionSpace()
        self._live = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._slots.world.reset(int(seed))
        self._slots.start(0)
        self._slots.world.advance()
        self._slots.capture(0)
        self._live = True
        _, info = self._slots.outcome(0, None, None)
        return self._slots.obs(0), info

    def step(self, action):
        if not self._live:
            raise RuntimeError("the episode has ended: call reset() first")
        self._slots.world.answer(0, action_text(action))
        traj = _ended(self._slots.world.advance()[0])
        if traj is not None:
            self._live = False
            step = traj["steps"][-1] if traj["steps"] else None
            reward, info = self._slots.outcome(0, step, traj)
            truncated = traj.get("end") == "max_steps"
            return self._slots.obs(0), reward, not truncated, truncated, info
        self._slots.capture(0)
        reward, info = self._slots.outcome(0, _loads(self._slots.world.last_step(0)), None)
        return self._slots.obs(0), reward, False, False, info

    def close(self):
        self._slots.world.close()

"""The Gymnasium environments: the real checker, the vector API, malformed actions, rewards,
autoreset, and the same trajectory and observations as the CLI's `run`."""

from __future__ import annotations

import io
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import dynaplan
from conftest import need


def test_single_env_passes_the_gymnasium_checker():
    # Made through the registry, so the env has a spec (deterministic) and the checker also
    # compares the observations of equally seeded resets and steps.
    env = gym.make("dynaplan/Env-v0", combos=[0, 1], symbolic=True, view_size=(64, 48), map_size=64)
    assert env.unwrapped.spec is not None
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_vector_env_is_a_gymnasium_vector_env_with_array_images():
    env = dynaplan.VectorEnv(3, combos=[0, 1, 2], symbolic=True, view_size=(80, 60), map_size=96)
    assert isinstance(env, gym.vector.VectorEnv)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, infos = env.reset(seed=5)
    assert obs in env.observation_space
    assert obs["egocentric"].shape == (3, 60, 80, 3) and obs["egocentric"].dtype == np.uint8
    for j in range(3):
        ctx = obs["context"][j]
        assert {"task_instruction", "object_list", "scene_graph"} <= set(ctx)
        m = obs["semantic_map"][j]
        assert m.dtype == np.uint8 and m.ndim == 3 and m.shape[2] == 3 and max(m.shape[:2]) == 96
        assert obs["episodic_frames"][j].shape == (0, 60, 80, 3)
        assert infos["episode"][j] == j
    obs, rew, term, trunc, infos = env.step(["WAIT()"] * 3)
    # The view the first context showed is now the episodic frame before step 1.
    assert all(f.shape == (1, 60, 80, 3) for f in obs["episodic_frames"])
    assert list(infos["status"]) == ["Success"] * 3, infos
    env.close()


def test_images_off_gives_contexts_only():
    env = dynaplan.VectorEnv(2, combos=[0], symbolic=True, images=False)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"context"}
    assert obs["context"][0]["attached_images"] == []


MALFORMED = [
    "GRASP(",
    "",
    "FLY_TO(moon.n.01_1)",
    "GRASP(no_such_thing.n.01_1)",
    {"args": ["x"]},
    {"primitive": 3},
    42,
    None,
    "PLACE_ON_TOP(a)",
]


def test_malformed_actions_are_invalid_steps_with_reasons():
    env = dynaplan.VectorEnv(len(MALFORMED), combos=[0], symbolic=True, images=False)
    env.reset(seed=1)
    obs, rew, term, trunc, infos = env.step(MALFORMED)
    for j, a in enumerate(MALFORMED):
        assert infos["status"][j] == "Failure", (a, infos["status"][j])
        assert infos["reason"][j] in {"PARSE_ERROR", "INVALID_ACTION"}, (a, infos["reason"][j])
        assert infos["message"][j], a
        assert rew[j] == 0.0
        hist = obs["context"][j]["execution_history_tail"]
        assert hist and hist[-1]["status"] == "Failure", hist
    assert not term.any() and not trunc.any()


def test_episode_end_truncation_and_next_step_autoreset():
    env = dynaplan.VectorEnv(2, combos=[0], symbolic=True, images=False)
    env.reset(seed=2)
    for _ in range(500):
        obs, rew, term, trunc, infos = env.step(["WAIT()", "WAIT()"])
        if trunc.any() or term.any():
            break
    assert trunc.all() and not term.any(), "waiting forever hits the step limit"
    assert (infos["end"] == "max_steps").all() and not infos["success"].any()
    obs, rew, term, trunc, infos = env.step(["ignored", "ignored"])
    assert (rew == 0).all() and not term.any() and not trunc.any()
    assert list(infos["episode"]) == [2, 3], "slot j's next episode is j + num_envs"
    assert all(o["execution_history_tail"] == [] for o in obs["context"])


def _png_rgb(path: Path) -> np.ndarray:
    try:
        from PIL import Image
    except ImportError:
        need("Pillow", "decoding the CLI's PNGs to compare them with the env's arrays")
    return np.asarray(Image.open(io.BytesIO(path.read_bytes())).convert("RGB"))


@pytest.mark.parametrize("planner", ["oracle", "belief"])
def test_seeded_vector_env_follows_the_cli_run_step_for_step(cli, tmp_path, planner):
    out = tmp_path / "run"
    cli("run", "--planner", planner, "--episodes", "2", "--seed", "7", "--save-contexts", "--out", out)
    trajs = [json.loads(l) for l in (out / "trajectories.jsonl").read_text().splitlines()]
    env = dynaplan.VectorEnv(2, seed=7)
    obs, infos = env.reset(seed=7)
    start = list(infos["goal_progress"])
    n = max(t["num_steps"] for t in trajs)
    totals = np.zeros(2)
    done = [False, False]
    for s in range(n):
        for j, t in enumerate(trajs):
            if done[j] or planner == "oracle":  # the oracle reads no context: none saved
                continue
            d = out / "steps" / f"ep{j:05d}"
            assert obs["context"][j] == json.loads((d / f"step{s + 1:03d}.json").read_text()), (j, s)
            if s < 3:
                assert np.array_equal(obs["egocentric"][j], _png_rgb(d / f"step{s + 1:03d}_view.png"))
                assert np.array_equal(obs["semantic_map"][j], _png_rgb(d / f"step{s + 1:03d}_map.png"))
        # The CLI planner's action with its rationale (the history shows what the agent said).
        actions = [
            {"primitive": t["steps"][s]["action"], "rationale": t["steps"][s]["rationale"],
             "confidence": t["steps"][s]["confidence"]} if s < t["num_steps"] else "WAIT()"
            for t in trajs
        ]
        obs, rew, term, trunc, infos = env.step(actions)
        for j, t in enumerate(trajs):
            if done[j]:
                continue
            rec = t["steps"][s]
            assert infos["status"][j] == rec["status"] and infos["reason"][j] == rec.get("reason")
            assert infos["state_hash"][j] == rec["state_hash"], (j, s)
            totals[j] += rew[j]
            if s + 1 == t["num_steps"]:
                assert term[j] or trunc[j]
                assert bool(infos["success"][j]) == t["success"]
                done[j] = True
    for j, t in enumerate(trajs):
        # Rewards add up to the episode's change in goal progress.
        assert totals[j] == pytest.approx(t["goal_progress"] - start[j], abs=1e-6), j
    env.close()

"""The data engine's jobs from Python: a Python planner inside `evaluate` (metrics recomputed
from the trajectories, agent faults counted), the same folder as the CLI's `eval`, and env
recordings that `dynaplan replay --verify` re-simulates."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

import dynaplan
from dynaplan.spaces import PRIMITIVES


def valid_agent(seed: int):
    """Random primitives with arguments from each context's object list."""
    rng = random.Random(seed)
    seen: list[list[str]] = []

    def agent(reqs):
        out = []
        for r in reqs:
            seen.append(sorted(r.context))
            objs = r.context["object_list"]
            name = rng.choice([p for p in PRIMITIVES if p != "DONE"])
            args = [rng.choice(objs) for _ in range(PRIMITIVES[name])]
            out.append({"primitive": name, "args": args})
        return out

    agent.seen = seen
    return agent


def trajectories(out: Path) -> list[dict]:
    return [json.loads(l) for l in (out / "trajectories.jsonl").read_text().splitlines()]


def test_python_planner_drives_evaluate_and_the_metrics_match_a_recomputation(tmp_path):
    agent = valid_agent(0)
    m = dynaplan.evaluate(tmp_path / "ev", agent, combos=[0, 1, 2], episodes=3, perturb=None, bootstrap=50, symbolic=True)
    ts = trajectories(tmp_path / "ev")
    assert len(ts) == 3 and all(t["planner"] == "external:agent" for t in ts)
    assert m["episodes"] == 3
    assert m["sr"] == pytest.approx(sum(t["success"] for t in ts) / 3)
    assert m["goal_progress"] == pytest.approx(sum(t["goal_progress"] for t in ts) / 3)
    won = [t["num_steps"] for t in ts if t["success"]]
    assert m["steps_raw"] == (pytest.approx(sum(won) / len(won)) if won else None)
    invalid = [sum(s["status"] == "Failure" and not s["injected"] for s in t["steps"]) for t in ts]
    assert m["invalid_per_episode"] == pytest.approx(sum(invalid) / 3)
    # The agent was called with contexts only: the contract's fields, nothing of the true world.
    assert agent.seen and all("object_list" in keys and "state_hash" not in keys for keys in agent.seen)
    for name in ["metrics.json", "report.md", "report.html", "episodes.mcap", "summary.json"]:
        assert (tmp_path / "ev" / name).is_file(), name


def test_an_agent_that_raises_is_an_agent_fault_not_a_crash(tmp_path):
    calls = {"n": 0}

    def flaky(reqs):
        calls["n"] += 1
        if calls["n"] % 3 == 2:
            raise ValueError("model server hiccup")
        return ["WAIT()" for _ in reqs]

    dynaplan.evaluate(tmp_path / "ev", flaky, combos=[0], episodes=2, perturb=None, bootstrap=10, symbolic=True)
    ts = trajectories(tmp_path / "ev")
    faults = sum(t["agent"]["faults"] for t in ts)
    assert faults >= 1, [t["agent"] for t in ts]
    msgs = [s["message"] for t in ts for s in t["steps"] if s["reason"] == "PARSE_ERROR"]
    assert any("ValueError: model server hiccup" in m for m in msgs), msgs


def test_evaluate_writes_the_folder_the_cli_writes(cli, tmp_path):
    a, b = tmp_path / "cli", tmp_path / "py"
    cli("eval", "--planner", "belief", "--episodes", "3", "--seed", "4", "--bootstrap", "100", "--out", a)
    m = dynaplan.evaluate(b, "belief", episodes=3, seed=4, bootstrap=100)
    for name in ["trajectories.jsonl", "metrics.json", "summary.json", "report.md"]:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert m == json.loads((a / "metrics.json").read_text())
    c = dynaplan.compare([a, b], bootstrap=50)
    assert "text" in c


def test_a_recorded_env_episode_passes_replay_verify(cli, tmp_path):
    log = tmp_path / "env.mcap"
    env = dynaplan.VectorEnv(2, combos=[0, 3], seed=9, record=str(log), view_size=(64, 64), map_size=64)
    agent = valid_agent(1)
    obs, _ = env.reset(seed=9)
    ended = 0
    for _ in range(200):
        reqs = [dynaplan.Request(0, 0, c, {}) for c in obs["context"]]
        actions = agent(reqs)
        actions[1] = "GRASP("  # a malformed action is recorded and replayed too
        obs, rew, term, trunc, infos = env.step(actions)
        ended += int(term.sum() + trunc.sum())
        if ended >= 2:
            break
    env.close()
    assert ended >= 2
    out = cli("replay", "--verify", log)
    assert "step state hashes match the log" in out, out
    r = dynaplan.replay(log)
    assert r["divergence"] is None and r["episodes"] >= 2 and r["steps_checked"] > 0

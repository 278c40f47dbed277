"""TextWorld's Python API steps per second on this machine, for the side-by-side in
docs/performance.md (issue 26). A benchmark, not a test: it prints a Markdown table.

Runs in a venv of its own with `textworld` (it does not import dynaplan):

    python3 -m venv .venv-tw && .venv-tw/bin/pip install textworld==1.7.0
    .venv-tw/bin/python python/bench/textworld_steps.py [--sizes 1,64] [--work 2048]

It generates one game with TextWorld's generator (tw-make's `custom` defaults: 5 rooms, 10
objects, quest length 5, seed 1234; compiled with the bundled Inform 7 offline), then steps it
through `textworld.gym` (`TextworldBatchGymEnv`, auto reset, 50 steps an episode,
synchronous: one process) with a random admissible command each step (seed 0), the commands
taken from the `admissible_commands` infos it requests (the nearest thing to dynaplan's
context, which lists what can be acted on). One warm-up step, then about `--work` env steps
per size; a step of an env whose episode just ended (TextWorld's auto reset) is counted too.
"""

from __future__ import annotations

import argparse
import platform
import random
import tempfile
import time
from pathlib import Path

import textworld
import textworld.gym
from textworld import EnvInfos
from textworld.generator import compile_game, make_game


def game_file(folder: Path) -> str:
    options = textworld.GameOptions()
    options.nb_rooms, options.nb_objects, options.quest_length = 5, 10, 5
    options.seeds = 1234
    options.path = str(folder / "bench.z8")
    options.force_recompile = True
    return compile_game(make_game(options), options)


def rate(path: str, n: int, steps: int, asynchronous: bool) -> float:
    infos = EnvInfos(admissible_commands=True)
    env_id = textworld.gym.register_games(
        [path], infos, batch_size=n, auto_reset=True, max_episode_steps=50, asynchronous=asynchronous
    )
    env = textworld.gym.make(env_id)
    env.seed(0)
    rng = random.Random(0)
    _, info = env.reset()

    def one_step() -> None:
        nonlocal info
        cmds = [rng.choice(a) for a in info["admissible_commands"]]
        _, _, _, info = env.step(cmds)

    one_step()  # warm-up
    t0 = time.perf_counter()
    for _ in range(steps):
        one_step()
    dt = time.perf_counter() - t0
    env.close()
    return n * steps / dt


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="1,64")
    p.add_argument("--work", type=int, default=2048, help="env steps per size, about")
    p.add_argument("--asynchronous", action="store_true", help="one process per env (TextWorld's option)")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        path = game_file(Path(d))
        print(f"textworld {textworld.__version__}, python {platform.python_version()}, {platform.machine()}, "
              f"{'asynchronous' if a.asynchronous else 'synchronous'}")
        print("| envs | TextWorld steps/s |")
        print("|---:|---:|")
        for n in [int(x) for x in a.sizes.split(",")]:
            r = rate(path, n, max(2, a.work // n), a.asynchronous)
            print(f"| {n} | {r:,.0f} |", flush=True)


if __name__ == "__main__":
    main()

"""Env steps per second through `dynaplan.VectorEnv.step` against the same world stepped in
Rust (`dynaplan._native.bench_world`: the same `EnvWorld`, the same policy, no Python in the
loop), at 1, 64 and 1,024 envs, images off and on. A benchmark, not a test: it prints a
Markdown table (docs/performance.md quotes it).

    python python/bench/env_steps.py [--sizes 1,64,1024] [--symbolic] [--work 256]

Policy (both sides): slot j's action at its episode's step s is NAVIGATE_TO(object_list[s mod
len]); a slot whose episode ended starts its next one on the following step (Gymnasium's
NEXT_STEP autoreset), which is not counted as a step. Each size runs about `--work` env steps
per configuration (at least 2 steps of the world), after one warm-up step.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import dynaplan
from dynaplan import _native
from dynaplan.env import world_options


def policy(ctx: dict, s: int) -> str:
    objs = ctx["object_list"]
    return f"NAVIGATE_TO({objs[s % len(objs)]})" if objs else "WAIT()"


def python_rate(n: int, steps: int, opts: dict) -> float:
    env = dynaplan.VectorEnv(n, **opts)
    obs, _ = env.reset(seed=opts.get("seed", 0))
    count = [0] * n
    restart = [False] * n

    def one_step() -> int:
        nonlocal obs
        acts = [policy(c, count[j]) for j, c in enumerate(obs["context"])]
        taken = n - sum(restart)
        obs, _, term, trunc, _ = env.step(acts)
        for j in range(n):
            count[j] = 0 if restart[j] else count[j] + 1
        restart[:] = list(term | trunc)
        return taken

    one_step()  # warm-up
    t0 = time.perf_counter()
    taken = sum(one_step() for _ in range(steps))
    dt = time.perf_counter() - t0
    env.close()
    return taken / dt


def rust_rate(n: int, steps: int, opts: dict) -> float:
    o = world_options(**opts)
    secs, taken = _native.bench_world(json.dumps(o), n, steps + 1, bool(o["memory"]["images"]))
    return taken / secs


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="1,64,1024")
    p.add_argument("--work", type=int, default=256, help="env steps per configuration, about")
    p.add_argument("--symbolic", action="store_true")
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args()
    print(f"python {platform.python_version()}, {platform.machine()}, threads {a.threads}, "
          f"{'symbolic' if a.symbolic else 'physical'} mode")
    print("| envs | images | Rust steps/s | Python steps/s | Python / Rust |")
    print("|---:|:---:|---:|---:|---:|")
    for n in [int(x) for x in a.sizes.split(",")]:
        steps = max(2, a.work // n)
        for images in (False, True):
            opts = dict(seed=0, images=images, symbolic=a.symbolic, threads=a.threads)
            r = rust_rate(n, steps, opts)
            py = python_rate(n, steps, opts)
            print(f"| {n} | {'on' if images else 'off'} | {r:,.0f} | {py:,.0f} | {py / r:.0%} |", flush=True)


if __name__ == "__main__":
    main()

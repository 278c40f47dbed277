"""A random but valid agent driving a VectorEnv: each action is a primitive with the right
number of arguments, drawn from the context's object list.

    python python/examples/random_agent.py [--envs 8] [--steps 200]
"""

import argparse
import random

import dynaplan
from dynaplan.spaces import PRIMITIVES


def act(context: dict, rng: random.Random) -> dict:
    name = rng.choice(list(PRIMITIVES))
    args = [rng.choice(context["object_list"]) for _ in range(PRIMITIVES[name])]
    return {"primitive": name, "args": args}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--envs", type=int, default=8)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    rng = random.Random(a.seed)
    env = dynaplan.VectorEnv(a.envs, seed=a.seed, images=False, symbolic=True)
    obs, _ = env.reset(seed=a.seed)
    ended, ret = 0, 0.0
    for _ in range(a.steps):
        obs, reward, term, trunc, infos = env.step([act(c, rng) for c in obs["context"]])
        ret += float(reward.sum())
        ended += int((term | trunc).sum())
    print(f"{a.steps} steps x {a.envs} envs: {ended} episodes ended, summed reward {ret:.3f}")


if __name__ == "__main__":
    main()

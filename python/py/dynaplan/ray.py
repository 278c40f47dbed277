"""Sharded synthesis on a Ray cluster: ``dynaplan.ray.synthesize(out, shards=N, ...)`` runs
``synthesize(..., shard="I/N")`` for every I as a Ray task (each writing its own folder under
``shard_root``, a path every node can reach), retries a shard whose worker died or raised, and
merges the shard folders into ``out``: the merged folder equals the unsharded run byte for byte.

On a multi-node cluster (``ray start --head`` on one machine, ``ray start --address HEAD:6379``
on the others) call it with ``address="auto"`` from a node of the cluster; see
docs/scale-out.md. ``python -m dynaplan.ray OUT --shards N [--episodes E] [--stage S]`` does the
same from a shell.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any


def _shard(out: str, i: int, n: int, planner: Any, stage: int, kill_once: str | None, kw: dict) -> dict:
    """One shard, in a Ray worker. ``kill_once`` (fault injection for tests): if that file
    exists, the worker removes it and dies after writing the shard, before reporting."""
    import dynaplan

    summary = dynaplan.synthesize(out, planner, stage, shard=f"{i}/{n}", force=True, **kw)
    if kill_once and os.path.exists(kill_once):
        os.remove(kill_once)
        os._exit(17)
    return summary


def synthesize(
    out: str | os.PathLike,
    shards: int,
    planner: Any = "belief",
    stage: int = 1,
    *,
    shard_root: str | os.PathLike | None = None,
    max_retries: int = 2,
    address: str | None = None,
    force: bool = False,
    kill_once: dict[int, str] | None = None,
    **kw: Any,
) -> dict:
    """Synthesize in ``shards`` Ray tasks and merge. Returns the merged summary with, under
    ``"shards"``, each shard's summary. ``kw`` are :func:`dynaplan.synthesize`'s options."""
    import ray

    import dynaplan

    if shards < 1:
        raise ValueError("shards must be at least 1")
    if not ray.is_initialized():
        ray.init(address=address)
    root = Path(shard_root) if shard_root is not None else Path(f"{out}.shards")
    root.mkdir(parents=True, exist_ok=True)
    task = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=True)(_shard)
    dirs = [str(root / f"shard-{i}-of-{shards}") for i in range(shards)]
    kill = kill_once or {}
    refs = [task.remote(d, i, shards, planner, stage, kill.get(i), kw) for i, d in enumerate(dirs)]
    summaries = ray.get(refs)
    merged = dynaplan.merge(dirs, out, force=force)
    merged["shards"] = summaries
    return merged


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m dynaplan.ray", description=__doc__.split("\n\n")[0])
    p.add_argument("out")
    p.add_argument("--shards", type=int, required=True)
    p.add_argument("--stage", type=int, default=1)
    p.add_argument("--episodes", type=int)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--planner", default="belief")
    p.add_argument("--address", help="Ray cluster address (`auto` on a cluster node)")
    p.add_argument("--shard-root")
    p.add_argument("--force", action="store_true")
    a = p.parse_args(argv)
    kw = {"seed": a.seed}
    if a.episodes is not None:
        kw["episodes"] = a.episodes
    s = synthesize(a.out, a.shards, a.planner, a.stage, shard_root=a.shard_root, address=a.address, force=a.force, **kw)
    print(json.dumps({k: s[k] for k in s if k != "shards"}))


if __name__ == "__main__":
    main()

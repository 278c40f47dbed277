"""Sharded synthesis on a real local Ray cluster: 4 shards as Ray tasks, one worker killed
once (and the shard retried), merged into a folder equal to the unsharded run byte for byte."""

from __future__ import annotations

from pathlib import Path

import pytest

import dynaplan
from conftest import need


def files(root: Path) -> dict[str, bytes]:
    """Every file of a folder but its MCAP log (each shard keeps its own log)."""
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name != "episodes.mcap"
    }


def test_ray_sharded_synthesis_with_a_killed_shard_equals_the_unsharded_run(tmp_path):
    try:
        import ray
    except ImportError:
        need("ray", "pip install ray (the Ray synthesis test)")
    import dynaplan.ray as dray

    # Data URLs: messages.jsonl then names no folder (file URLs are absolute paths).
    opts = dict(episodes=8, seed=3, symbolic=True, view_size=(64, 64), map_size=64, image_urls="data")
    whole = tmp_path / "whole"
    dynaplan.synthesize(whole, "belief", 1, **opts)
    marker = tmp_path / "kill-shard-1"
    marker.write_text("die once")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        merged = dray.synthesize(
            tmp_path / "merged", 4, "belief", 1, shard_root=tmp_path / "shards", kill_once={1: str(marker)}, **opts
        )
    finally:
        ray.shutdown()
    assert not marker.exists(), "shard 1's first worker died"
    assert len(merged["shards"]) == 4 and merged["episodes"] == 8
    a, b = files(whole), files(tmp_path / "merged")
    assert sorted(a) == sorted(b)
    diff = [k for k in a if a[k] != b[k]]
    assert not diff, diff

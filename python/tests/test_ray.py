"""Sharded synthesis on a real local Ray cluster: 4 shards as Ray tasks, one worker killed
once (and the shard retried), merged into a folder equal to the unsharded run byte for byte."""

from __future__ import annotations

import json
import shutil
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

    # The default image URLs: messages.jsonl names sft/images/ by absolute path, as `file://`
    # URLs and in the `images` column (what the `datasets` Image feature TRL's loaders use
    # opens: a relative path would be read from the trainer's working folder). So the
    # unsharded run is written to the folder the merge then writes, and the bytes must match
    # with nothing rewritten by the test.
    opts = dict(episodes=8, seed=3, symbolic=True, view_size=(64, 64), map_size=64)
    out = tmp_path / "out"
    dynaplan.synthesize(out, "belief", 1, **opts)
    a = files(out)
    assert b"file://" in a["sft/messages.jsonl"]
    shutil.rmtree(out)
    marker = tmp_path / "kill-shard-1"
    marker.write_text("die once")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        merged = dray.synthesize(
            out, 4, "belief", 1, shard_root=tmp_path / "shards", kill_once={1: str(marker)}, **opts
        )
    finally:
        ray.shutdown()
    assert not marker.exists(), "shard 1's first worker died"
    assert len(merged["shards"]) == 4 and merged["episodes"] == 8
    b = files(out)
    assert sorted(a) == sorted(b)
    diff = [k for k in a if a[k] != b[k]]
    assert not diff, diff
    # The merged records name the merged folder's images.
    for line in (out / "sft" / "messages.jsonl").read_text().splitlines():
        for p in json.loads(line)["images"]:
            assert Path(p).is_absolute() and Path(p).parent == (out / "sft" / "images").absolute(), p
            assert Path(p).is_file(), p

"""The data engine's jobs, in-process: each writes the folder its CLI command writes and
returns what the command prints, as plain dicts."""

from __future__ import annotations

import json
import os
from typing import Any

from . import _native
from .agents import Planner, engine_hook
from .env import world_options


def _options(out: str | os.PathLike, planner: Any, kw: dict[str, Any]) -> tuple[dict, Any]:
    """Job options from keyword arguments (the CLI's flags, `_` for `-`)."""
    job_keys = {
        "episodes", "shard", "force", "resume", "window", "bootstrap", "stage", "guard", "noise",
        "image_urls", "reasoning",
    }
    job = {k: kw.pop(k) for k in list(kw) if k in job_keys}
    perturb = kw.pop("perturb", "default")
    batch = kw.pop("batch", 0)
    o = world_options(**kw)
    o.update(job, out=str(out), perturb=perturb, batch=int(batch))
    if "jitter" not in kw and "clutter" not in kw:
        o.pop("jitter")
        o.pop("clutter")
    hook = None
    if callable(planner):
        hook = engine_hook(planner)
        o["agent"] = kw.get("agent", getattr(planner, "__name__", "python"))
    else:
        o["planner"] = planner
    return o, hook


def evaluate(out: str | os.PathLike, planner: str | Planner = "belief", **kw: Any) -> dict:
    """``dynaplan eval``: the test split (or ``split=``/``combos=``) under the default
    perturbations (``perturb=None`` for none), writing trajectories.jsonl, summary.json,
    metrics.json, report.md, report.html and episodes.mcap to ``out``. Returns the metrics."""
    o, hook = _options(out, planner, kw)
    return json.loads(_native.evaluate(json.dumps(o), hook))


def synthesize(out: str | os.PathLike, planner: str | Planner = "belief", stage: int = 1, **kw: Any) -> dict:
    """``dynaplan synthesize``: stage 1 (nominal) or 2 (under perturbation) on the train split,
    reviewed by the built-in guard (``guard="none"`` for none), with seeded scene variants
    (jitter 0.3, clutter 4 unless given). ``image_urls="data"`` embeds the images in
    messages.jsonl (``"file"``, the default, names them by absolute path); ``reasoning="think"``
    puts the reasoning in a think block. Returns the folder's summary."""
    o, hook = _options(out, planner, dict(kw, stage=stage))
    if stage == 1:
        o["perturb"] = None
    return json.loads(_native.synthesize(json.dumps(o), hook))


def compare(dirs: list[str | os.PathLike], window: int = 3, bootstrap: int = 2000) -> dict:
    """``dynaplan compare``: the paired comparison of eval folders (the first is the baseline).
    The dict has the comparison and, under ``"text"``, the tables the CLI prints."""
    c, text = _native.compare([str(d) for d in dirs], window, bootstrap)
    out = json.loads(c)
    out["text"] = text
    return out


def merge(dirs: list[str | os.PathLike], out: str | os.PathLike, force: bool = False) -> dict:
    """``dynaplan merge``: shard folders into one (equal, byte for byte, to the unsharded run)."""
    return json.loads(_native.merge([str(d) for d in dirs], str(out), force))


def replay(path: str | os.PathLike, verify: bool = True, assets: str | None = None) -> dict:
    """``dynaplan replay [--verify]`` of an MCAP log: re-simulates its episodes from their seeds
    and recorded replies; with ``verify``, ``divergence`` names the first differing step."""
    n, checked, div = _native.replay(str(path), verify, assets)
    return {"episodes": n, "steps_checked": checked, "divergence": div}

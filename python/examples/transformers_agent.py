"""Decisions batched through a Hugging Face `transformers` text-generation pipeline (CPU): the
contexts of all waiting episodes go through the pipeline as one batch. Optional dependency:
without `transformers` (or without the model in the local cache: nothing is downloaded when
HF_HUB_OFFLINE=1) it says so and exits 0.

    python python/examples/transformers_agent.py OUT [--model sshleifer/tiny-gpt2]

A tiny model's answers are noise; the point is the batching and the plumbing: unreadable
replies become invalid steps, counted per episode.
"""

import argparse
import json
import sys

import dynaplan


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--model", default="sshleifer/tiny-gpt2")
    p.add_argument("--episodes", type=int, default=2)
    a = p.parse_args()
    try:
        from transformers import pipeline
    except ImportError:
        print("transformers is not installed: skipping (pip install transformers torch)")
        return
    try:
        gen = pipeline("text-generation", model=a.model, device="cpu")
    except Exception as e:  # no network here: the model must already be cached
        print(f"cannot load {a.model}: {e}; skipping")
        return

    def transformers_agent(reqs):
        prompts = [
            "Task: " + r.context["task_instruction"] + "\nObjects: " + ", ".join(r.context["object_list"]) + "\nNext action:"
            for r in reqs
        ]
        outs = gen(prompts, max_new_tokens=16, do_sample=False, batch_size=len(prompts), return_full_text=False)
        return [o[0]["generated_text"].strip().splitlines()[0] if o[0]["generated_text"].strip() else "" for o in outs]

    m = dynaplan.evaluate(a.out, transformers_agent, episodes=a.episodes, perturb=None, symbolic=True, force=True)
    print(json.dumps({k: m[k] for k in ["episodes", "sr", "goal_progress", "invalid_per_episode"]}))


if __name__ == "__main__":
    sys.exit(main())

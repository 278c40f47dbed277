"""Any OpenAI-compatible chat server as a batched planner inside `dynaplan.evaluate`: every
waiting episode's context (and images) goes out as one request, concurrently; the replies are
the actions. Faults (timeouts, HTTP errors) are the episodes' agent faults, counted, never a
crash.

    python python/examples/openai_agent.py --base-url http://127.0.0.1:8000/v1 --model NAME OUT

The API key is read from $OPENAI_API_KEY (sent only if set). Standard library only.
"""

import argparse
import base64
import json
import os
import urllib.request
from concurrent.futures import ThreadPoolExecutor

import dynaplan

SYSTEM = (
    "You control a household robot one high-level action at a time. Answer with one JSON "
    'object: {"primitive": "NAME", "args": ["object_id", ...], "rationale": "..."}, '
    "naming objects exactly as in object_list."
)


def ask(base_url: str, model: str, req: dynaplan.Request, timeout: float) -> str:
    content = [{"type": "text", "text": json.dumps(req.context)}]
    for png in req.images.values():
        url = "data:image/png;base64," + base64.b64encode(png).decode()
        content.append({"type": "image_url", "image_url": {"url": url}})
    body = {
        "model": model,
        "messages": [{"role": "system", "content": SYSTEM}, {"role": "user", "content": content}],
        "response_format": {"type": "json_object"},
    }
    headers = {"Content-Type": "application/json"}
    if os.environ.get("OPENAI_API_KEY"):
        headers["Authorization"] = "Bearer " + os.environ["OPENAI_API_KEY"]
    r = urllib.request.Request(base_url.rstrip("/") + "/chat/completions", json.dumps(body).encode(), headers)
    with urllib.request.urlopen(r, timeout=timeout) as resp:
        return json.load(resp)["choices"][0]["message"]["content"]


def planner(base_url: str, model: str, timeout: float, workers: int):
    pool = ThreadPoolExecutor(workers)

    def openai_agent(reqs):
        futures = [pool.submit(ask, base_url, model, r, timeout) for r in reqs]
        out = []
        for f in futures:
            try:
                out.append(f.result())
            except Exception:  # this episode's fault only
                out.append(None)
        return out

    return openai_agent


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("--base-url", default="http://127.0.0.1:8000/v1")
    p.add_argument("--model", required=True)
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--timeout", type=float, default=120)
    p.add_argument("--workers", type=int, default=16)
    a = p.parse_args()
    m = dynaplan.evaluate(a.out, planner(a.base_url, a.model, a.timeout, a.workers), episodes=a.episodes, force=True)
    print(json.dumps({k: m[k] for k in ["episodes", "sr", "srs", "goal_progress"]}))


if __name__ == "__main__":
    main()

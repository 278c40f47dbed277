"""The examples run: the random-valid agent through a VectorEnv, the OpenAI-compatible agent
against a local stand-in server inside `evaluate`, and the transformers agent when
`transformers` is installed (an optional dependency: skipped without it, also under CI)."""

from __future__ import annotations

import json
import runpy
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, *args: str) -> None:
    old = sys.argv
    sys.argv = [name, *args]
    try:
        runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    finally:
        sys.argv = old


def test_random_agent_example(capsys):
    run_example("random_agent.py", "--envs", "3", "--steps", "40")
    assert "episodes ended" in capsys.readouterr().out


class ChatStandIn(BaseHTTPRequestHandler):
    """Answers every chat completion with NAVIGATE_TO the context's first object."""

    seen: list[dict] = []

    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        ChatStandIn.seen.append(body)
        ctx = json.loads(body["messages"][1]["content"][0]["text"])
        answer = {"primitive": "NAVIGATE_TO", "args": [ctx["object_list"][0]], "rationale": "look"}
        out = json.dumps({"choices": [{"message": {"content": json.dumps(answer)}}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(out)))
        self.end_headers()
        self.wfile.write(out)

    def log_message(self, *a):
        pass


def test_openai_agent_example_against_a_local_server(tmp_path, capsys):
    srv = ThreadingHTTPServer(("127.0.0.1", 0), ChatStandIn)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{srv.server_address[1]}/v1"
        run_example("openai_agent.py", str(tmp_path / "ev"), "--base-url", url, "--model", "stand-in", "--episodes", "2")
    finally:
        srv.shutdown()
    m = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert m["episodes"] == 2
    ts = [json.loads(l) for l in (tmp_path / "ev" / "trajectories.jsonl").read_text().splitlines()]
    assert all(t["planner"] == "external:openai_agent" for t in ts)
    assert all(s["primitive"] == "NAVIGATE_TO" for t in ts for s in t["steps"])
    # Each request carried the context and its images (map, view) as data URLs.
    parts = ChatStandIn.seen[0]["messages"][1]["content"]
    assert [p["type"] for p in parts[:3]] == ["text", "image_url", "image_url"]


def test_transformers_agent_example(tmp_path, capsys):
    # Not installed by .ci/run: torch from PyPI is gigabytes (CUDA wheels) and no model hub is
    # reachable from the CI machine, so there is no tiny model to load either.
    pytest.importorskip("transformers", reason="transformers is an optional dependency of this example, not installed")
    run_example("transformers_agent.py", str(tmp_path / "ev"))
    out = capsys.readouterr().out.strip().splitlines()
    if out and out[-1].startswith("cannot load"):
        pytest.skip(f"the example's model is not available offline: {out[-1]}")
    m = json.loads(out[-1])
    assert m["episodes"] == 2
    ts = [json.loads(l) for l in (tmp_path / "ev" / "trajectories.jsonl").read_text().splitlines()]
    assert all(t["planner"] == "external:transformers_agent" for t in ts)

#!/usr/bin/env bash
# The opt-in real-model tier, run end to end: build llama-cpp-python's server with the bundled
# SmolLM2-135M-Instruct (scripts/serve-smollm2.sh, into .venv-llm on first use: it compiles
# llama.cpp, 8-11+ minutes on 2 cores), serve it on a free loopback port, run 2 episodes with
# images off and constrained decoding, and check that every step's reply parsed (no
# PARSE_ERROR, no TRUNCATED, no agent fault).
#
#   scripts/real-model-check.sh [--compare-full]   # --compare-full: also run --context full
#
# The run is the README's real-model command. Prints the figures (steps, success rate,
# requests, server-reported prompt tokens per request, wall time) and leaves the output in
# out/real-model-check/. A 135M model's decisions are noise: this checks the plumbing (wire
# format, constrained decoding, parsing, timeouts), not planning quality.
set -euo pipefail
cd "$(dirname "$0")/.."
COMPARE=0
[[ ${1:-} == --compare-full ]] && COMPARE=1
OUT=out/real-model-check
mkdir -p "$OUT"
PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')

# Build (first use) and start the server; stop it on exit.
scripts/serve-smollm2.sh "$PORT" >"$OUT/server.log" 2>&1 &
SERVER=$!
trap 'kill "$SERVER" 2>/dev/null || true; wait "$SERVER" 2>/dev/null || true' EXIT
echo "building (first use) and starting the server on 127.0.0.1:$PORT (log: $OUT/server.log)"
for _ in $(seq 1 1800); do
  if python3 -c "import urllib.request,sys; urllib.request.urlopen('http://127.0.0.1:$PORT/v1/models', timeout=2)" 2>/dev/null; then
    break
  fi
  if ! kill -0 "$SERVER" 2>/dev/null; then
    echo "the server exited:"; tail -20 "$OUT/server.log"; exit 1
  fi
  sleep 1
done
python3 -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:$PORT/v1/models', timeout=2)" \
  || { echo "the server did not come up in 30 minutes"; tail -20 "$OUT/server.log"; exit 1; }

cargo build --quiet
run() { # run DIR [extra flags]: the README's real-model command
  local dir=$1; shift
  local t0=$SECONDS
  cargo run --quiet -- run --planner openai --base-url "http://127.0.0.1:$PORT/v1" \
    --model smollm2 --episodes 2 --images off --constrain schema --max-in-flight 1 \
    --out "$dir" "$@" 2>"$dir.stderr" | tee "$dir.stdout"
  echo "wall time $((SECONDS - t0)) s" >>"$dir.stdout"
  grep -v '^\s*$' "$dir.stderr" | tail -5 || true
}

check() { # check DIR: every step parsed; print the figures
  python3 - "$1" <<'EOF'
import json, sys, re, pathlib
d = pathlib.Path(sys.argv[1])
trajs = [json.loads(l) for l in (d / "trajectories.jsonl").read_text().splitlines() if l.strip()]
steps = [s for t in trajs for s in t["steps"]]
bad = [(t["episode"], s["step"], s.get("reason"), s["message"]) for t in trajs for s in t["steps"]
       if s.get("reason") in ("PARSE_ERROR", "TRUNCATED")]
faults = sum(t["agent"]["faults"] for t in trajs)
unusable = sum(t["agent"]["unusable"] for t in trajs)
err = pathlib.Path(str(d) + ".stderr").read_text()
m = re.search(r"planner \(smollm2\): (\d+) requests, mean prompt tokens (\d+)", err)
wall = re.search(r"wall time (\d+) s", pathlib.Path(str(d) + ".stdout").read_text())
print(f"{d}: {len(trajs)} episodes, {len(steps)} steps, success rate "
      f"{sum(t['success'] for t in trajs) / len(trajs):.3f}, {faults} faults, {unusable} unusable replies, "
      f"{m.group(1) if m else '?'} requests, mean prompt tokens {m.group(2) if m else '?'}, "
      f"wall time {wall.group(1) if wall else '?'} s")
for b in bad:
    print("  unparsed step:", b)
if bad or faults or not steps:
    sys.exit(1)
EOF
}

rm -rf "$OUT/compact" "$OUT/full"
run "$OUT/compact"
check "$OUT/compact"
if [[ $COMPARE == 1 ]]; then
  run "$OUT/full" --context full
  check "$OUT/full" || true
fi
echo "real-model check: pass"

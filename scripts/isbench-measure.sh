#!/usr/bin/env bash
# Measures the IS-Bench importer on IS-Bench's real data (docs/isbench.md, "Measured on the
# real data"): import time and count, then `validate --json` golden-replay and oracle shares
# and the remaining failures by class. The data is not in this repository.
# Usage: scripts/isbench-measure.sh ISBENCH_DATA_DIR [OUT_DIR]
#   ISBENCH_DATA_DIR: IS-Bench's data/ folder (tasks/*.json, bddl/<task>/problem0.bddl)
#   release build; set DYNAPLAN=path/to/dynaplan to use an already built binary;
#   THREADS (default 2) for --threads; VALIDATE_NODES (default 100000) and VALIDATE_SECS
#   (default 10) for validate's --max-nodes and --time-limit.
set -euo pipefail
data=${1:?usage: scripts/isbench-measure.sh ISBENCH_DATA_DIR [OUT_DIR]}
out=${2:-out/isbench-measure}
cd "$(dirname "$0")/.."
if [[ -n ${DYNAPLAN:-} ]]; then
  d=$DYNAPLAN
else
  CARGO_BUILD_JOBS=${CARGO_BUILD_JOBS:-1} cargo build --release --quiet
  d=./target/release/dynaplan
fi
threads=${THREADS:-2}
rm -rf "$out"
mkdir -p "$out"
start=$(date +%s.%N)
set +e
$d import isbench --tasks "$data/tasks" --bddl "$data/bddl" --out "$out/assets" \
  --threads "$threads" --json > "$out/import.json" 2> "$out/import.stderr"
import_rc=$?
end=$(date +%s.%N)
start_v=$end
$d validate --assets "$out/assets" --threads "$threads" --max-nodes "${VALIDATE_NODES:-100000}" \
  --time-limit "${VALIDATE_SECS:-10}" --json > "$out/validate.json" \
  2> "$out/validate.stderr"
validate_rc=$?
end_v=$(date +%s.%N)
set -e
python3 - "$out" "$data" "$start" "$end" "$start_v" "$end_v" "$import_rc" "$validate_rc" <<'PY'
import collections, glob, json, os, re, sys
out, data, s, e, sv, ev, irc, vrc = sys.argv[1:]
files = sorted(glob.glob(os.path.join(data, "tasks", "*.json")))
imp = json.load(open(f"{out}/import.json"))
tasks = imp["tasks"]
print(f"task files: {len(files)}")
print(f"import: {len(tasks)} imported, {len(imp['failures'])} not imported, "
      f"{float(e) - float(s):.1f} s wall (exit {irc})")
for f in imp["failures"]:
    print(f"  not imported: {os.path.basename(f['file'])}: {f['field']}: {f['reason'][:160]}")
notes = collections.Counter()
for t in tasks:
    for n in t["notes"]:
        for key in ("completion", "side by side", "does not declare", "closest folder",
                    "named after the task file", "unsolved: budget", "unsolved: time"):
            if key in n:
                notes[key] += 1
print("import notes by kind:", dict(notes))
rows = json.load(open(f"{out}/validate.json"))["combos"]
by_task = collections.defaultdict(list)
for r in rows:
    by_task[r["task"]].append(r)
n = len(files)
ground = sum(any(r["grounded"] for r in rs) for rs in by_task.values())
golden = sum(any(r["reference_plan_ok"] for r in rs) for rs in by_task.values())
oracle = sum(any(r["oracle_ok"] for r in rs) for rs in by_task.values())
print(f"validate: {len(rows)} combinations, {float(ev) - float(sv):.1f} s wall (exit {vrc})")
print(f"  tasks grounded in at least one scene: {ground}/{n}")
print(f"  golden plan replays (reach-augmented) in at least one scene: {golden}/{n} ({100*golden/n:.1f}%)")
print(f"  oracle solves in at least one scene: {oracle}/{n} ({100*oracle/n:.1f}%)")
outc = collections.Counter(r["oracle_outcome"] for r in rows if r["grounded"])
print("  oracle outcomes over grounded combinations:", dict(outc))
# Remaining golden failures: per task that replays nowhere, the first failing step's class.
cls = collections.Counter()
examples = {}
for task, rs in sorted(by_task.items()):
    if any(r["reference_plan_ok"] for r in rs):
        continue
    err = next((r["error"] for r in rs if r["grounded"] and r["error"]), None) \
        or next((r["error"] for r in rs if r["error"]), "no row")
    m = re.search(r"reference step \d+ (\w+)\(.*?failed(?: after reach augmentation)?: (\w+)", err)
    if m:
        key = f"{m.group(1)} {m.group(2)}"
    elif "does not end in an accepted DONE" in err or "ends without" in err:
        key = "no accepted DONE"
    elif "scene not in library" in err:
        key = "scene not in library"
    elif not any(r["grounded"] for r in rs):
        key = "not grounded"
    else:
        key = err[:60]
    cls[key] += 1
    examples.setdefault(key, []).append(task)
missing = n - len(by_task)
if missing:
    cls["not imported"] += missing
print("golden failures by class (first failing step, tasks):")
for k, v in cls.most_common():
    ex = ", ".join(examples.get(k, [])[:3])
    print(f"  {k}: {v}" + (f"  (e.g. {ex})" if ex else ""))
PY

#!/usr/bin/env bash
# Reproduces the findings of docs/results.md with the built-in agents (offline).
# Usage: scripts/results.sh [OUT_DIR]   (release build; set DYNAPLAN=path/to/dynaplan to use an
# already built binary instead; TAXONOMY_ONLY=1 runs only section 8)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/results}
if [[ -n ${DYNAPLAN:-} ]]; then
  d=$DYNAPLAN
else
  cargo build --release --quiet
  d=./target/release/dynaplan
fi
# --force: re-running replaces the previous outputs in place (see docs/reliability.md).
common=(--split all --seed 1 --force)
mkdir -p "$out"
# TAXONOMY_ONLY=1 runs section 8 alone.
if [[ -z ${TAXONOMY_ONLY:-} ]]; then
# 1. The privileged oracle under perturbation.
$d eval --planner oracle "${common[@]}" --out "$out/oracle_perturbed"
# 2. belief (noise 0.1) with and without perturbation: same episodes, paired.
$d eval --planner belief --noise 0.1 "${common[@]}" --no-perturb --out "$out/belief_unperturbed"
$d eval --planner belief --noise 0.1 "${common[@]}" --out "$out/belief_perturbed"
$d compare "$out/belief_unperturbed" "$out/belief_perturbed" --markdown "$out/compare_perturbation.md"
# 3. belief with and without episodic memory under perturbation.
$d eval --planner belief "${common[@]}" --out "$out/belief_memory"
$d eval --planner belief "${common[@]}" --no-episodic-memory --out "$out/belief_no_episodic"
$d compare "$out/belief_memory" "$out/belief_no_episodic" --markdown "$out/compare_episodic.md"
# 4. What partial observability costs: the same belief planner given the omniscient scene graph.
$d eval --planner belief "${common[@]}" --observability full --out "$out/belief_full"
$d compare "$out/belief_memory" "$out/belief_full" --markdown "$out/compare_observability.md"
# 5. Stage-1 vs stage-2 synthesis on the same training episodes.
$d synthesize --stage 1 --split train --seed 1 --force --out "$out/stage1"
$d synthesize --stage 2 --split train --seed 1 --force --out "$out/stage2"
python3 - "$out" <<'PY'
import json, sys
o = sys.argv[1]
for s in ("stage1", "stage2"):
    j = json.load(open(f"{o}/{s}/summary.json"))
    print(s, "episodes", j["episodes"], "kept", j["kept"], "kept_steps", j["kept_steps"],
          "kept_recovery_steps", j["kept_recovery_steps"], "perturbations", j["perturbations"],
          "guard", j["guard"]["per_category"])
PY
# 6. Matched staged SFT of DynaPlanner-small (dynaplan_learn): stage-1 data -> train -> three
#    stage-2 variants from the stage-1 checkpoint (nominal, perturbed w/o guard, full) on the
#    same number of samples and epochs, a learning curve and a memory ablation; evaluated
#    paired on val and test (3 episodes per combination). Tables: $out/staged_sft/report.md
#    (numbers also in report.json; wall times in timing.json).
if [[ -z ${SKIP_EXPERIMENT:-} ]]; then
  $d experiment staged-sft --seed 1 --force --out "$out/staged_sft"
fi
# 7. BEHAVIOR-1K: every activity of the installed bddl package grounded in a synthesized scene and
#    solved by the heuristic oracle (base budget 20000 nodes, depth 24, scaled with the goal's
#    estimated size; --fixed-budget keeps it).
if [[ -z ${SKIP_BEHAVIOR:-} ]]; then
  $d behavior solve --json > "$out/behavior_solve.json"
  python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['summary'])" "$out/behavior_solve.json"
fi
fi
# 8. The error taxonomy (docs/errors.md) of belief's failed episodes under the default
#    (camera) observability, and the same episodes with the room rule and with the true scene
#    graph, paired: which errors each observability removes (--split all: every combination
#    once; TAXONOMY_EPISODES=N runs only the first N).
tax=(--split all --seed 1 --force ${TAXONOMY_EPISODES:+--episodes "$TAXONOMY_EPISODES"})
$d eval --planner belief "${tax[@]}" --out "$out/taxonomy_observed"
$d eval --planner belief "${tax[@]}" --observability room --out "$out/taxonomy_room"
$d eval --planner belief "${tax[@]}" --observability full --out "$out/taxonomy_full"
$d compare "$out/taxonomy_observed" "$out/taxonomy_room" "$out/taxonomy_full" \
  --markdown "$out/compare_taxonomy.md"
python3 - "$out" <<'PY'
import json, sys
o = sys.argv[1]
for run in ("observed", "room", "full"):
    t = json.load(open(f"{o}/taxonomy_{run}/metrics.json"))["taxonomy"]
    nz = lambda m: {k: v for k, v in m.items() if v}
    print(f"{run}: episodes {t['episodes']} failed {t['failed_episodes']} error_steps {t['error_steps']}")
    print("  steps", nz(t["steps"]), "unmet", nz(t["unmet"]))
    print("  decisive", nz(t["decisive"]), "after_perturbation", nz(t["after_perturbation"]))
    print("  latent", nz(t["latent"]), "budget_exhausted", t["budget_exhausted"],
          "silent_safety", t["silent_safety"])
PY
python3 - "$out" <<'PY'
import json, sys, collections
# The failed observed episodes: where the premature DONEs come, what the others did.
first = n = 0
acts = collections.Counter()
for line in open(f"{sys.argv[1]}/taxonomy_observed/trajectories.jsonl"):
    t = json.loads(line)
    if t["success"]:
        continue
    own = [s for s in t["steps"] if s["status"] == "Failure" and not s["injected"]]
    if own and own[0]["reason"] == "PREMATURE_DONE":
        n += 1
        first += t["steps"][0]["primitive"] == "DONE"
    if not own:
        acts.update(s["primitive"] for s in t["steps"])
print("observed: first own error a premature DONE", n, "of which DONE at step 1", first)
print("observed: steps of the failed episodes without an error of their own", acts.most_common())
PY

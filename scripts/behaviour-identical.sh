#!/usr/bin/env bash
# Reruns a fixed set of small bundled runs and compares every output byte for byte with a
# reference taken before a refactoring (issue 27: behaviour stays byte-identical).
#
#   scripts/behaviour-identical.sh record REF   # take the reference with the current binary
#   scripts/behaviour-identical.sh check REF    # rerun and diff against REF (exit 1 on a diff)
#
# BIN (default target/debug/dynaplan) is the binary under test. The runs: `run` (oracle, with
# saved contexts and the stir plugin), `synthesize` stage 1 and stage 2 (belief planner, built-in
# guard, DynaPerturb), `eval` with the oracle and with the belief planner, `train` on the stage-1
# SFT data and an `eval` of that checkpoint (the model planner), then `replay --verify` and
# `export` of the logs, `compare` of the two evals, and the asset tools (list, scene,
# splits, bddl check, sft check). Compared: every file they write (trajectories, SFT files and images,
# MCAP logs, summaries, metrics and reports) and each command's stdout. The runs write to one
# fixed folder (WORK, default /tmp/dynaplan-behaviour/work), because file:// URLs in the SFT
# files carry absolute paths. A check took 1 minute here (3 with 2 cores shared by four builds).
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:?usage: $0 record|check REF}
ref=${2:?usage: $0 record|check REF}
bin=$(realpath "${BIN:-target/debug/dynaplan}")
work=${WORK:-/tmp/dynaplan-behaviour/work}
[[ -x $bin ]] || { echo "no binary at $bin (cargo build --bin dynaplan)"; exit 2; }
rm -rf "$work"
mkdir -p "$work"

# One command: its stdout goes to NAME.stdout, its stderr (progress bars, timings) is dropped
# unless it fails.
step() {
  local name=$1; shift
  if ! "$bin" "$@" >"$work/$name.stdout" 2>"$work/$name.stderr"; then
    echo "FAILED: dynaplan $*"; cat "$work/$name.stderr"; exit 1
  fi
  rm "$work/$name.stderr"
}

step run run --planner oracle --episodes 3 --seed 1 --threads 2 --save-contexts \
  --plugin stir --out "$work/run"
step syn1 synthesize --stage 1 --episodes 4 --seed 0 --threads 2 --out "$work/syn1"
step syn2 synthesize --stage 2 --episodes 4 --seed 0 --threads 2 --out "$work/syn2"
step eval-oracle eval --planner oracle --episodes 4 --seed 2 --bootstrap 200 --out "$work/eval-oracle"
step eval-belief eval --planner belief --noise 0.2 --episodes 4 --seed 2 --bootstrap 200 \
  --symbolic --out "$work/eval-belief"
step train train --data "$work/syn1/sft" --out "$work/model" --epochs 2 --seed 0
step eval-model eval --planner "model:$work/model" --episodes 2 --seed 3 --bootstrap 100 \
  --out "$work/eval-model"
for d in run syn1 syn2 eval-oracle eval-belief eval-model; do
  step "replay-$d" replay --verify "$work/$d/episodes.mcap" --out "$work/replay-$d"
done
step export-syn2 export --from "$work/syn2/episodes.mcap" --out "$work/export-syn2"
step export-eval export --from "$work/eval-oracle/episodes.mcap" --out "$work/export-eval"
step compare compare "$work/eval-oracle" "$work/eval-belief" --bootstrap 200 \
  --markdown "$work/compare.md"
# The asset tools.
for what in tasks scenes combos primitives perturbations plugins; do
  step "list-$what" list "$what" --plugin stir --plugin knock
done
step scene scene house_a
step scene-variant scene apartment_a --episode 3 --seed 1
step scene-synth scene --synthesize assets/tasks/clean_boots.bddl --seed 2
step splits splits --seed 1 --out "$work/splits.json"
step bddl-check bddl check assets/tasks
step sft-check sft check "$work/syn2"
# The wall-clock line of `train` is the one output that is not a function of the inputs.
sed -i -E 's/ in [0-9.]+ s:/ in (time) s:/' "$work/train.stdout"

case $mode in
  record)
    rm -rf "$ref"; mkdir -p "$(dirname "$ref")"; cp -a "$work" "$ref"
    echo "reference: $(find "$ref" -type f | wc -l) files in $ref"
    ;;
  check)
    if diff -r -q "$ref" "$work"; then
      echo "identical: $(find "$work" -type f | wc -l) files match $ref"
    else
      echo "outputs differ from $ref (above)"; exit 1
    fi
    ;;
  *) echo "usage: $0 record|check REF"; exit 2 ;;
esac

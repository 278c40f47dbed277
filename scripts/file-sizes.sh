#!/usr/bin/env bash
# Fails if a non-test Rust source file of the workspace is over 700 lines (issue 16's limit).
# Test files (tests/, tests.rs) and benches are exempt.
set -euo pipefail
cd "$(dirname "$0")/.."
over=$(find src systems plugins -name '*.rs' -not -path '*/tests/*' -not -name tests.rs -print0 \
  | xargs -0 wc -l | awk '$2 != "total" && $1 > 700 {print "  " $2 ": " $1 " lines"}')
if [[ -n $over ]]; then
  echo "source files over 700 lines:"; echo "$over"; exit 1
fi
echo "no non-test source file over 700 lines"

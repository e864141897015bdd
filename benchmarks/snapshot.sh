#!/usr/bin/env bash
# Copies a training run's policy files while it trains, for benchmarks/snapshot_curve.py:
#   bash benchmarks/snapshot.sh RUN_DIR OUT_DIR [SECONDS]
# Every SECONDS (default 60) a new policy.pt (and goto.pt, where the run writes one) is copied
# to OUT_DIR/policy_uUPDATES_WALLs.pt (goto_u..._WALLs.pt), named by the learner's update count
# and wall seconds in the last row of RUN_DIR/learner.csv. It stops when the run's process is gone
# and the policy has not changed for three intervals.
set -euo pipefail
run=$1; out=$2; every=${3:-60}
mkdir -p "$out"
last=''; idle=0
while [ "$idle" -lt 3 ]; do
  sleep "$every"
  [ -f "$run/policy.pt" ] && [ -f "$run/learner.csv" ] || continue
  stamp=$(stat -c %Y "$run/policy.pt")
  if [ "$stamp" = "$last" ]; then idle=$((idle + 1)); continue; fi
  idle=0; last=$stamp
  name=$(awk -F, 'NR == 1 {for (i = 1; i <= NF; i++) col[$i] = i; next}
                  {u = $col["learner_updates"]; w = $col["wall_seconds"]}
                  END {printf "u%d_%ds", u, w}' "$run/learner.csv")
  cp "$run/policy.pt" "$out/.policy.tmp" && mv "$out/.policy.tmp" "$out/policy_$name.pt"
  if [ -f "$run/goto.pt" ]; then
    cp "$run/goto.pt" "$out/.goto.tmp" && mv "$out/.goto.tmp" "$out/goto_$name.pt"
  fi
done

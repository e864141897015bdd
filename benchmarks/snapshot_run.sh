#!/usr/bin/env bash
# Keeps copies of a training run's policy for benchmarks/snapshot_curve.py.
#
#   bash benchmarks/snapshot_run.sh RUN_DIR OUT_DIR [SECONDS]
#
# While the run that holds RUN_DIR/.lock lives, every SECONDS (default 150) it copies
# RUN_DIR/policy.pt, which the run writes with each checkpoint, to
# OUT_DIR/policy_uUPDATES_WALLs.pt, named by that checkpoint's learner updates and wall seconds.
set -u
run=$1 out=$2 every=${3:-150}
python=${PYTHON:-python}
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pid=$(cat "$run/.lock")
while kill -0 "$pid" 2>/dev/null; do
  cp -p "$run/checkpoint.pt" "$tmp/checkpoint.pt" && cp -p "$run/policy.pt" "$tmp/policy.pt" || {
    sleep 5; continue; }
  # The two are written together: a pair more than 2 s apart straddles a checkpoint.
  gap=$(( $(stat -c %Y "$tmp/checkpoint.pt") - $(stat -c %Y "$tmp/policy.pt") ))
  if [ "${gap#-}" -gt 2 ]; then sleep 5; continue; fi
  name=$("$python" -c "
import torch
state = torch.load('$tmp/checkpoint.pt', weights_only=True)
print(f\"policy_u{state['updates']:05d}_{state['wall_seconds']:.0f}s.pt\")") && \
    cp "$tmp/policy.pt" "$out/$name"
  sleep "$every"
done

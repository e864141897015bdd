#!/bin/bash
# Needs tries 4 and 5 first (takeover_finetune_try4.sh, _try5.sh): it starts from try 4's
# primitives and uses try 5's per-primitive pools. Takeover fine-tuning, sixth try: as the fifth,
# but half the episodes start from rest, as in try 4 (try 5, at 80% pool starts, began to fall
# from rest).
cd "$(dirname "$0")/.." && . .venv/bin/activate  # the repository root
for task in walk_pos_x walk_neg_x walk_pos_y walk_neg_y; do
  python agents/run.py --task=$task --init_policy=runs/takeover4_pretrained/$task.pt \
    --start_states=runs/takeover5_pools/$task.npz --start_probability=0.5 --fall_cost=50 \
    --num_steps=2000000 --workdir=runs/${task}_takeover6_s0 --eval_episodes=20
done
mkdir -p runs/takeover6_pretrained
for task in walk_pos_x walk_neg_x walk_pos_y walk_neg_y; do
  cp runs/${task}_takeover6_s0/policy.pt runs/takeover6_pretrained/$task.pt
done
python -m agents.comparison.switch --pretrained=runs/takeover6_pretrained --episodes=10 \
  --out=results/archive/takeover_try6

#!/bin/bash
# Takeover fine-tuning, fourth try: as the third (a fall costs 25, half the episodes from the
# pool), but exploration restarts at std 0.37 (log-std -1): the primitives' own std (0.06) was
# too small for PPO to find recoveries (try 3: training falls flat at 12% over 3M steps).
cd "$(dirname "$0")/.." && . .venv/bin/activate  # the repository root
for task in walk_pos_x walk_neg_x walk_pos_y walk_neg_y; do
  python agents/run.py --task=$task --init_policy=agents/pretrained/$task.pt --init_log_std=-1 \
    --start_states=agents/pretrained/start_states.npz --start_probability=0.5 --fall_cost=25 \
    --num_steps=2500000 --workdir=runs/${task}_takeover4_s0 --eval_episodes=20
done
mkdir -p runs/takeover4_pretrained
for task in walk_pos_x walk_neg_x walk_pos_y walk_neg_y; do
  cp runs/${task}_takeover4_s0/policy.pt runs/takeover4_pretrained/$task.pt
done
python -m agents.comparison.switch --pretrained=runs/takeover4_pretrained --episodes=10 \
  --out=results/archive/takeover_try4

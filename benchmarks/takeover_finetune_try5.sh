#!/bin/bash
# Needs try 4 first (benchmarks/takeover_finetune_try4.sh): it starts from its primitives.
# Takeover fine-tuning, fifth try, from the fourth's primitives: a pool recorded from them (they
# walk faster than the committed ones), per primitive only the other primitives' states with the
# opposite one's twice (reversals fell most in try 4), 80% of episodes from it, fall cost 50.
cd "$(dirname "$0")/.." && . .venv/bin/activate  # the repository root
python agents/tools/start_states.py --out=runs/takeover4_pool.npz --pretrained=runs/takeover4_pretrained \
  --episodes=25 --per_episode=4 --seconds=4 --seed=0
python benchmarks/takeover_pools.py runs/takeover4_pool.npz runs/takeover5_pools
for task in walk_pos_x walk_neg_x walk_pos_y walk_neg_y; do
  python agents/run.py --task=$task --init_policy=runs/takeover4_pretrained/$task.pt \
    --start_states=runs/takeover5_pools/$task.npz --start_probability=0.8 --fall_cost=50 \
    --num_steps=2000000 --workdir=runs/${task}_takeover5_s0 --eval_episodes=20
done
mkdir -p runs/takeover5_pretrained
for task in walk_pos_x walk_neg_x walk_pos_y walk_neg_y; do
  cp runs/${task}_takeover5_s0/policy.pt runs/takeover5_pretrained/$task.pt
done
python -m agents.comparison.switch --pretrained=runs/takeover5_pretrained --episodes=10 \
  --out=results/archive/takeover_try5

"""Per-primitive takeover pools: the states of the other three primitives, the opposite one twice.

  python benchmarks/takeover_pools.py POOL.npz OUT_DIR
Writes OUT_DIR/TASK.npz for each primitive TASK in the pool (takeover fine-tuning, try 5:
benchmarks/takeover_finetune_try5.sh).
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from locogen_suite import start_states  # pylint: disable=g-import-not-at-top

OPPOSITE = {'walk_pos_x': 'walk_neg_x', 'walk_neg_x': 'walk_pos_x',
            'walk_pos_y': 'walk_neg_y', 'walk_neg_y': 'walk_pos_y'}

pool = start_states.read(sys.argv[1])
sources = list(pool['sources'])
os.makedirs(sys.argv[2], exist_ok=True)
for task in sources:
  names = np.array(sources)[pool['source']]
  rows = np.concatenate([np.flatnonzero(names != task), np.flatnonzero(names == OPPOSITE[task])])
  start_states.save(os.path.join(sys.argv[2], f'{task}.npz'),
                    {k: (v[rows] if k != 'sources' else v) for k, v in pool.items()})
  print(task, len(rows), 'states')

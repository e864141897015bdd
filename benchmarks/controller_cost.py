r"""A controller's cost per control step against the planner's, measured in the same run.

  python benchmarks/controller_cost.py [--policies=goto_distilled,walk_takeover] [--repeats=3]

Times each policy file (by name in agents/pretrained/ or by path) and the planner at its
defaults on goto, as compare.py's cost column does (`comparison.measure.runtime_cost`: a network
on 2,000 recorded time steps, the planner over the 100 steps of an episode it drives), taking
turns for --repeats rounds, so that load on the shared cores falls on both. Prints the median
microseconds per step of each and its share of the planner's (issue 21's target: at most 1/100).
"""

import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import policies
from agents.comparison import controllers
from agents.comparison import measure

flags.DEFINE_list('policies', ['goto_distilled'], 'Policy files: names in agents/pretrained/ '
                  'or paths.')
flags.DEFINE_integer('repeats', 3, 'Rounds of timing, taking turns.', lower_bound=1)
FLAGS = flags.FLAGS


def main(argv):
  del argv
  named = {name: controllers.FileController(policies.resolve(name)) for name in FLAGS.policies}
  planner = controllers.PlannerController()
  times = {name: [] for name in [*named, 'planner']}
  for _ in range(FLAGS.repeats):
    for name, controller in named.items():
      times[name].append(measure.runtime_cost(controller))
    times['planner'].append(measure.runtime_cost(planner))
  base = statistics.median(times['planner'])
  print(f'{"controller":24s} {"us/step":>9s} {"share of the planner":>21s}')
  for name, values in times.items():
    cost = statistics.median(values)
    print(f'{name:24s} {cost:9.0f} {f"1/{base / cost:.0f}" if name != "planner" else "1":>21s}')


if __name__ == '__main__':
  app.run(main)

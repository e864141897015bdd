"""agents/experiments/config.py: the actors' settings, checked before anything is built, and the
preset sizes of a method."""

import sys

import pytest

from agents import experiments
from agents import registry


def _resolved(config):
  return experiments.resolved(config, registry.method(config.agent))


def _check(config):
  experiments.config.check(config, registry.method(config.agent))


def _experiment():
  from agents import experiments  # pylint: disable=g-import-not-at-top
  return experiments


@pytest.mark.parametrize('actors, match', [
    (dict(actors='local', num_actors=2), '--num_actors and --ray_address are for --actors=ray'),
    (dict(ray_address='auto'), '--num_actors and --ray_address are for --actors=ray'),
    (dict(actors='ray', num_actors=0), '--num_actors must be at least 1'),
    (dict(actors='cluster'), "--actors must be 'local' or 'ray'"),
])
def test_bad_actor_settings_are_refused(actors, match):
  experiments = _experiment()
  with pytest.raises(ValueError, match=match):
    experiments.check_actors(experiments.TrainConfig(**actors))


def test_ray_missing_says_how_to_install(monkeypatch):
  experiments = _experiment()
  monkeypatch.setitem(sys.modules, 'ray', None)  # `import ray` raises ImportError.
  with pytest.raises(ValueError, match=r"needs Ray.*pip install -e '\.\[distributed\]'"):
    experiments.check_actors(experiments.TrainConfig(actors='ray'))


def test_the_preset_sizes_apply_where_the_config_leaves_the_defaults():
  resolved = _resolved(experiments.TrainConfig(task='walk', agent='takeover'))
  assert (resolved.num_envs, resolved.num_steps, resolved.hidden) == (256, 16_000_000, (64, 64))
  given = _resolved(experiments.TrainConfig(task='walk', agent='takeover', num_envs=32))
  assert given.num_envs == 32
  assert _resolved(experiments.TrainConfig()).num_envs == 64  # ppo has no sizes.


def test_ray_actors_are_refused_by_methods_that_run_in_this_process():
  pytest.importorskip('ray', reason="Ray is not installed (pip install -e '.[distributed]')")
  with pytest.raises(ValueError, match=r"--actors=ray is for the agents \[.*'distill_seeded'.*\]"
                                       r", not distill,"):
    _check(experiments.TrainConfig(task='goto', agent='distill', actors='ray'))
  _check(experiments.TrainConfig(task='goto', agent='distill_seeded', actors='ray'))
  _check(experiments.TrainConfig(agent='ppo', actors='ray'))

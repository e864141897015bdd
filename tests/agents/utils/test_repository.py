"""agents/utils/repository.py: records name the repository's files relative to it (issue 33)."""

import os

from agents.utils import repository
from tests import helpers


def test_the_root_is_the_checkout_that_holds_agents():
  assert os.path.realpath(repository.ROOT) == os.path.realpath(helpers.REPO)


def test_an_absolute_path_inside_the_repository_is_recorded_relative_to_it():
  walker = os.path.join(helpers.PRETRAINED, 'walk_takeover.pt')
  assert repository.recorded_path(walker) == os.path.join('agents', 'pretrained',
                                                          'walk_takeover.pt')
  assert repository.recorded_path(os.path.join(helpers.REPO, 'runs', '..', 'runs', 'a.pt')) == (
      os.path.join('runs', 'a.pt'))  # Not yet written: named all the same.


def test_a_link_into_the_repository_is_resolved(tmp_path):
  link = tmp_path / 'checkout'
  link.symlink_to(helpers.REPO, target_is_directory=True)
  assert repository.recorded_path(str(link / 'agents' / 'pretrained' / 'walk_flat.pt')) == (
      os.path.join('agents', 'pretrained', 'walk_flat.pt'))


def test_relative_paths_names_and_files_elsewhere_are_recorded_as_given(tmp_path):
  assert repository.recorded_path('runs/walk_s0/policy.pt') == 'runs/walk_s0/policy.pt'
  assert repository.recorded_path('../before/policy.pt') == '../before/policy.pt'
  assert repository.recorded_path('walk_flat') == 'walk_flat'
  elsewhere = str(tmp_path / 'policy.pt')
  assert repository.recorded_path(elsewhere) == elsewhere

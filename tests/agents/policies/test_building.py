"""agents/policies/building.py: a file's network is checked against its weights before it is
built (issue 24)."""

import os

import pytest
import torch

from agents import policies
from agents.utils import checkpointing
from tests import helpers

_WALK_POS_X = os.path.join(helpers.PRETRAINED, 'walk_pos_x.pt')


def test_weights_of_other_shapes_are_refused_before_the_network_is_built(tmp_path, monkeypatch):
  state = checkpointing.load(_WALK_POS_X)
  path = str(tmp_path / 'policy.pt')
  # About 4.07M parameters, under the limit, but the stored weights are narrower.
  width, inputs = state['network_config']['hidden'][0], state['network_config']['obs_dim']
  checkpointing.save(dict(state, network_config=dict(state['network_config'],
                                                     hidden=[2000, 2000])), path)
  built = []
  monkeypatch.setattr(torch.nn.Module, 'load_state_dict',
                      lambda self, *args, **kwargs: built.append(self))
  with pytest.raises(checkpointing.CheckpointError,
                     match=rf"state_dict\['mean.hidden.0.weight'\] is shape \({width}, {inputs}\), "
                           rf'but its network_config makes it shape \(2000, {inputs}\)'):
    policies.load_policy(path)
  assert not built
  deep = dict(state['network_config'], hidden=[8] * (policies.MAX_HIDDEN_LAYERS + 1))
  checkpointing.save(dict(state, network_config=deep), path)
  with pytest.raises(checkpointing.CheckpointError, match='at most 16 positive layer sizes'):
    policies.load_policy(path)

"""agents/policies/building.py: a file's network is checked against its weights before it is
built (issue 24)."""

import os

import pytest
import torch

from agents import networks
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


def _file_of(tmp_path, state, **network):
  """A policy file of walk_pos_x's kind whose network has the settings `network` and weights
  of the shapes they make (zeros)."""
  config = dict(state['network_config'], **network)
  with torch.device('meta'):  # Shapes only.
    shapes = {k: v.shape for k, v in networks.GaussianPolicy(
        networks.NetworkConfig.from_dict(config)).state_dict().items()}
  weights = {k: torch.zeros(shape, dtype=state['state_dict'][k].dtype
                            if k in state['state_dict'] else torch.float32)
             for k, shape in shapes.items()}
  path = str(tmp_path / f'policy_{sum(v.numel() for v in weights.values())}.pt')
  checkpointing.save(dict(state, network_config=config, state_dict=weights), path)
  return path


def test_a_network_at_the_parameter_limit_loads_and_one_past_it_is_refused(tmp_path):
  state = checkpointing.load(_WALK_POS_X)
  # One hidden layer, one action: h * (d + 2) + 2 d + 3 values (the normaliser's mean, variance
  # and count, the log-std); obs_dim 3 and 838,859 units make exactly 2^22.
  state = dict(state, network_config=dict(state['network_config'], action_dim=1, obs_dim=3,
                                          obs_keys=['torso_height', 'command']))
  at = _file_of(tmp_path, state, hidden=[838_859])
  assert at.endswith(f'policy_{policies.MAX_PARAMETERS}.pt')
  assert policies.load_policy(at) is not None
  over = _file_of(tmp_path, state, hidden=[838_859], obs_dim=4,
                  obs_keys=['torso_height', 'torso_height', 'command'])
  with pytest.raises(checkpointing.CheckpointError, match='past the limit of 4,194,304'):
    policies.load_policy(over)


def test_sixteen_hidden_layers_load_and_seventeen_are_refused(tmp_path):
  state = checkpointing.load(_WALK_POS_X)
  assert policies.load_policy(_file_of(tmp_path, state, hidden=[4] * 16)) is not None
  with pytest.raises(checkpointing.CheckpointError, match='at most 16 positive layer sizes'):
    policies.load_policy(_file_of(tmp_path, state, hidden=[4] * 17))

"""Adders: the ways an actor's experience is written for a learner (after Acme's `acme/adders`)."""

from agents.adders.replay import ReplayAdder, ReplayTable
from agents.adders.rollout import RolloutAdder
from agents.adders.wrappers import RecordingAdder
from agents.adders.wrappers import RewardShapingAdder

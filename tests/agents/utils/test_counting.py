"""agents/utils/counting.py: a counter adds into its parent."""

from agents.utils import counting


def test_counter_adds_into_its_parent_under_a_prefix():
  parent = counting.Counter()
  child = counting.Counter(parent, prefix='actor_')
  child.increment(steps=3)
  child.increment(steps=2, episodes=1)
  assert child.get_counts() == {'steps': 5, 'episodes': 1}
  assert parent.get_counts() == {'actor_steps': 5, 'actor_episodes': 1}
  restored = counting.Counter()
  restored.restore(child.save())
  assert restored.get_counts() == child.get_counts()

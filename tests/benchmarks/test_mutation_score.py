"""benchmarks/mutation_score.py: which mutants count as messages, and how the score is formed."""

import textwrap

import pytest

from tests import helpers

mutation_score = helpers.load_script('benchmarks/mutation_score.py')

# mutmut's mutated module: each function's original beside its mutants.
_MUTATED = textwrap.dedent('''\
    def x_check__mutmut_orig(x):
      """A function's docstring."""
      if x < 0:
        raise ValueError(
            f'x must be at least 0, got {x}.')
      logging.warning('x is %s', x)
      assert x < 10, 'x is too large'
      return {'key': x}
    ''')


def _mutant(number, before, after):
  source = _MUTATED.split('\n', 1)[1]
  assert before in source
  return f'def x_check__mutmut_{number}(x):\n' + source.replace(before, after, 1)


# (mutation, whether it changes messages only).
_CASES = [
    (('"""A function\'s docstring."""', '"""XXA function\'s docstring.XX"""'), True),
    (("f'x must be at least 0, got {x}.'", "f'XXx must be at least 0, got {x}.XX'"), True),
    (("f'x must be at least 0, got {x}.'", 'None'), True),  # The raise's text replaced,
    (('got {x}', 'got {None}'), True),  # or what it shows.
    (("'x is %s'", "'XXx is %sXX'"), True),  # A log call's text.
    (("'x is too large'", "'XXx is too largeXX'"), True),  # An assert's message.
    (('x < 0', 'x <= 0'), False),  # The condition,
    (('raise ValueError(', 'raise TypeError('), False),  # what is raised,
    (("'x is %s', x)", "'x is %s', None)"), False),  # a log call's other arguments,
    (("'x is %s', x)", "'x is %s')"), False),  # an argument dropped,
    (('x < 10,', 'x < 11,'), False),  # what is asserted,
    (("{'key': x}", "{'key': None}"), False),  # and the result are behaviour.
    (("{'key': x}", "{'XXkeyXX': x}"), False),  # A string that is not a message.
]


@pytest.mark.parametrize('change, message', _CASES)
def test_a_mutant_is_of_a_message_when_everything_it_changes_is_in_one(change, message):
  functions = mutation_score._functions(_MUTATED + '\n' + _mutant(1, *change))
  assert mutation_score._is_message_mutant(functions, 'x_check__mutmut_1') == message


def test_a_mutant_without_its_original_is_scored():
  functions = mutation_score._functions(_mutant(1, 'x < 0', 'x <= 0'))
  assert not mutation_score._is_message_mutant(functions, 'x_check__mutmut_1')


def test_the_score_counts_survivors_and_untested_mutants_but_not_messages():
  rows = ([{'status': 'killed'}] * 9 + [{'status': 'survived'}, {'status': 'no tests'}] +
          [{'status': 'message'}] * 5 + [{'status': 'equivalent'}])
  summary = mutation_score._summary('checkpointing', rows)
  assert summary['score'] == 9 / 11
  assert summary['counts'] == {'killed': 9, 'survived': 1, 'no tests': 1, 'message': 5,
                               'equivalent': 1}


def test_a_mutant_name_leads_to_its_source_file(tmp_path):
  (tmp_path / 'agents' / 'utils').mkdir(parents=True)
  (tmp_path / 'agents' / 'utils' / 'checkpointing.py').write_text('')
  assert mutation_score._source_file(
      str(tmp_path), 'agents.utils.checkpointing.x_save__mutmut_3') == str(
          tmp_path / 'agents' / 'utils' / 'checkpointing.py')
  assert mutation_score._source_file(
      str(tmp_path), 'agents.utils.checkpointing.xǁCheckpointerǁsave__mutmut_1').endswith(
          'checkpointing.py')
  assert mutation_score._source_file(str(tmp_path), 'agents.missing.x_f__mutmut_1') is None

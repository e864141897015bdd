"""benchmarks/mutation_score.py: which mutants count as messages, and how the score is formed."""

import textwrap

from tests import helpers

mutation_score = helpers.load_script('benchmarks/mutation_score.py')

_SOURCE = textwrap.dedent('''\
    """The module's docstring."""
    import logging


    def check(x):
      """A function's docstring."""
      if x < 0:
        raise ValueError(
            f'x must be at least 0, got {x}.')
      logging.warning('x is %s', x)
      assert x < 10, 'x is too large'
      return {'key': x}
    ''')


def test_only_string_changes_are_string_only():
  assert mutation_score._string_only("raise ValueError('a')", "raise ValueError('XXaXX')")
  assert mutation_score._string_only("f'x {x}.'", "f'XXx {x}.XX'")
  assert not mutation_score._string_only("if x < 0:", "if x <= 0:")
  assert not mutation_score._string_only("return {'key': x}", "return {'key': None}")
  assert not mutation_score._string_only("a, b", "a")  # Removed tokens are no string change.


def test_message_lines_are_raises_asserts_messages_logs_and_docstrings(tmp_path):
  path = tmp_path / 'module.py'
  path.write_text(_SOURCE)
  lines = mutation_score._message_lines(str(path))
  assert {1, 6, 8, 9, 10, 11} <= lines  # Docstrings, the raise (both lines), the log, the assert.
  assert not {7, 12} & lines  # The condition and the returned dict are behaviour.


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

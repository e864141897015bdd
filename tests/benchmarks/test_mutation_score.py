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


def _span(line, text, part):
  """mutmut's span, [line, col, end line, end col], of the last `part` on `line` of `text`."""
  row = text.splitlines()[line - 1]
  col = row.rindex(part)
  return [line, col, line, col + len(part)]


def test_a_change_inside_a_message_is_a_message_and_one_to_what_is_raised_is_not(tmp_path):
  path = tmp_path / 'module.py'
  path.write_text(_SOURCE)
  spans = mutation_score._message_spans(str(path))
  def in_message(line, part):
    return mutation_score._in_message(_span(line, _SOURCE, part), spans)
  assert in_message(1, '"""The module\'s docstring."""')
  assert in_message(6, '"""A function\'s docstring."""')
  assert in_message(9, "f'x must be at least 0, got {x}.'")  # The raise's text,
  assert in_message(9, '{x}')  # and what the f-string shows.
  assert in_message(10, "'x is %s'")  # The log call's text.
  assert in_message(11, "'x is too large'")  # The assert's message.
  assert not in_message(7, 'x < 0')  # The condition,
  assert not in_message(8, 'ValueError')  # what is raised,
  assert not in_message(11, 'x < 10')  # what is asserted,
  assert not in_message(12, "{'key': x}")  # and the result are behaviour.
  assert not in_message(10, 'x')  # The log's arguments other than its text are scored too.
  # A span that starts in a message and ends past it is scored.
  assert not mutation_score._in_message([9, 8, 11, 4], spans)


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

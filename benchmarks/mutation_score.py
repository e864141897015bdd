r"""Mutation score of the core modules, each against only the tests that mirror it (mutmut 3).

  python benchmarks/mutation_score.py [--targets=checkpointing,learners,planning,suite]
      [--out=benchmarks/results/mutation] [--max_children=2] [--work=DIR]

A fault in a module should fail the tests of that module (tests/ mirrors the source tree), so
each target runs mutmut with its mirrored test paths as the only tests: mutmut 3 would otherwise
run, for each mutant, every test that happened to execute the mutated function.

Each target runs in a folder of its own (--work, default a temporary one; given, a killed run
continues where it stopped, as mutmut does): a copy of the checkout's tracked files, with a
[tool.mutmut] section naming the target's sources and tests. Mutants of messages and
docstrings are left out of the score: a mutant is one when its change is to string literals
only, inside a `raise`, an `assert`'s message, a warning or a log call, or a docstring. They are
counted apart, as are equivalent mutants, listed in `EQUIVALENT` with why.

Writes OUT/TARGET.json (every mutant's status and diff) and prints, per target, killed / scored
and the survivors' diffs. A run takes hours on 2 cores: run it between trainings, a target at a
time, never beside one.
"""

import ast
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import tokenize

from absl import app
from absl import flags

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Target: (source paths, the tests that mirror them).
TARGETS = {
    'checkpointing': (['agents/utils/checkpointing.py'], ['tests/agents/utils/test_checkpointing.py']),
    'learners': (['agents/learners/'], ['tests/agents/learners/']),
    'planning': (['agents/planning/'], ['tests/agents/planning/']),
    'suite': (['locogen_suite/'], ['tests/locogen_suite/']),
}
_TARGETS_DONE_WHEN = {'checkpointing': 0.9, 'learners': 0.9, 'planning': 0.9, 'suite': 0.8}

# Survivors that cannot change behaviour, by mutant name, with why. Filled in from the runs'
# listings; a name that no longer exists is reported, so the list cannot go stale silently.
EQUIVALENT = {}

_KILLED = {1, 3, 36, 24, -24, 152, 255, 37}  # Test failures and timeouts (mutmut's codes).
_SURVIVED = {0}
_NO_TESTS = {5, 33}
_LOG_CALLS = {'warn', 'warning', 'info', 'debug', 'error', 'exception', 'fatal', 'log', 'print',
              'write', 'echo'}

flags.DEFINE_list('targets', list(TARGETS), f'Which of {sorted(TARGETS)} to run.')
flags.DEFINE_string('out', os.path.join(_ROOT, 'benchmarks', 'results', 'mutation'),
                    'Folder of the TARGET.json results.')
flags.DEFINE_integer('max_children', 2, 'Mutants tested at once (mutmut --max-children).')
flags.DEFINE_string('work', None, 'Folder to run in (one subfolder per target), kept so that a '
                    'run continues where it stopped; default: a temporary folder, removed.')
FLAGS = flags.FLAGS


def _copy_checkout(destination):
  """Copies the tracked files (as they are in the work tree) and the shared data they read."""
  files = subprocess.run(['git', 'ls-files', '-z'], cwd=_ROOT, check=True,
                         capture_output=True).stdout.decode().split('\0')
  for name in filter(None, files):
    source = os.path.join(_ROOT, name)
    if os.path.isfile(source):
      os.makedirs(os.path.dirname(os.path.join(destination, name)), exist_ok=True)
      shutil.copy2(source, os.path.join(destination, name))


def _write_config(folder, sources, tests):
  """mutmut's section, added to the copy's pyproject.toml."""
  copied = sorted({name.split('/')[0] for name in os.listdir(folder)} -
                  {'.git', 'mutants', 'pyproject.toml', 'setup.py'})
  with open(os.path.join(folder, 'pyproject.toml'), 'a') as f:
    f.write('\n[tool.mutmut]\n')
    f.write(f'source_paths = {json.dumps(sources)}\n')
    f.write(f'also_copy = {json.dumps(copied)}\n')
    f.write(f'pytest_add_cli_args_test_selection = {json.dumps(tests)}\n')
    f.write('pytest_add_cli_args = ["-q", "-p", "no:cacheprovider"]\n')


def _string_only(before, after):
  """Whether two source fragments differ in string literals only."""
  def tokens(text):
    try:
      return [(t.type, t.string) for t in tokenize.generate_tokens(io.StringIO(text).readline)
              if t.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT,
                                tokenize.DEDENT, tokenize.COMMENT)]
    except (tokenize.TokenError, IndentationError, SyntaxError):
      return None
  a, b = tokens(before), tokens(after)
  if a is None or b is None or len(a) != len(b):
    return False
  return all(x == y or (x[0] == y[0] == tokenize.STRING) for x, y in zip(a, b))


def _message_lines(path):
  """Line numbers of `path` inside raises, assert messages, warning and log calls, docstrings."""
  tree = ast.parse(open(path).read())
  lines = set()
  def mark(node):
    lines.update(range(node.lineno, node.end_lineno + 1))
  for node in ast.walk(tree):
    if isinstance(node, ast.Raise):
      mark(node)
    elif isinstance(node, ast.Assert) and node.msg is not None:
      mark(node.msg)
    elif isinstance(node, ast.Call):
      func = node.func
      name = func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', '')
      if name in _LOG_CALLS:
        mark(node)
    elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Module)):
      body = node.body
      if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
          and isinstance(body[0].value.value, str)):
        mark(body[0])
  return lines


def _diff(folder, mutant):
  """mutmut's diff of one mutant: (removed lines, added lines, the first removed line's number)."""
  text = subprocess.run([sys.executable, '-m', 'mutmut', 'show', mutant], cwd=folder,
                        capture_output=True, text=True).stdout
  removed, added, line = [], [], None
  number = None
  for row in text.splitlines():
    if row.startswith('@@'):
      number = int(row.split()[1].split(',')[0][1:])  # -START,COUNT
    elif row.startswith('---') or row.startswith('+++'):
      continue
    elif row.startswith('-'):
      removed.append(row[1:])
      line = line or number
      number = (number or 0) + 1
    elif row.startswith('+'):
      added.append(row[1:])
    elif number is not None:
      number += 1
  return text, '\n'.join(removed), '\n'.join(added), line


def _results(folder):
  """{mutant name: exit code} from mutmut's .meta files of every source file."""
  codes = {}
  for root, _, names in os.walk(os.path.join(folder, 'mutants')):
    for name in names:
      if name.endswith('.py.meta'):
        with open(os.path.join(root, name)) as f:
          codes.update(json.load(f)['exit_code_by_key'])
  return codes


def _source_file(folder, mutant):
  """The source file of a mutant, named `package.module.x_function__mutmut_N` (a method's
  `package.module.xǁClassǁmethod__mutmut_N`): the longest dotted prefix that is a file."""
  parts = mutant.split('.')
  for end in range(len(parts) - 1, 0, -1):
    candidate = os.path.join(folder, *parts[:end]) + '.py'
    if os.path.isfile(candidate):
      return candidate
  return None


def _run_target(name, work):
  sources, tests = TARGETS[name]
  folder = os.path.join(work, name)
  if not os.path.isdir(folder):
    os.makedirs(folder)
    _copy_checkout(folder)
    _write_config(folder, sources, tests)
  print(f'[{name}] mutmut run in {folder}: sources {sources}, tests {tests}', flush=True)
  subprocess.run([sys.executable, '-m', 'mutmut', 'run', f'--max-children={FLAGS.max_children}'],
                 cwd=folder, check=False)
  codes = _results(folder)
  message_lines = {}
  rows = []
  for mutant, code in sorted(codes.items()):
    row = {'mutant': mutant, 'exit_code': code}
    if code in _KILLED:
      row['status'] = 'killed'
    elif code in _SURVIVED or code in _NO_TESTS:
      row['status'] = 'survived' if code in _SURVIVED else 'no tests'
      text, removed, added, line = _diff(folder, mutant)
      row['diff'] = text
      path = _source_file(folder, mutant)
      if path and path not in message_lines:
        message_lines[path] = _message_lines(path)
      if line and path and line in message_lines[path] and _string_only(removed, added):
        row['status'] = 'message'
      elif mutant in EQUIVALENT:
        row['status'] = 'equivalent'
        row['why'] = EQUIVALENT[mutant]
    else:
      row['status'] = f'not scored (exit code {code})'
    rows.append(row)
  return rows


def _summary(name, rows):
  counts = {}
  for row in rows:
    counts[row['status']] = counts.get(row['status'], 0) + 1
  killed = counts.get('killed', 0)
  scored = killed + counts.get('survived', 0) + counts.get('no tests', 0)
  score = killed / scored if scored else float('nan')
  return {'target': name, 'sources': TARGETS[name][0], 'tests': TARGETS[name][1],
          'counts': counts, 'score': score, 'done_when': _TARGETS_DONE_WHEN[name]}


def main(argv):
  del argv
  unknown = sorted(set(FLAGS.targets) - set(TARGETS))
  if unknown:
    raise app.UsageError(f'Unknown targets {unknown}; choose from {sorted(TARGETS)}.')
  work = FLAGS.work or tempfile.mkdtemp(prefix='mutation_')
  os.makedirs(FLAGS.out, exist_ok=True)
  try:
    for name in FLAGS.targets:
      rows = _run_target(name, work)
      summary = _summary(name, rows)
      summary['mutants'] = rows
      path = os.path.join(FLAGS.out, f'{name}.json')
      with open(path + '.tmp', 'w') as f:
        json.dump(summary, f, indent=1)
      os.replace(path + '.tmp', path)
      for row in rows:
        if row['status'] in ('survived', 'no tests'):
          print(f'--- {row["status"]}: {row["mutant"]}\n{row["diff"]}')
      print(f'[{name}] score {summary["score"]:.1%} (done when {summary["done_when"]:.0%}): '
            f'{summary["counts"]}; {path}', flush=True)
    stale = [m for m in EQUIVALENT if not any(m in open(os.path.join(FLAGS.out, f'{t}.json')).read()
                                               for t in FLAGS.targets)]
    if stale:
      print(f'EQUIVALENT names no mutant of these runs: {stale}')
  finally:
    if not FLAGS.work:
      shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
  app.run(main)

r"""Mutation score of the core modules, each against only the tests that mirror it (mutmut 3).

  python benchmarks/mutation_score.py [--targets=checkpointing,learners,planning,suite]
      [--out=benchmarks/results/mutation] [--max_children=2] [--work=DIR [--score_only]]

A fault in a module should fail the tests of that module (tests/ mirrors the source tree), so
each target runs mutmut with its mirrored test paths as the only tests: mutmut 3 would otherwise
run, for each mutant, every test that happened to execute the mutated function.

Each target runs in a folder of its own (--work, default a temporary one; given, a killed run
continues where it stopped, and a run after a change re-tests only the mutants that the changed
sources and tests can affect, as mutmut 3 does): a copy of the checkout's tracked files, with a
[tool.mutmut] section naming the target's sources and tests. Mutants of messages and
docstrings are left out of the score: a mutant is one when every node it changes (its function
beside mutmut's copy of the original) lies inside a message, that is a string literal or
f-string of a `raise`, an `assert`'s message, an exception it builds, the text of a warning or
log call, or a docstring. A mutant that drops a raise, or changes what is raised, when, or a
warning's other arguments, is scored. They are counted apart, as are equivalent mutants,
listed in `EQUIVALENT` with why. Segfaults are not scored either: mutmut forks each run from a
process that has started threads (MuJoCo's rollout pool, Ray), and a child can crash for that
alone.

Writes OUT/TARGET.json (every mutant's status, and the survivors' diffs) and prints, per
target, killed / scored and the survivors' diffs. On 2 cores checkpointing takes about 6
minutes, learners 20 and planning 35: run them between trainings, never beside one.
"""

import ast
import difflib
import json
import os
import shutil
import subprocess
import sys
import tempfile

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
# Tests that cannot run in mutmut's copy: the wheel test builds from `git ls-files`, and the copy
# is no git checkout (it would also build a wheel for every mutant).
_DESELECTED = {'suite': ['tests/locogen_suite/test_model_files.py::'
                         'test_installed_wheel_loads_every_model_by_path']}
_TARGETS_DONE_WHEN = {'checkpointing': 0.9, 'learners': 0.9, 'planning': 0.9, 'suite': 0.8}

# Survivors that cannot change behaviour, by mutant name, with why. Filled in from the runs'
# listings; a name that no longer exists is reported, so the list cannot go stale silently.
_CK, _PL = 'agents.utils.checkpointing.', 'agents.planning.'
EQUIVALENT = {
    _CK + 'x__feed__mutmut_42': "'UTF-8' names the same codec as 'utf-8'.",
    _CK + 'x__check_sizes__mutmut_48': "Walking (key, item) of a list too: its keys are its "
                                       "indices, ints, which are never walked.",
    _CK + 'x_read__mutmut_14': 'Reads MAX_FILE_BYTES + 1 bytes of a file already too large, '
                               'which is then refused by its size all the same.',
    _CK + 'x_read__mutmut_15': 'Reads the whole file: at most MAX_FILE_BYTES for a file that '
                               'does not grow while it is read; one that grows is refused after.',
    _CK + 'x_read__mutmut_17': 'Reads up to MAX_FILE_BYTES + 2: anything past the limit is '
                               'refused either way.',
    _CK + 'x_read__mutmut_19': 'The bytes kept for a file already too large: it is refused by '
                               'its size before they are looked at.',
    _CK + 'x_decode__mutmut_14': 'weights_only=None: torch 2.6 and later take it as True (the '
                                 'default); on torch < 2.6 it would unpickle, and '
                                 'test_checkpoints_are_never_unpickled fails.',
    _CK + 'x_decode__mutmut_17': 'weights_only left out: the same as x_decode__mutmut_14.',
    # The learners'. Their log-probabilities and entropies are [batch, action]: axis +1 is -1.
    'agents.learners.ppo.xǁPPOLearnerǁstep__mutmut_61': 'sum(+1) of a 2-D log-prob is sum(-1).',
    'agents.learners.ppo.xǁPPOLearnerǁstep__mutmut_75': 'sum(+1) of a 2-D entropy is sum(-1).',
    'agents.learners.reinforce.xǁReinforceLearnerǁstep__mutmut_11': 'sum(+1) of a 2-D log-prob '
                                                                   'is sum(-1).',
    'agents.learners.ppo.xǁPPOLearnerǁstep__mutmut_46': 'std - 1e-8 for std + 1e-8: 2e-8 in the '
                                                        'divisor, below float32 resolution.',
    'agents.learners.reinforce.x_policy_gradient_loss__mutmut_4': 'The same as ppo\'s '
                                                                  'step__mutmut_46.',
    # Adam's fused kernel computes the update of the loop over parameters, to rounding.
    'agents.learners.on_policy.xǁOnPolicyLearnerǁ__init____mutmut_21': 'fused=None: Adam\'s '
                                                                        'loop, the same update.',
    'agents.learners.on_policy.xǁOnPolicyLearnerǁ__init____mutmut_25': 'fused left out: the same.',
    'agents.learners.on_policy.xǁOnPolicyLearnerǁ__init____mutmut_30': 'fused=False: the same.',
    'agents.learners.sac.xǁSACLearnerǁ__init____mutmut_33': 'fused=None: the same update.',
    'agents.learners.sac.xǁSACLearnerǁ__init____mutmut_35': 'fused left out: the same update.',
    'agents.learners.sac.xǁSACLearnerǁ__init____mutmut_48': 'fused=False: the same update.',
    'agents.learners.sac.xǁSquashedGaussianPolicyǁ_heads__mutmut_8': 'chunk(dim=+1) of the '
                                                                      '2-D output is dim=-1.',
    'agents.learners.sac.xǁSquashedGaussianPolicyǁsample_features__mutmut_29': 'sum(+1) of a '
                                                                               '2-D log-prob.',
    'agents.learners.sac.xǁTwinCriticǁforward__mutmut_20': 'cat(+1) of 2-D features is cat(-1).',
    'agents.learners.sac.xǁTwinCriticǁforward__mutmut_44': 'The bias is [num, 1, 1]: squeeze(1) '
                                                           'leaves [num, 1], as squeeze(-1) does.',
    'agents.learners.sac.xǁTwinCriticǁforward__mutmut_45': 'squeeze(-2) of [num, 1, 1]: the same.',
    'agents.learners.sac.xǁSACLearnerǁ_update__mutmut_13': 'mean(+1) of the [num, batch] errors '
                                                           'is mean(-1).',
    'agents.learners.sac.xǁSACLearnerǁ__init____mutmut_68': "float('NAN') is float('nan').",
    'agents.learners.sac.xǁSACLearnerǁ__init____mutmut_69': 'A 7th placeholder metric: the '
                                                            'metrics zip six names with them.',
    'agents.learners.sac.xǁSACActorǁupdate__mutmut_1': 'update() does not read `wait`: weights '
                                                       'are taken in place, there is nothing to '
                                                       'wait for.',
    'agents.learners.ppo.xǁPPOLearnerǁstep__mutmut_107': 'A ratio at exactly 1 +- clip_epsilon '
                                                         'counted as clipped: in float32 one '
                                                         'never lands there.',
    'agents.learners.on_policy.x_explained_variance__mutmut_13': "float('NAN') is "
                                                                 "float('nan').",
    'agents.learners.regression.x_regress__mutmut_17': 'batches starts at 1: it is reset to 0 '
                                                       'by every epoch, and with no epoch the '
                                                       'loss sum 0 / 1 is still 0.',
    'agents.learners.regression.x_regress__mutmut_44': 'sum(+1) of the 2-D squared errors.',
    # The planning's.
    _PL + 'labels.xǁLabelConfigǁvalidate__mutmut_7': "The method left out: validation is the "
                                                     "same for 'mppi' and the default.",
    _PL + 'planner.x_parse_options__mutmut_18': "rpartition('='): the same for NAME=VALUE; an "
                                                "item with two '=' is refused either way.",
    _PL + 'planner.xǁMPCPolicyǁ__init____mutmut_43': 'getattr without a default: every task the '
                                                     'planner accepts (check_task) has COMMAND.',
    _PL + 'planner.xǁMPCPolicyǁ__init____mutmut_51': 'The first index 1: the first call replans '
                                                     '(there is no plan) and sets it to 0.',
    _PL + 'planner.xǁPlannerǁ_iterate__mutmut_8': "MPPI sampling with self._std: MPPI never "
                                                  "refits it, so it holds config.noise (reset "
                                                  "fills it, advance shifts a constant).",
    _PL + 'planner.xǁPlannerǁ_prior_distance__mutmut_28': 'reshape(n, -2): numpy takes any '
                                                          'negative size as the one inferred.',
    _PL + 'planner.xǁPlannerǁ_prior_distance__mutmut_32': "The prior's float32 actions kept as "
                                                          "float32: the distance to rounding.",
    _PL + 'planner.xǁPlannerǁ_prior_distance__mutmut_34': 'The same as _prior_distance__mutmut_32.',
    _PL + 'planner.xǁPlannerǁsimulate__mutmut_3': 'Controls kept in their dtype: they are cast '
                                                  'to float64 as they are copied into the buffer.',
    _PL + 'planner.xǁPlannerǁsimulate__mutmut_5': 'The same as simulate__mutmut_3.',
    _PL + 'planner.xǁPlannerǁsimulate__mutmut_9': 'The unused rows (NaN for the first control) '
                                                  'are rolled out but never returned.',
    **{f'{_PL}planner.xǁMPCPolicyǁ{name}__mutmut_{n}': 'flush: when the summary reaches stderr, '
                                                        'not what it says.'
       for name, numbers in (('__call__', (46, 49, 50)), ('close', (4, 7, 8)))
       for n in numbers},
}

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
flags.DEFINE_bool('score_only', False, 'Score the mutants already run in --work (after a change '
                  'to EQUIVALENT or to the rule for messages) without running mutmut.')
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


def _write_config(folder, sources, tests, deselected=()):
  """mutmut's section, added to the copy's pyproject.toml."""
  copied = sorted({name.split('/')[0] for name in os.listdir(folder)} -
                  {'.git', 'mutants', 'pyproject.toml'})
  with open(os.path.join(folder, 'pyproject.toml'), 'a') as f:
    f.write('\n[tool.mutmut]\n')
    f.write(f'source_paths = {json.dumps(sources)}\n')
    f.write(f'also_copy = {json.dumps(copied)}\n')
    f.write(f'pytest_add_cli_args_test_selection = {json.dumps(tests)}\n')
    arguments = ['-q', '-p', 'no:cacheprovider'] + [f'--deselect={test}' for test in deselected]
    f.write(f'pytest_add_cli_args = {json.dumps(arguments)}\n')


def _is_text(node):
  return isinstance(node, ast.JoinedStr) or (isinstance(node, ast.Constant)
                                             and isinstance(node.value, str))


def _message_nodes(function):
  """The nodes of `function`'s messages, and all below them: its docstring, and the string
  literals and f-strings of raises, assert messages, the exceptions it builds (a call of a name
  ending in Error or Exception) and its warning and log calls."""
  roots = []
  if (function.body and isinstance(function.body[0], ast.Expr)
      and _is_text(function.body[0].value)):
    roots.append(function.body[0])
  for node in ast.walk(function):
    if isinstance(node, ast.Raise) and node.exc is not None:
      roots.extend(n for n in ast.walk(node.exc) if _is_text(n))
    elif isinstance(node, ast.Assert) and node.msg is not None:
      roots.append(node.msg)
    elif isinstance(node, ast.Call):
      func = node.func
      name = func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', '')
      if name in _LOG_CALLS or name.endswith(('Error', 'Exception')):
        roots.extend(n for argument in node.args for n in ast.walk(argument) if _is_text(n))
  return {id(n) for root in roots for n in ast.walk(root)}


def _differences(a, b):
  """The outermost nodes of `a` where tree `b` differs from it."""
  if type(a) is not type(b):
    return [a]
  if not isinstance(a, ast.AST):
    return [] if a == b else [None]  # A changed name, operator or constant: its parent differs.
  found = []
  for field in a._fields:
    x, y = getattr(a, field, None), getattr(b, field, None)
    if isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
      pairs = zip(x, y)
    elif isinstance(x, list) or isinstance(y, list):
      return [a]  # Arguments or statements removed or added.
    else:
      pairs = [(x, y)]
    for child_a, child_b in pairs:
      inner = _differences(child_a, child_b)
      found.extend(a if n is None else n for n in inner)
  return found


def _functions(source):
  """{name: function node} of every function in `source`, methods included."""
  return {n.name: n for n in ast.walk(ast.parse(source))
          if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}


def _is_message_mutant(functions, function_name):
  """Whether mutant `function_name` changes messages only. `functions` are those of mutmut's
  mutated module: each function's original as NAME__mutmut_orig beside its NAME__mutmut_N."""
  original = functions.get(function_name.rsplit('__mutmut_', 1)[0] + '__mutmut_orig')
  mutant = functions.get(function_name)
  if original is None or mutant is None:
    return False
  messages = _message_nodes(original)
  changed = _differences(original, mutant)
  # The names differ by construction; the function node itself is never a message.
  changed = [n for n in changed if n is not original]
  return bool(changed) and all(id(n) in messages for n in changed)


def _diff(source, functions, function_name):
  """The diff of mutant `function_name` against its original, from mutmut's mutated module."""
  original = functions[function_name.rsplit('__mutmut_', 1)[0] + '__mutmut_orig']
  before = ast.get_source_segment(source, original, padded=True).splitlines()
  after = ast.get_source_segment(source, functions[function_name], padded=True).splitlines()
  after[0] = after[0].replace(functions[function_name].name, original.name, 1)
  return '\n'.join(difflib.unified_diff(before, after, 'original', function_name, lineterm=''))


def _results(folder):
  """{mutant name: (exit code, first line of the mutated code in its source file)}, from
  mutmut's .meta files of every source file."""
  found = {}
  for root, _, names in os.walk(os.path.join(folder, 'mutants')):
    for name in names:
      if name.endswith('.py.meta'):
        with open(os.path.join(root, name)) as f:
          meta = json.load(f)
        spans = meta.get('source_span_by_key', {})
        for mutant, code in meta['exit_code_by_key'].items():
          span = spans.get(mutant)
          found[mutant] = code, span[0] if span else None
  return found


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
  # Refreshed on every run: mutmut then re-tests what changed in the sources and tests since
  # its last run in this folder, and keeps the rest of its verdicts.
  os.makedirs(folder, exist_ok=True)
  _copy_checkout(folder)
  _write_config(folder, sources, tests, _DESELECTED.get(name, ()))
  print(f'[{name}] mutmut run in {folder}: sources {sources}, tests {tests}', flush=True)
  # mutmut forks each mutant's test run from one process that has imported torch: with torch's
  # OpenMP pool started in the parent, the children hang until mutmut's timeout.
  env = dict(os.environ, OMP_NUM_THREADS='1', MKL_NUM_THREADS='1')
  if not FLAGS.score_only:
    subprocess.run([sys.executable, '-m', 'mutmut', 'run',
                    f'--max-children={FLAGS.max_children}'], cwd=folder, env=env, check=False)
  modules = {}  # path: (source, functions)
  rows = []
  for mutant, (code, line) in sorted(_results(folder).items()):
    row = {'mutant': mutant, 'exit_code': code, 'line': line}
    path = _source_file(os.path.join(folder, 'mutants'), mutant)
    if path and path not in modules:
      with open(path) as f:
        source = f.read()
      modules[path] = source, _functions(source)
    function_name = mutant.split('.')[-1]
    # Messages are left out whether a test caught them or not: the score is of behaviour.
    if path and _is_message_mutant(modules[path][1], function_name):
      row['status'] = 'message'
    elif code in _KILLED:
      row['status'] = 'killed'
    elif code in _SURVIVED or code in _NO_TESTS:
      row['status'] = 'survived' if code in _SURVIVED else 'no tests'
      row['diff'] = _diff(*modules[path], function_name) if path else ''
      if mutant in EQUIVALENT:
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
  if FLAGS.score_only and not FLAGS.work:
    raise app.UsageError('--score_only scores the runs in --work: name it.')
  work = FLAGS.work or tempfile.mkdtemp(prefix='mutation_')
  os.makedirs(FLAGS.out, exist_ok=True)
  seen, prefixes = set(), []
  try:
    for name in FLAGS.targets:
      rows = _run_target(name, work)
      seen.update(row['mutant'] for row in rows)
      prefixes.extend(source.removesuffix('.py').replace('/', '.') for source in TARGETS[name][0])
      summary = _summary(name, rows)
      summary['mutants'] = rows
      path = os.path.join(FLAGS.out, f'{name}.json')
      with open(path + '.tmp', 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=1, ensure_ascii=False)
      os.replace(path + '.tmp', path)
      for row in rows:
        if row['status'] in ('survived', 'no tests'):
          print(f'--- {row["status"]}: {row["mutant"]}\n{row["diff"]}')
      print(f'[{name}] score {summary["score"]:.1%} (done when {summary["done_when"]:.0%}): '
            f'{summary["counts"]}; {path}', flush=True)
    stale = [m for m in EQUIVALENT if m not in seen and any(m.startswith(p) for p in prefixes)]
    if stale:
      print(f'EQUIVALENT names no mutant of these runs: {stale}')
  finally:
    if not FLAGS.work:
      shutil.rmtree(work, ignore_errors=True)


if __name__ == '__main__':
  app.run(main)

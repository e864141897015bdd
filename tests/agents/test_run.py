"""agents/run.py and agents/evaluate.py from the command line: bad flags, a smoke run, resume."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from agents.utils import checkpointing

_REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_RUN = os.path.join(_REPO, 'agents', 'run.py')
_EVALUATE = os.path.join(_REPO, 'agents', 'evaluate.py')
# Small and in-process, so each run costs seconds.
_TINY = ['--num_envs=2', '--num_workers=0', '--network=16,16']


def _python(*args, **kwargs):
  return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                        cwd=kwargs.pop('cwd', _REPO), timeout=kwargs.pop('timeout', 240), **kwargs)


@pytest.mark.parametrize('flag, expected', [
    ('--task=walk_sideways', 'walk_pos_x'),  # The message lists the valid tasks.
    ('--agent=dqn', 'ppo'),
    ('--network=64,x', '--network must be positive integers'),
    ('--num_steps=0', 'num_steps'),
    ('--noise_obs=-1', 'noise_obs'),
])
def test_run_rejects_bad_flags_in_one_line(flag, expected):
  result = _python(_RUN, flag)
  assert result.returncode != 0
  assert expected in result.stderr
  assert 'Traceback' not in result.stderr


def test_run_smoke_trains_saves_and_evaluates(tmp_path):
  workdir = str(tmp_path / 'run')
  result = _python(_RUN, '--task=walk_pos_x', '--num_steps=600', '--eval_episodes=1',
                   f'--workdir={workdir}', *_TINY)
  assert result.returncode == 0, result.stderr[-2000:]
  for name in ('checkpoint.pt', 'policy.pt', 'episodes.csv', 'learner.csv', 'eval.json'):
    assert os.path.exists(os.path.join(workdir, name)), name
  metrics = json.load(open(os.path.join(workdir, 'eval.json')))
  assert metrics['episodes'] == 1 and 0 <= metrics['fall_rate'] <= 1
  assert 'mean_speed' in result.stdout

  # A finished run's workdir is not overwritten without --resume.
  again = _python(_RUN, '--task=walk_pos_x', '--num_steps=600', f'--workdir={workdir}', *_TINY)
  assert again.returncode != 0 and '--resume' in again.stderr

  # evaluate.py reads the task from the policy file and writes its JSON.
  out = str(tmp_path / 'eval.json')
  result = _python(_EVALUATE, f'--policy={workdir}/policy.pt', '--episodes=1', f'--json={out}')
  assert result.returncode == 0, result.stderr[-2000:]
  assert json.load(open(out))['task'] == 'walk_pos_x'
  bad = _python(_EVALUATE, f'--policy={tmp_path}/missing.pt')
  assert bad.returncode != 0 and 'No checkpoint' in bad.stderr and 'Traceback' not in bad.stderr


def _learner_steps(path):
  header, *rows = open(path).read().splitlines()
  column = header.split(',').index('steps')
  return [int(row.split(',')[column]) for row in rows]


def test_resume_after_kill_9_loses_at_most_one_interval(tmp_path):
  workdir = str(tmp_path / 'run')
  checkpoint = os.path.join(workdir, 'checkpoint.pt')
  command = [sys.executable, _RUN, '--task=walk_pos_x', '--num_steps=1000000',
             '--checkpoint_interval=1', '--eval_episodes=0', f'--workdir={workdir}', *_TINY]
  process = subprocess.Popen(command, cwd=_REPO, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
  try:
    deadline = time.time() + 120
    # Wait for a checkpoint after at least two learner updates, then kill without warning.
    while time.time() < deadline:
      if os.path.exists(checkpoint):
        steps = checkpointing.load(checkpoint)['counter'].get('steps', 0)
        if steps >= 2 * 128 * 2:
          break
      time.sleep(0.5)
    else:
      pytest.fail('no checkpoint appeared')
    time.sleep(1.5)
    process.send_signal(signal.SIGKILL)
    killed_at = time.time()
    process.wait()
  finally:
    if process.poll() is None:
      process.kill()
  state = checkpointing.load(checkpoint)  # The kill never leaves a half-written checkpoint.
  saved_steps = state['counter']['steps']
  saved_updates = state['learner']['num_updates']
  assert saved_updates >= 2
  # At most one interval (1 s) was lost, plus the learner update it waits for.
  assert killed_at - state['time'] < 1 + 3, killed_at - state['time']
  learner_csv = os.path.join(workdir, 'learner.csv')
  assert max(_learner_steps(learner_csv)) > saved_steps  # Rows the resume must drop.

  target = saved_steps + 600
  result = _python(_RUN, '--task=walk_pos_x', f'--num_steps={target}', '--resume',
                   '--eval_episodes=0', f'--workdir={workdir}', *_TINY)
  assert result.returncode == 0, result.stderr[-2000:]
  resumed = checkpointing.load(checkpoint)
  assert resumed['counter']['steps'] >= target
  assert resumed['learner']['num_updates'] > saved_updates  # It continued, not restarted.
  assert f'resumed at step {saved_steps} (update {saved_updates})' in result.stdout
  # The counter continued: learner steps only increase, and the resumed run's first update is
  # one rollout (2 x 64 steps) past the checkpoint, not one from 0.
  steps = _learner_steps(learner_csv)
  assert steps == sorted(steps) and len(set(steps)) == len(steps)
  assert min(s for s in steps if s > saved_steps) <= saved_steps + 2 * 64
  assert resumed['updates'] - saved_updates <= 600 // 128 + 2  # ~600 steps, not `target`.
  # The step count continued from the checkpoint: far fewer than `target` new steps were run.
  episodes = open(os.path.join(workdir, 'episodes.csv')).read().splitlines()
  assert episodes[0].startswith('episode_return')  # One header, appended to across restarts.
  assert sum(line.startswith('episode_return') for line in episodes) == 1


def test_resume_rejects_a_different_run(tmp_path):
  workdir = str(tmp_path / 'run')
  first = _python(_RUN, '--task=walk_pos_x', '--num_steps=300', '--eval_episodes=0',
                  f'--workdir={workdir}', *_TINY)
  assert first.returncode == 0, first.stderr[-2000:]
  other = _python(_RUN, '--task=walk_neg_y', '--num_steps=600', '--resume', '--eval_episodes=0',
                  f'--workdir={workdir}', *_TINY)
  assert other.returncode != 0
  assert 'different run' in other.stderr and 'Traceback' not in other.stderr
  with open(os.path.join(workdir, 'checkpoint.pt'), 'r+b') as f:
    f.truncate(100)
  corrupt = _python(_RUN, '--task=walk_pos_x', '--num_steps=600', '--resume',
                    '--eval_episodes=0', f'--workdir={workdir}', *_TINY)
  assert corrupt.returncode != 0 and 'corrupt' in corrupt.stderr
  assert 'Traceback' not in corrupt.stderr


def test_view_without_a_display_says_so_in_one_line(tmp_path):
  from agents import networks  # pylint: disable=g-import-not-at-top
  from agents import policies  # pylint: disable=g-import-not-at-top
  import locogen_suite  # pylint: disable=g-import-not-at-top
  spec = locogen_suite.load('locogen_ant', 'goto').observation_spec()
  keys = tuple(spec)
  config = networks.NetworkConfig(keys, networks.observation_size(spec, keys), 8, (8,))
  path = str(tmp_path / 'policy.pt')
  policies.save_policy(path, networks.GaussianPolicy(config), {'task': 'goto'})
  env = {k: v for k, v in os.environ.items()
         if k not in ('DISPLAY', 'WAYLAND_DISPLAY', 'MUJOCO_GL', 'PYOPENGL_PLATFORM')}
  result = _python(os.path.join(_REPO, 'agents', 'view.py'), f'--policy={path}', env=env)
  assert result.returncode == 1
  # One line, GLFW's warnings not included, and it names the headless route.
  [message] = (result.stdout + result.stderr).strip().splitlines()
  assert 'needs a display' in message
  assert f'python -m agents.evaluate --policy={path} --task=goto --episodes=1 --video=goto.mp4' in (
      message)
  missing = _python(os.path.join(_REPO, 'agents', 'view.py'), f'--policy={tmp_path}/none.pt',
                    env=env)
  assert missing.returncode == 1 and 'No checkpoint' in missing.stderr
  # Pretrained controllers go by name; an unknown name lists them.
  named = _python(os.path.join(_REPO, 'agents', 'view.py'), '--policy=walk_flat', env=env,
                  cwd=str(tmp_path))
  assert named.returncode == 1 and 'needs a display' in named.stderr
  unknown = _python(os.path.join(_REPO, 'agents', 'view.py'), '--policy=walk_flt', env=env)
  assert unknown.returncode == 1 and 'walk_flat, ' in unknown.stderr


def test_evaluate_prints_the_table_of_run_py_and_json_on_request(tmp_path):
  args = ['-m', 'agents.evaluate', '--policy=walk_pos_x', '--episodes=1',
          '--task_kwargs={"time_limit": 0.5}']
  result = _python(*args, cwd=str(tmp_path))  # A pretrained name, from outside the repo.
  assert result.returncode == 0, result.stderr[-2000:]
  lines = result.stdout.strip().splitlines()
  assert lines[0] == 'evaluation of walk_pos_x on walk_pos_x (deterministic, 1 episodes, seed 0):'
  assert '              episodes: 1' in lines and any('mean_speed: ' in line for line in lines)
  as_json = _python(*args, '--json=-', cwd=str(tmp_path))
  assert as_json.returncode == 0, as_json.stderr[-2000:]
  metrics = json.loads(as_json.stdout)
  assert metrics['episodes'] == 1 and metrics['policy'] == 'walk_pos_x'


@pytest.mark.parametrize('flag, expected', [
    ('--learner=num_epochs', 'name=value'),
    ('--learner=epochs=3', "valid fields: ['anneal_learning_rate'"),
    ('--learner=num_epochs=many', 'num_epochs must be a int'),
])
def test_run_rejects_bad_learner_overrides(flag, expected, tmp_path):
  result = _python(_RUN, flag, '--num_steps=10', f'--workdir={tmp_path}', *_TINY)
  assert result.returncode != 0
  assert expected in result.stderr and 'Traceback' not in result.stderr


_COMPARE = os.path.join(_REPO, 'agents', 'compare.py')


@pytest.mark.parametrize('args, expected', [
    (['--task=walk_pos_x', '--agent=selector'], 'runs on the tasks'),
    (['--task=goto', '--agent=selector', '--primitives=/nonexistent'], 'Missing primitive'),
    (['--task=goto', '--agent=block_alternate', '--learner=regression_target=median'],
     'regression_target must be one of'),
    (['--task=goto', '--agent=selector', '--act_every=0'], 'act_every'),
])
def test_generalising_agents_reject_bad_input_in_one_line(args, expected, tmp_path):
  result = _python(_RUN, *args, f'--workdir={tmp_path / "run"}', *_TINY)
  assert result.returncode != 0
  assert expected in result.stderr, result.stderr
  assert 'Traceback' not in result.stderr


def test_compare_names_missing_policies_and_methods_in_one_line(tmp_path):
  result = _python(_COMPARE, f'--pretrained={tmp_path}', '--methods=steer')
  assert result.returncode != 0 and 'missing policy files' in result.stderr
  result = _python(_COMPARE, '--methods=oracle')
  assert result.returncode != 0 and 'valid methods' in result.stderr
  assert 'Traceback' not in result.stderr
  result = _python(_COMPARE, '--methods=mpc', '--mpc=horizon=-1')
  assert result.returncode != 0 and '--mpc: horizon must be positive' in result.stderr
  result = _python(_COMPARE, '--methods=mpc', '--planner_episodes=0')
  assert result.returncode != 0 and '--planner_episodes is 0' in result.stderr
  result = _python(_COMPARE, f'--pretrained={tmp_path}', '--planner_episodes=0')
  assert result.returncode != 0 and 'no policy files' in result.stderr
  assert 'Traceback' not in result.stderr


def test_steer_agent_writes_a_controller_that_evaluate_runs(tmp_path, capsys):
  workdir = tmp_path / 'steer'
  result = _python(_RUN, '--task=goto', '--agent=steer', f'--workdir={workdir}',
                   '--eval_episodes=1')
  assert result.returncode == 0, result.stderr
  assert json.loads((workdir / 'eval.json').read_text())['episodes'] == 1
  assert result.stdout.count('evaluation (deterministic, 1 episodes):') == 1  # Not twice.
  # A Python call writes the same files, eval.json included, and prints the same lines.
  from agents import experiments  # pylint: disable=g-import-not-at-top
  called = tmp_path / 'python'
  experiments.train(experiments.TrainConfig(task='goto', agent='steer', workdir=str(called),
                                          eval_episodes=1))
  assert sorted(os.listdir(called)) == sorted(os.listdir(workdir))
  assert (called / 'eval.json').read_text() == (workdir / 'eval.json').read_text()
  assert (capsys.readouterr().out.replace(str(called), 'WORKDIR') ==
          result.stdout.replace(str(workdir), 'WORKDIR'))
  experiments.train(experiments.TrainConfig(task='goto', agent='steer', workdir=str(tmp_path / 'n'),
                                          eval_episodes=0), progress=False)
  assert not (tmp_path / 'n' / 'eval.json').exists()
  with pytest.raises(ValueError, match='--eval_episodes must be 0 or more'):
    experiments.train(experiments.TrainConfig(task='goto', agent='steer', eval_episodes=-1))

r"""Trains a locogen policy.

  python agents/run.py --task=walk_neg_y [--agent=ppo|reinforce] [--num_steps=N] [--num_envs=K]
      [--seed=S] [--workdir=DIR] [--resume] [--noise_obs=SIGMA] [--noise_hidden=SIGMA]
      [--network=128,128] [--actors=local|ray] [--num_actors=N] [--ray_address=auto]
  python agents/run.py --task=goto --agent=selector|flat|steer|block_alternate
      [--primitives=agents/pretrained] [--act_every=3]
  python agents/run.py --task=joystick --agent=command [--curriculum=warm_start]
      [--push_speed=1 --push_interval=2] [--fall_cost=C] [--still_margin=0.3]
      [--init_policy=walk_takeover]

Steps are always control steps of the environment, so budgets compare across agents.
The run writes checkpoint.pt (every --checkpoint_interval seconds and at the end), policy.pt,
episodes.csv, learner.csv and eval.json to its workdir (default runs/TASK_AGENT_sSEED), and ends
with a deterministic evaluation. After a kill, the same command with --resume continues.
With --actors=ray the environments run on Ray actors (`pip install -e '.[distributed]'`), on this
machine or, with --ray_address=auto, on a cluster started with `ray start` (BUILD_NOTES.md).
Ctrl-C, SIGTERM and SIGHUP (what `timeout`, `kill`, schedulers and container stops send) all save
the checkpoint and end the run with one line and exit status 128 + the signal's number.
"""

import os
import signal
import sys

if __package__ in (None, ''):  # Run as a script: make the repository's packages importable.
  sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault('MUJOCO_GL', 'egl')  # Training renders nothing; this avoids GLFW's warning.

from absl import app  # pylint: disable=g-import-not-at-top
from absl import flags

from agents import environment_loop
from agents import experiments
from agents import registry
from agents.envs import vector_env
from agents.experiments import run_directory
from agents.utils import checkpointing
from agents.utils import files
import locogen_suite

_TASKS = sorted({task for _, task in locogen_suite.ALL_TASKS})
_DEFAULTS = experiments.TrainConfig()

flags.DEFINE_enum('task', _DEFAULTS.task, _TASKS, 'Task to train on.')
flags.DEFINE_enum('agent', _DEFAULTS.agent, registry.names(), '; '.join(
    f'{name}: {module.HELP}' + (f' ({"/".join(module.TASKS)})' if module.TASKS else '')
    for name, module in registry.methods().items()) + '.')
flags.DEFINE_string('primitives', _DEFAULTS.primitives,
                    'Folder of the primitive policies walk_pos_x.pt ... walk_neg_y.pt.')
flags.DEFINE_integer('act_every', _DEFAULTS.act_every,
                     'Control steps each selector choice is held for.', lower_bound=1)
flags.DEFINE_integer('num_steps', _DEFAULTS.num_steps, 'Environment steps to train for.',
                     lower_bound=1)
flags.DEFINE_integer('num_envs', _DEFAULTS.num_envs, 'Environments stepped together.',
                     lower_bound=1)
flags.DEFINE_integer('num_workers', min(2, os.cpu_count() or 1),
                     'Worker processes stepping the environments (0: in this process); for the '
                     'walk, goto and joystick tasks of ppo, reinforce, flat and sac, the threads '
                     'of the one MuJoCo batch that steps them (agents/envs/rollout_env.py).',
                     lower_bound=0)
flags.DEFINE_enum('actors', _DEFAULTS.actors, ['local', 'ray'],
                  'Where the environments run: local worker processes (--num_workers) or Ray '
                  'actors (--num_actors, --ray_address).')
flags.DEFINE_integer('num_actors', None, 'Ray actors, each stepping a slice of the environments; '
                     'default one per CPU of the Ray cluster.', lower_bound=1)
flags.DEFINE_string('ray_address', None, 'With --actors=ray: the Ray cluster to join; auto joins '
                    'the one `ray start` made on this machine. Default: a local Ray on this '
                    'machine\'s CPUs.')
flags.DEFINE_integer('seed', _DEFAULTS.seed, 'Seed of the networks and environments.')
flags.DEFINE_string('workdir', None, 'Run folder; default runs/TASK_AGENT_sSEED.')
flags.DEFINE_bool('resume', False, 'Continue from the workdir\'s checkpoint.')
flags.DEFINE_float('noise_obs', 0.0, 'Std of training-time observation noise (sigma_eps).',
                   lower_bound=0.0)
flags.DEFINE_float('noise_hidden', 0.0, 'Std of training-time hidden-layer noise (sigma_gamma).',
                   lower_bound=0.0)
flags.DEFINE_list('network', None, 'Hidden layer sizes, e.g. 64,64; default: the agent\'s preset ('
                  + '; '.join(f'{name} {"x".join(map(str, module.PRESET["hidden"]))}'
                              for name, module in registry.methods().items()
                              if 'hidden' in module.PRESET) + ').')
flags.DEFINE_enum('activation', None, ['tanh', 'relu', 'elu'], 'Hidden activation.')
flags.DEFINE_float('checkpoint_interval', _DEFAULTS.checkpoint_interval,
                   'Seconds between checkpoints.', lower_bound=1.0)
flags.DEFINE_list('learner', [], 'Overrides of the method\'s learner config, e.g. '
                  'learning_rate=1e-3,num_epochs=10 (fields of its config dataclass, such as '
                  'PPOConfig).')
flags.DEFINE_string('init_policy', None, 'A policy file whose network the run starts from '
                    '(fine-tuning; on-policy agents such as ppo). Its network must match the '
                    'run\'s.')
flags.DEFINE_float('init_log_std', None, 'With --init_policy: start from this exploration '
                   'log-std (e.g. -1, std 0.37) instead of the file\'s.')
flags.DEFINE_string('recipe', _DEFAULTS.recipe, 'A named recipe of the agent: the flags it sets, '
                    'where left at their defaults (ppo: walk_in_ten_minutes; agents/README.md).')
flags.DEFINE_bool('overlap', _DEFAULTS.overlap, 'On-policy agents: the learner updates on '
                  'one rollout while the actor collects the next, at a policy lag of one update '
                  '(agent.OverlappingAgent).')
flags.DEFINE_string('start_states', None, 'Walk tasks: a pool of start states (.npz, from '
                    'agents/tools/start_states.py) that episodes start from with --start_probability.')
flags.DEFINE_float('start_probability', 0.5, 'With --start_states: the share of episodes that '
                   'start from the pool.', lower_bound=0.0, upper_bound=1.0)
flags.DEFINE_float('fall_cost', 0.0, 'Walk and joystick tasks: the reward of the step that '
                   'falls is -fall_cost (training only; evaluation uses the plain task).')
flags.DEFINE_string('curriculum', None, 'Joystick: a command curriculum of '
                    'locogen_ant.CURRICULA (e.g. warm_start), moved on as the run\'s steps pass '
                    'each stage; --agent=command uses warm_start by default.')
flags.DEFINE_float('push_speed', None, 'Joystick: the size (m/s) of random horizontal kicks to '
                   'the torso (default none; a curriculum stage may set them).', lower_bound=0.0)
flags.DEFINE_float('push_interval', None, 'Joystick: mean seconds between kicks.')
flags.DEFINE_float('still_margin', None, 'Joystick: the horizontal speed (m/s) at which a stand '
                   'command\'s track term has fallen to 0.1 (default 0.3).')
flags.DEFINE_float('roughness', None, 'Walk, joystick and goto tasks: rough ground, this many '
                   'metres from its lowest to its highest point (locogen_suite/terrain.py; the '
                   'rough tasks default to locogen_ant.ROUGHNESS["hard"]).', lower_bound=0)
flags.DEFINE_float('min_roughness', None, 'With --roughness: each episode\'s roughness is drawn '
                   'uniformly from this to --roughness (m).', lower_bound=0)
flags.DEFINE_bool('height_scan', None, 'Walk, joystick and goto tasks: observe the ground\'s '
                  'height around the torso (locogen_suite/terrain.py); a network warm-started '
                  'from a file without it is widened, with zero weights on the scan.')
flags.DEFINE_float('drift_margin', None, 'Walk tasks: the sideways speed (m/s) at which the '
                   'reward\'s straight term has fallen to 0.1; default the task\'s 1 (training '
                   'only; evaluation uses the plain task).')
flags.DEFINE_integer('eval_episodes', _DEFAULTS.eval_episodes,
                     'Deterministic evaluation episodes at the end (0 to skip).', lower_bound=0)


@flags.validator('learner', message='--learner takes name=value pairs, e.g. num_epochs=10.')
def _check_learner(value):
  return all(item.count('=') == 1 and item.split('=')[0] for item in value)


@flags.validator('network', message='--network must be positive integers, e.g. 64,64.')
def _check_network(value):
  return value is None or (len(value) > 0 and all(v.isdigit() and int(v) > 0 for v in value))


FLAGS = flags.FLAGS
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_LATE_SECONDS = 5.0  # How long a stop may wait for the loop before it is raised where it lands.
_stopping = {'signal': None}


def _raise_now(unused_signum, unused_frame):
  raise KeyboardInterrupt


def _stop(signum, unused_frame):
  """Ctrl-C, SIGTERM and SIGHUP: stop at the training loop's next step, which saves the run.

  A KeyboardInterrupt raised wherever the signal lands can be lost (Python drops exceptions
  raised in finalizers), so the loop raises it between steps. Outside the loop (loading, the
  evaluation) it is raised after _LATE_SECONDS; a second signal raises it at once.
  """
  if _stopping['signal'] is not None:
    raise KeyboardInterrupt
  _stopping['signal'] = signum
  environment_loop.request_stop(on_stop=lambda: signal.setitimer(signal.ITIMER_REAL, 0))
  signal.signal(signal.SIGALRM, _raise_now)
  signal.setitimer(signal.ITIMER_REAL, _LATE_SECONDS)


# The task arguments run.py passes, and the tasks that take each.
_TASK_FLAGS = {'fall_cost': ('walk', 'joystick'), 'drift_margin': ('walk',),
               'roughness': ('walk', 'joystick', 'goto'),
               'min_roughness': ('walk', 'joystick', 'goto'),
               'height_scan': ('walk', 'joystick', 'goto'),
               'curriculum': ('joystick',), 'push_speed': ('joystick',),
               'push_interval': ('joystick',), 'still_margin': ('joystick',)}


def _task_kwargs():
  """The task arguments the flags ask for: on the walk tasks a start-state pool, a fall cost,
  a drift margin; on the joystick a fall cost, a curriculum and pushes; rough ground on all."""
  kwargs = {}
  for name, tasks in _TASK_FLAGS.items():
    if FLAGS[name].present:
      if not FLAGS.task.startswith(tasks):
        sys.exit(f'error: --{name} is for the {" and ".join(tasks)} tasks, not {FLAGS.task}.')
      kwargs[name] = FLAGS[name].value
  if not FLAGS.start_states:
    if FLAGS['start_probability'].present:
      sys.exit('error: --start_probability needs --start_states.')
    return kwargs
  if not FLAGS.task.startswith('walk'):
    sys.exit(f'error: --start_states is for the walk tasks, not {FLAGS.task}.')
  return dict(kwargs, start_states=os.path.abspath(FLAGS.start_states),
              start_probability=FLAGS.start_probability)


def _no_space(error, workdir):
  """The one line for a run that a full disk stopped: what failed, and what is kept."""
  if isinstance(error, files.NoSpaceError):
    what = str(error)
  else:  # A write that is not agents.files' (a log's row): name what is known.
    free = files.free_bytes(workdir)
    what = (f'{error.strerror}: writing {error.filename or "in " + workdir}'
            + ('.' if free is None else f', with {free:,} bytes left there.'))
  checkpoint = os.path.join(workdir, run_directory.CHECKPOINT)
  if not os.path.exists(checkpoint):
    return f'{what} No checkpoint was saved yet: free some space, then start the run again.'
  try:  # Written atomically, so a failed save leaves the last one; loading it checks its hash.
    steps = f' (step {checkpointing.load(checkpoint)["counter"]["steps"]})'
  except (checkpointing.CheckpointError, KeyError, TypeError):
    steps = ''
  return (f'{what} The last checkpoint, {checkpoint}{steps}, is intact: free some space, then '
          'add --resume to continue from it.')


def main(argv):
  if len(argv) > 1:
    sys.exit(f'error: unexpected arguments {argv[1:]}; flags are given as --name=value.')
  if FLAGS.actors == 'ray' and FLAGS['num_workers'].present:
    sys.exit('error: --num_workers is for --actors=local; Ray runs take --num_actors.')
  workdir = FLAGS.workdir or run_directory.default_path(FLAGS.task, FLAGS.agent, FLAGS.seed)
  config = experiments.TrainConfig(
      task=FLAGS.task, agent=FLAGS.agent, num_steps=FLAGS.num_steps, num_envs=FLAGS.num_envs,
      num_workers=FLAGS.num_workers, seed=FLAGS.seed, workdir=workdir, resume=FLAGS.resume,
      noise_obs=FLAGS.noise_obs, noise_hidden=FLAGS.noise_hidden,
      hidden=tuple(int(v) for v in FLAGS.network) if FLAGS.network else None,
      activation=FLAGS.activation, checkpoint_interval=FLAGS.checkpoint_interval,
      primitives=FLAGS.primitives, act_every=FLAGS.act_every,
      learner_overrides=dict(item.split('=') for item in FLAGS.learner), actors=FLAGS.actors,
      num_actors=FLAGS.num_actors, ray_address=FLAGS.ray_address or '',
      init_policy=FLAGS.init_policy or '', init_log_std=FLAGS.init_log_std,
      eval_episodes=FLAGS.eval_episodes, overlap=FLAGS.overlap, recipe=FLAGS.recipe,
      task_kwargs=_task_kwargs())
  for signum in _STOP_SIGNALS:
    signal.signal(signum, _stop)
  try:
    experiments.train(config)  # It prints the policy's path and the evaluation, and saves both.
  except (ValueError, checkpointing.CheckpointError) as e:
    sys.exit(f'error: {e}')
  except vector_env.WorkerError as e:
    sys.exit(f'error: {e} The checkpoint in {workdir} is saved; add --resume to continue.')
  except OSError as e:
    if e.errno not in files.NO_SPACE:
      raise
    sys.exit(f'error: {_no_space(e, workdir)}')
  except KeyboardInterrupt:
    signal.setitimer(signal.ITIMER_REAL, 0)
    signum = _stopping['signal'] or signal.SIGINT
    print(f'\ninterrupted ({signal.Signals(signum).name}): the checkpoint in {workdir} is saved; '
          'add --resume to continue.', file=sys.stderr, flush=True)
    sys.exit(128 + signum)


if __name__ == '__main__':
  app.run(main)

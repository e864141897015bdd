"""The Locogen Ant's model: the robot (xml/ant.xml) put into the arena (xml/locogen_arena.xml),
and the compiled model that every environment of a process copies."""

import functools
import importlib.resources

from dm_control import mujoco
from dm_control.utils import xml_tools
from lxml import etree

# The models, in the resource package locogen_suite.models (the xml/ folder): the robot, the arena
# it is put into, and the folder of assets that both include.
_MODELS = 'locogen_suite.models'
_ROBOT_FILE = 'ant.xml'
_ARENA_FILE = 'locogen_arena.xml'
_ASSET_FOLDER = 'common'
_GENERATED_HEADER = b"""<!--
  locogen_ant: the model of the locogen_suite domain of that name, written out for loading by
  path. Do not edit: it is generated from ant.xml (the robot) and locogen_arena.xml (floor, light,
  cameras, goal) by locogen_suite.locogen_ant.get_model_and_assets(), which the tasks build their
  model with. Edit those, then rewrite this file with the command in
  tests/locogen_suite/test_model_files.py, which checks that it is up to date.
-->
"""


def _model_file(*path):
  return importlib.resources.files(_MODELS).joinpath(*path).read_bytes()


def get_model_and_assets(goal=True):
  """Returns the model XML string and the dict of assets.

  The model is assembled from the robot (xml/ant.xml) and the arena (xml/locogen_arena.xml): the
  robot's root body takes the place of the arena's `robot` body, with that body's position and
  cameras, and gains a free joint. The robot's defaults, actuators and sensors
  join the arena's, in the order the suite's model has always had, and its compiler settings
  (angles in radians) apply to both, so the result is the same model as before the robot had a
  file of its own. xml/locogen_ant.xml is this model written out.

  Args:
    goal: Whether to keep the goal marker. Walk tasks drop it, so that it neither shows nor costs.
  """
  parser = etree.XMLParser(remove_blank_text=True)
  arena = etree.XML(_model_file(_ARENA_FILE), parser)
  robot = etree.XML(_model_file(_ROBOT_FILE), parser)
  arena.set('model', 'locogen_ant')
  worldbody = arena.find('worldbody')
  included = {element.get('file') for element in arena.iterfind('include')}
  for section in list(robot):  # A copy: the loop moves elements out of `robot`.
    if not isinstance(section.tag, str):  # A comment.
      continue
    if section.tag == 'include':
      if section.get('file') not in included:
        worldbody.addprevious(section)
    elif section.tag == 'compiler':  # How the robot's numbers read: first, before any use.
      arena.insert(0, section)
    elif section.tag == 'default':
      worldbody.addprevious(section)
    elif section.tag == 'worldbody':
      (root_body,) = section.iterfind('body')
      # The arena places the robot; the robot names its root body (and may give it a class).
      mount = xml_tools.find_element(arena, 'body', 'robot')
      placement = {key: value for key, value in mount.attrib.items() if key != 'name'}
      mount.attrib.clear()
      mount.attrib.update(root_body.attrib)
      mount.attrib.update(placement)
      # The suite lets the whole robot move (qpos[:7], qvel[:6]), as an arena that attaches a
      # dm_control walker gives it a free joint.
      mount.insert(0, etree.Element('freejoint', name='root'))
      mount.extend(list(root_body))
    else:
      arena.append(section)
  if not goal:
    goal_body = xml_tools.find_element(arena, 'body', 'goal')
    goal_body.getparent().remove(goal_body)
  return _GENERATED_HEADER + etree.tostring(arena, pretty_print=True), model_assets()


def model_assets():
  """Returns the assets the models include (`./common/*.xml`), keyed as the includes name them."""
  common = importlib.resources.files(_MODELS).joinpath(_ASSET_FOLDER)
  return {f'./{_ASSET_FOLDER}/{entry.name}': entry.read_bytes()
          for entry in sorted(common.iterdir(), key=lambda entry: entry.name)
          if entry.name.endswith('.xml')}


@functools.lru_cache(maxsize=4)
def compiled(xml, assets):
  """The model of `xml` with `assets` ((name, bytes) pairs); keyed by their contents."""
  return mujoco.wrapper.MjModel.from_xml_string(xml, dict(assets))

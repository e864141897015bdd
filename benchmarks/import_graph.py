r"""Draws agents/ and locogen_suite/ as a house of rooms, with their imports as arrows.

  python benchmarks/import_graph.py [--out=docs/agents_house.png]

Every .py file under agents/ and locogen_suite/ (tests/ left out) is parsed with `ast`, never
imported, and its imports of the project's own modules are read: `import agents.x`,
`from agents.x import y` (y counts when it is a module or subpackage), relative imports, and
`importlib.import_module('literal')`, which is drawn dashed. Each subfolder of agents/ is a room,
each top-level module of agents/ a room of its own, and locogen_suite/ one room. Rooms are layered
by longest path, so that each stands above every room it imports; an arrow that still has to run
upward closes a cycle, and is drawn in red. It prints the rooms, arrows, upward arrows and circles
(strongly connected components of more than one module, or room).
"""

import ast
import os
import tempfile

from absl import app
from absl import flags

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

flags.DEFINE_string('out', 'docs/agents_house.png', 'The PNG to write.')
FLAGS = flags.FLAGS

PACKAGES = ('agents', 'locogen_suite')


def _modules(base, packages):
  """{dotted name: (path, is_package)} of every .py file under `packages`, tests/ left out."""
  found = {}
  for package in packages:
    for folder, subfolders, names in os.walk(os.path.join(base, package)):
      subfolders[:] = sorted(s for s in subfolders if s not in ('tests', '__pycache__'))
      parts = os.path.relpath(folder, base).split(os.sep)
      for name in sorted(n for n in names if n.endswith('.py')):
        module = parts if name == '__init__.py' else parts + [name[:-3]]
        found['.'.join(module)] = (os.path.join(folder, name), name == '__init__.py')
  return found


def _imports(path, name, is_package, known):
  """[(imported module, dynamic)] for the project's modules that `path` imports."""
  with open(path) as f:
    tree = ast.parse(f.read(), path)
  package = name if is_package else name.rpartition('.')[0]
  found = []

  def add(target, dynamic=False):
    # `import agents.x.y` or a `from` of something that is not a module: the deepest known module.
    while target and target not in known:
      target = target.rpartition('.')[0]
    if target and target != name:
      found.append((target, dynamic))

  for node in ast.walk(tree):
    if isinstance(node, ast.Import):
      for alias in node.names:
        add(alias.name)
    elif isinstance(node, ast.ImportFrom):
      source = node.module or ''
      if node.level:
        anchor = package.split('.')[:len(package.split('.')) - node.level + 1]
        source = '.'.join(anchor + ([source] if source else []))
      for alias in node.names:
        add(f'{source}.{alias.name}' if f'{source}.{alias.name}' in known else source)
    elif (isinstance(node, ast.Call) and node.args
          and getattr(node.func, 'attr', getattr(node.func, 'id', None)) == 'import_module'
          and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
      add(node.args[0].value, dynamic=True)
  return found


def room_of(module):
  """agents' subfolders and top-level modules are rooms; any other package is one room."""
  parts = module.split('.')
  if parts[0] != 'agents':
    return parts[0]
  return '/'.join(parts[:2]) if len(parts) > 1 else 'agents/__init__'


def build_graph(base, packages=PACKAGES):
  """The module imports {(importer, imported): dynamic}, the rooms and the room arrows, alike."""
  known = _modules(base, packages)
  edges = {}
  for name, (path, is_package) in known.items():
    for target, dynamic in _imports(path, name, is_package, known):
      # An arrow is dashed only when every import behind it is an import_module call.
      edges[name, target] = edges.get((name, target), True) and dynamic
  rooms = sorted({room_of(m) for m in known})
  arrows = {}
  for (a, b), dynamic in edges.items():
    if room_of(a) != room_of(b):
      key = room_of(a), room_of(b)
      arrows[key] = arrows.get(key, True) and dynamic
  return {'modules': sorted(known), 'packages': {m for m, (_, p) in known.items() if p},
          'edges': edges, 'rooms': rooms, 'arrows': arrows}


def circles(nodes, edges):
  """Strongly connected components of more than one node, each a sorted list."""
  after = {n: {b for a, b in edges if a == n} for n in nodes}

  def reach(n):
    seen, todo = set(), [n]
    while todo:
      for m in after[todo.pop()] - seen:
        seen.add(m)
        todo.append(m)
    return seen

  reached = {n: reach(n) for n in nodes}
  found = {frozenset([n] + [m for m in reached[n] if n in reached[m]]) for n in nodes}
  return sorted(sorted(c) for c in found if len(c) > 1)


def layers(rooms, arrows):
  """({room: floor}, upward arrows): floor 0 imports nothing; a depth-first search's back edges
  are left out of the layering, and they are exactly the arrows that must then run upward."""
  after = {r: sorted(b for a, b in arrows if a == r) for r in rooms}
  floor, open_, upward = {}, set(), set()

  def visit(r):
    open_.add(r)
    floor[r] = 0
    for s in after[r]:
      if s in open_:
        upward.add((r, s))
      else:
        if s not in floor:
          visit(s)
        floor[r] = max(floor[r], floor[s] + 1)
    open_.discard(r)

  for r in rooms:
    if r not in floor:
      visit(r)
  return floor, upward


def _label(room, graph):
  if room == 'agents/__init__':
    return 'agents/__init__.py'
  if room.replace('/', '.') in graph['packages']:
    return f'{room.split("/")[-1]}/ ({sum(room_of(m) == room for m in graph["modules"])})'
  return room.split('/')[-1] + '.py'


def _draw(graph, floor, upward, path):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use('Agg')
  from matplotlib import patches  # pylint: disable=g-import-not-at-top
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  top = max(floor.values())
  rows = [[r for r in graph['rooms'] if floor[r] == f] for f in range(top + 1)]
  # Top down, each floor is ordered by where its importers stand: fewer crossings.
  where = {}
  for f in range(top, -1, -1):
    users = {r: [where[a] for a, b in graph['arrows'] if b == r and a in where] for r in rows[f]}
    rows[f].sort(key=lambda r: sum(users[r]) / len(users[r]) if users[r] else 0.5)
    where.update({r: (i + 0.5) / len(rows[f]) for i, r in enumerate(rows[f])})
  width = max(len(row) for row in rows)
  box_w, box_h = 0.55, 0.3
  centre = {r: ((i + 0.5) * width / len(row), float(f))
            for f, row in enumerate(rows) for i, r in enumerate(row)}
  # Each arrow gets its own point on a box's edge, in the order of the rooms at its other end,
  # so that arrows do not all meet in the middle of an edge.
  ends = {}
  for a, b in graph['arrows']:
    up = (a, b) in upward
    ends.setdefault((a, 'top' if up else 'bottom'), []).append((centre[b][0], b))
    ends.setdefault((b, 'bottom' if up else 'top'), []).append((centre[a][0], a))

  def port(room, side, other):
    order = sorted(ends[room, side])
    i = order.index((centre[other][0], other))
    x, y = centre[room]
    return (x + box_w * 0.9 * ((i + 0.5) / len(order) - 0.5),
            y + (box_h if side == 'top' else -box_h) / 2)

  colours = plt.get_cmap('tab20')
  fig, ax = plt.subplots(figsize=(14.5, 1.15 * (top + 1) + 0.8))
  for (a, b), dynamic in sorted(graph['arrows'].items()):
    up = (a, b) in upward
    ax.add_patch(patches.FancyArrowPatch(
        port(a, 'top' if up else 'bottom', b), port(b, 'bottom' if up else 'top', a),
        arrowstyle='-|>', mutation_scale=10, lw=1.6 if up else 0.9,
        # One colour per importer, so that a reader can follow a room's arrows.
        color='red' if up else colours(graph['rooms'].index(a) % 20), alpha=1 if up else 0.75,
        ls='--' if dynamic else '-', connectionstyle='arc3,rad=0.06', zorder=1))
  for r, (x, y) in centre.items():
    colour = '#dbe8f5' if r.startswith('agents/') else '#e3f2d9'
    ax.add_patch(patches.FancyBboxPatch((x - box_w / 2, y - box_h / 2), box_w, box_h,
                                        boxstyle='round,pad=0.02', fc=colour, ec='0.3', zorder=2))
    ax.text(x, y, _label(r, graph), ha='center', va='center', fontsize=9, zorder=3)
  ax.set(xlim=(-0.1, width + 0.1), ylim=(-0.5, top + 0.5))
  ax.axis('off')
  ax.set_title(f'agents/ and locogen_suite/ as rooms: each stands above what it imports '
               f'(dashed: import_module; red: upward, {len(upward)})', fontsize=11)
  fig.tight_layout()
  with tempfile.NamedTemporaryFile(suffix='.png', dir=os.path.dirname(path) or '.',
                                   delete=False) as f:
    fig.savefig(f.name, dpi=110)
  os.chmod(f.name, 0o644)  # NamedTemporaryFile makes it 0o600.
  os.replace(f.name, path)
  plt.close(fig)


def main(argv):
  del argv
  graph = build_graph(_ROOT)
  floor, upward = layers(graph['rooms'], graph['arrows'])
  module_circles = circles(graph['modules'], graph['edges'])
  room_circles = circles(graph['rooms'], graph['arrows'])
  print(f'{len(graph["modules"])} modules, {len(graph["edges"])} imports')
  print(f'rooms {len(graph["rooms"])}  arrows {len(graph["arrows"])} '
        f'(dashed {sum(graph["arrows"].values())})  upward {len(upward)}  '
        f'circles: modules {len(module_circles)}, rooms {len(room_circles)}')
  for a, b in sorted(upward):
    print(f'  upward: {a} -> {b}')
  for circle in module_circles + room_circles:
    print(f'  circle: {" ".join(circle)}')
  _draw(graph, floor, upward, FLAGS.out)
  print(f'wrote {FLAGS.out}')


if __name__ == '__main__':
  app.run(main)

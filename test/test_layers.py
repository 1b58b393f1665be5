"""Imports flow one way: leaf modules -> fractional -> models -> robust -> control -> simulation /
bag / papers -> experiments (campaign, robustness) -> mavlink -> nodes -> the command line.

Checked on the source, every import statement, also those inside functions: a function-level
import changes when a module loads, not what it depends on, so for the layers and for circles
between units it counts like a module-level one. Between the modules of one unit only the imports
that run at load time make a circle (a function-level import is how one side defers). The
command line (the cli package: cli/__init__.py and a module per area) sits on top:
they may import any layer, and no other module imports them. A unit is a subpackage or a
top-level module of fo_control_ros; every unit needs a rule here, so a new one is placed on
purpose."""
import ast
import functools
import os
import re
import sys

import pytest

PKG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'fo_control_ros')

# Top-level modules with no fo_control_ros import of their own (paramfile: validation only): every
# layer may use them.
LEAF = {'__init__.py', 'paths.py', 'topics.py', 'result.py', 'validation.py', 'guards.py',
        'paramfile.py'}
NUMERICS = {'fractional', 'models', 'robust', 'control'}
# unit -> the units it may import (besides itself)
ALLOWED = {
    '__init__.py': set(), 'paths.py': set(), 'topics.py': set(), 'result.py': set(),
    'validation.py': set(), 'guards.py': set(), 'paramfile.py': {'validation.py'},
    'fractional': LEAF,
    'models': LEAF | {'fractional'},
    'robust': LEAF | {'fractional', 'models'},
    'control': LEAF | {'fractional', 'models', 'robust'},
    'simulation': LEAF | NUMERICS,
    'bag': LEAF | NUMERICS,
    'papers': LEAF | NUMERICS,
    # the experiment engine may be split across both; the circle test keeps them one way
    'campaign': LEAF | NUMERICS | {'simulation', 'robustness'},
    'robustness': LEAF | NUMERICS | {'simulation', 'campaign'},
    'mavlink': LEAF | NUMERICS | {'simulation', 'bag'},
    'nodes': LEAF | NUMERICS | {'simulation', 'bag', 'mavlink'},
    'paramref.py': LEAF | NUMERICS,   # the parameter reference, generated from the ParamSpecs
    'cli': None,   # the command line: any unit
}
# (importing unit, imported unit) -> why it is tolerated for now (one line each)
KNOWN_EDGES = {}
# command modules held to their area's rule as well (they must not reach above it)
STRICT_COMMANDS = {os.path.join('cli', 'bag.py'): {'nodes', 'mavlink'}}
# ROS Python packages: only nodes/ imports them (numerics, models and controllers are ROS-free)
ROS_ONLY = re.compile(r'(rclpy|launch|launch_ros|rosidl_\w+|\w+_msgs|\w+_interfaces)(\.|$)')


def _files():
    for root, _, files in os.walk(PKG):
        for f in files:
            if f.endswith('.py'):
                yield os.path.relpath(os.path.join(root, f), PKG)


def _is_cli(rel):
    return _unit(rel) == 'cli'


def _unit(rel):
    return rel.split(os.sep)[0]


def _statements(tree, top_only):
    """The import statements of a module; top_only: those that run when it loads (not the ones
    inside functions)."""
    todo = list(ast.iter_child_nodes(tree))
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        if top_only and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        todo.extend(ast.iter_child_nodes(node))


@functools.lru_cache(maxsize=None)
def _modules(rel, top_only=False):
    """Every module an import statement of file `rel` names (relative imports resolved;
    `from pkg import sub` names pkg.sub when that is a module, else pkg)."""
    return tuple(_names(rel, top_only))


def _names(rel, top_only):
    path = os.path.join(PKG, rel)
    here = ['fo_control_ros'] + rel[:-3].split(os.sep)
    if here[-1] == '__init__':
        here.append('')            # a package's __init__ is level 1 inside the package itself
    for node in _statements(ast.parse(open(path).read(), path), top_only):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        else:
            base = here[:-node.level] if node.level else []
            module = '.'.join(base + ([node.module] if node.module else []))
            for a in node.names:
                sub = f'{module}.{a.name}'
                yield sub if _target(sub) else module


def _target(module):
    """The fo_control_ros file a dotted module name resolves to (None outside the package)."""
    parts = module.split('.')
    if parts[0] != 'fo_control_ros':
        return None
    rel = os.path.join(*parts[1:]) if len(parts) > 1 else ''
    for cand in (rel + '.py', os.path.join(rel, '__init__.py')):
        if os.path.isfile(os.path.join(PKG, cand)):
            return cand
    return None


def _deps(rel, top_only=False):
    """The package files file `rel` imports."""
    return {t for t in map(_target, _modules(rel, top_only)) if t and t != rel}


def test_every_unit_has_a_rule():
    units = {_unit(rel) for rel in _files()}
    assert not units - set(ALLOWED), f'no layer rule in ALLOWED for {sorted(units - set(ALLOWED))}'


@pytest.mark.parametrize('rel', sorted(_files()))
def test_imports_flow_one_way(rel):
    unit = _unit(rel)
    deps = {_unit(t) for t in _deps(rel)} - {unit}
    if rel in STRICT_COMMANDS:
        bad = deps & STRICT_COMMANDS[rel]
    elif _is_cli(rel):
        return
    elif unit not in ALLOWED:
        pytest.fail(f'{rel}: no layer rule in ALLOWED for {unit}')
    else:
        bad = {d for d in deps - ALLOWED[unit] if (unit, d) not in KNOWN_EDGES}
    assert not bad, f'{rel} imports {sorted(bad)}'


@pytest.mark.parametrize('rel', sorted(r for r in _files() if not _is_cli(r)))
def test_no_module_imports_the_command_line(rel):
    bad = sorted(t for t in _deps(rel) if _is_cli(t))
    assert not bad, f'{rel} imports the command-line modules {bad}'


@pytest.mark.parametrize('rel', sorted(_files()))
def test_ros_packages_only_in_nodes(rel):
    if _unit(rel) == 'nodes':
        return
    bad = sorted({m for m in _modules(rel) if ROS_ONLY.match(m)})
    assert not bad, f'{rel} imports {bad}: ROS stays in fo_control_ros/nodes/'


def _circles(edges):
    """The strongly connected components with more than one node (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    nodes = sorted({a for a, _ in edges} | {b for _, b in edges})
    succ = {n: sorted(b for a, b in edges if a == n) for n in nodes}

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in succ[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for n in nodes:
        if n not in index:
            visit(n)
    return out


def test_circle_finder():
    assert _circles({('a', 'b'), ('b', 'c'), ('c', 'a'), ('c', 'd')}) == [['a', 'b', 'c']]
    assert _circles({('a', 'b'), ('b', 'c')}) == []


def _file_edges(top_only=False):
    return {(rel, t) for rel in _files() if not _is_cli(rel) for t in _deps(rel, top_only)}


def test_no_import_circle_between_units():
    # Every import counts here, also those inside functions. The command-line modules are left
    # out: they are the top layer, imported by cli/__init__.py only.
    edges = {(_unit(a), _unit(b)) for a, b in _file_edges()} - set(KNOWN_EDGES)
    edges = {(a, b) for a, b in edges if a != b}
    assert _circles(edges) == []


def test_no_import_circle_between_modules_at_load_time():
    # Inside a unit only the imports that run when a module loads count: a circle of those
    # breaks depending on which module is imported first. A function-level import between two
    # modules of one package is the way to defer one side.
    edges = {(a, b) for a, b in _file_edges(top_only=True)
             if (_unit(a), _unit(b)) not in KNOWN_EDGES}
    assert _circles(edges) == []


def _private(module, name=None):
    """The first private part ('_x', not '__x__') of a third-party import, else None."""
    parts = module.split('.') + ([name] if name else [])
    if parts[0] == 'fo_control_ros' or parts[0] in sys.stdlib_module_names:
        return None
    return next((p for p in parts if p.startswith('_') and not p.startswith('__')), None)


def test_private_module_detection():
    assert _private('mcap_ros2._dynamic') == '_dynamic'
    assert _private('mcap_ros2', '_dynamic') == '_dynamic'
    assert _private('rosbags.typesys', 'get_typestore') is None
    assert _private('fo_control_ros.bag', '_header') is None


@pytest.mark.parametrize('rel', sorted(_files()))
def test_no_private_module_of_a_library_is_imported(rel):
    # A library's private modules change without notice (CDR goes through rosbags' public API).
    path = os.path.join(PKG, rel)
    source = open(path).read()
    bad = []
    for node in ast.walk(ast.parse(source, path)):
        if isinstance(node, ast.Import):
            bad += [a.name for a in node.names if _private(a.name)]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            bad += [f'{node.module}.{a.name}' for a in node.names if _private(node.module, a.name)]
    bad += [m for m in re.findall(r'import_module\(\s*[\'"]([\w.]+)', source) if _private(m)]
    assert not bad, f'{rel} imports private modules {bad}'

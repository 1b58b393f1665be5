"""Imports flow one way: ROS-free numerics -> simulation / bag -> mavlink -> nodes -> commands.

Checked on the source (every import statement, also those inside functions). The command-line
modules (cli.py, */commands.py) sit on top and may import any layer, except where noted."""
import ast
import os
import re
import sys

import pytest

PKG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'fo_control_ros')

# package -> packages it must never import
FORBIDDEN = {
    'fractional': {'models', 'control', 'simulation', 'bag', 'mavlink', 'nodes'},
    'models': {'control', 'simulation', 'bag', 'mavlink', 'nodes'},
    'control': {'simulation', 'bag', 'mavlink', 'nodes'},
    'simulation': {'bag', 'mavlink', 'nodes'},
    'bag': {'simulation', 'mavlink', 'nodes'},
    'mavlink': {'nodes'},
    'topics.py': {'simulation', 'bag', 'mavlink', 'nodes', 'control', 'models'},
    'result.py': {'simulation', 'bag', 'mavlink', 'nodes', 'control', 'models'},
}
# command modules held to their package's rule as well (they must not reach above it)
STRICT_COMMANDS = {os.path.join('bag', 'commands.py'): {'nodes', 'mavlink'}}


def _imports(path):
    tree = ast.parse(open(path).read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module


def _sub(module):
    parts = module.split('.')
    return parts[1] if parts[0] == 'fo_control_ros' and len(parts) > 1 else None


def _files():
    for root, _, files in os.walk(PKG):
        for f in files:
            if f.endswith('.py'):
                yield os.path.relpath(os.path.join(root, f), PKG)


@pytest.mark.parametrize('rel', sorted(_files()))
def test_imports_flow_one_way(rel):
    top = rel.split(os.sep)[0]
    if rel in STRICT_COMMANDS:
        banned = STRICT_COMMANDS[rel]
    elif os.path.basename(rel) == 'commands.py' or rel == 'cli.py':
        return
    else:
        banned = FORBIDDEN.get(top, set())
    bad = sorted({m for m in _imports(os.path.join(PKG, rel)) if _sub(m) in banned})
    assert not bad, f'{rel} imports {bad}'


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

"""Imports flow one way: ROS-free numerics -> simulation / bag -> mavlink -> nodes -> commands.

Checked on the source (every import statement, also those inside functions). The command-line
modules (cli.py, */commands.py) sit on top and may import any layer, except where noted."""
import ast
import os

import pytest

PKG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'fo_control_ros')

# package -> packages it must never import
FORBIDDEN = {
    'fractional': {'models', 'control', 'simulation', 'bag', 'mavlink', 'nodes'},
    # models.deadzone's host wrapper returns a control.ControlOutput (control uses models too)
    'models': {'simulation', 'bag', 'mavlink', 'nodes'},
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

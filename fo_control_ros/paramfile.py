"""Checks of ROS parameter files before any node uses them (ROS-free).

rcl parses `--params-file` files itself; a YAML syntax error there becomes a raw traceback per
node, and a mistyped key (gamma_p_ee) under a node's name is silently ignored. These checks run
first: once for every file under `fo-control up`/`demo` before any node starts, and in each node's
main before rclpy.init (syntax) and after its parameters are declared (unknown keys).
"""
import os
from typing import Dict, Iterable, List, Sequence

import yaml

from fo_control_ros.validation import unknown_text


class ParamFileError(ValueError):
    """A parameter file that cannot be used; the message is one line naming file, line and problem.
    """


def load(path: str) -> dict:
    """The parsed file (a mapping), or ParamFileError: missing, empty, YAML syntax, not a mapping.
    """
    if not os.path.isfile(path):
        raise ParamFileError(f'{path}: no such parameter file')
    with open(path) as f:
        text = f.read()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        where = f':{mark.line + 1}:{mark.column + 1}' if mark is not None else ''
        raise ParamFileError(f'{path}{where}: YAML syntax error: {problem}') from None
    if data is None:
        raise ParamFileError(f'{path}: parameter file is empty')
    if not isinstance(data, dict):
        raise ParamFileError(
            f'{path}: top level must be a mapping of node names, got {type(data).__name__}')
    for node, section in data.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ParamFileError(f"{path}: node {node!r} must hold a 'ros__parameters' mapping")
    return data


def flatten(d: dict, prefix: str = '') -> Dict[str, object]:
    """Nested parameter mappings as ROS names: {'a': {'b': 1}} -> {'a.b': 1}."""
    out = {}
    for k, v in d.items():
        name = f'{prefix}{k}'
        if isinstance(v, dict):
            out.update(flatten(v, name + '.'))
        else:
            out[name] = v
    return out


def node_keys(data: dict, node_name: str, namespace: str = '/') -> Dict[str, object]:
    """The parameters a file gives under this node's own name (not under wildcards such as /**)."""
    fq = (namespace.rstrip('/') + '/' + node_name) if namespace else '/' + node_name
    names = {node_name, '/' + node_name, fq, fq.lstrip('/')}
    out = {}
    for key, section in data.items():
        if str(key) in names:
            out.update(flatten(section['ros__parameters']))
    return out


def files_from_args(args: Sequence[str]) -> List[str]:
    """The --params-file paths of a ROS command line."""
    args = list(args or [])
    return [args[i + 1] for i, a in enumerate(args[:-1]) if a == '--params-file']


def unknown_keys(path: str, node_name: str, known: Iterable[str],
                 namespace: str = '/') -> List[str]:
    """One message per key under the node's name that it does not declare, naming the nearest."""
    known = sorted(set(known))
    keys = node_keys(load(path), node_name, namespace)
    return [f'{path}: {node_name}: {unknown_text(k, known)}' for k in keys if k not in known]


def check_files(paths: Iterable[str],
                known_by_node: Dict[str, Iterable[str]] | None = None) -> None:
    """Load every file once (syntax, empty, layout) and, for the nodes in known_by_node, refuse
    keys they do not declare. ParamFileError with every problem, one per line."""
    problems = []
    for path in dict.fromkeys(paths):
        try:
            load(path)
        except ParamFileError as exc:
            problems.append(str(exc))
            continue
        for node, known in (known_by_node or {}).items():
            problems += unknown_keys(path, node, known)
    if problems:
        raise ParamFileError('\n'.join(problems))

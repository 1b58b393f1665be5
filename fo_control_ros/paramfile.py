"""Checks of ROS parameter files before any node uses them (ROS-free).

rcl parses `--params-file` files itself; a YAML syntax error there becomes a raw traceback per
node, and a mistyped key (gamma_p_ee) under a node's name is silently ignored. These checks run
first: once for every file under `fo-control up`/`demo` before any node starts, and in each node's
main before rclpy.init (syntax) and after its parameters are declared (unknown keys, wrong types).

Which sections of a file apply to a node follows rcl's rules: a section key is a fully qualified
node name (a key without a leading '/' is taken as '/key': the root namespace only), where `*`
stands for one name token and `**` for any number of tokens (none included). So `/**` applies to
every node, `/**/controller` to a node named controller in any namespace, `/uav1/controller` to
that one, `controller` to /controller only. Later sections (and later files) win.
"""
import difflib
import os
import re
from typing import Dict, Iterable, List, Sequence

import yaml

from fo_control_ros import validation
from fo_control_ros.validation import unknown_text

# The nodes of this package: a section key whose node part is close to one of them but is not a
# node name of the package is a misspelt key (`controler:`), not some other package's node.
PACKAGE_NODES = ('attitude_plant', 'reference_model', 'controller', 'recorder', 'mavlink_bridge',
                 'replay', 'monitor')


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


def fully_qualified(node_name: str, namespace: str = '/') -> str:
    """'/uav1/controller' from ('controller', '/uav1'); '/controller' in the root namespace."""
    ns = '/' + (namespace or '/').strip('/')
    name = node_name.strip('/')
    return f'{ns}/{name}' if ns != '/' else f'/{name}'


def _pattern(key: str) -> 're.Pattern':
    out = ''
    for t in str(key).lstrip('/').split('/'):
        if t == '**':
            out += '(?:/[^/]+)*'
        else:
            out += '/' + re.escape(t).replace(r'\*', '[^/]*')
    return re.compile(out)


def key_matches(key: str, node_name: str, namespace: str = '/') -> bool:
    """Whether a section key of a parameter file applies to the node (rcl's rules, above)."""
    return _pattern(key).fullmatch(fully_qualified(node_name, namespace)) is not None


def key_node(key: str) -> str:
    """The node part of a section key ('/**/controller' -> 'controller', '/**' -> '**')."""
    return str(key).rstrip('/').rsplit('/', 1)[-1]


def names_node(key: str) -> bool:
    """A section meant for one node by name (`controller`, `/**/controller`, `/uav1/controller`),
    not a shared wildcard one (`/**`, `/uav1/*`)."""
    return '*' not in key_node(key)


def node_keys(data: dict, node_name: str, namespace: str = '/',
              shared: bool = False) -> Dict[str, object]:
    """The parameters a file gives this node: the sections naming it (with `shared`, the wildcard
    sections such as /** too), later sections winning."""
    out = {}
    for key, section in data.items():
        if key_matches(key, node_name, namespace) and (shared or names_node(key)):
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


def wrong_values(path: str, node_name: str, specs: Iterable, namespace: str = '/') -> List[str]:
    """One message per value the file gives the node (its own or a shared section) that its
    declared parameter refuses: wrong type or out of range, naming file, node, key and what is
    accepted. rcl would otherwise drop or coerce it and the node run on its default."""
    specs = {s.name: s for s in specs}
    out = []
    for key, value in node_keys(load(path), node_name, namespace, shared=True).items():
        spec = specs.get(key)
        if spec is None:
            continue
        reason = validation.check(spec, value)
        if reason is not None:
            out.append(f'{path}: {fully_qualified(node_name, namespace)}: {reason} '
                       f'(given as {type(value).__name__})')
    return out


def misspelt_nodes(path: str, nodes: Iterable[str] = PACKAGE_NODES) -> List[str]:
    """One message per section whose node part is not a node of the package but close to one
    (`controler:`): its parameters would reach no node."""
    nodes = list(nodes)
    out = []
    for key in load(path):
        name = key_node(key)
        if not names_node(key) or name in nodes:
            continue
        close = difflib.get_close_matches(name, nodes, n=1, cutoff=0.8)
        if close:
            fixed = str(key)[:len(str(key).rstrip('/')) - len(name)] + close[0]
            out.append(f'{path}: section {key!r} names no node of fo_control_ros '
                       f'(did you mean {fixed!r}?)')
    return out


def other_namespace(path: str, node_name: str, namespace: str = '/') -> List[str]:
    """Sections naming this node that do not apply in its namespace (`controller:` is the root
    namespace's /controller only): one note each, for a warning."""
    out = []
    for key in load(path):
        if names_node(key) and key_node(key) == node_name \
                and not key_matches(key, node_name, namespace):
            out.append(f"{path}: section {key!r} does not apply to "
                       f"{fully_qualified(node_name, namespace)} (a key without '/' is the root "
                       f"namespace's); '/**/{node_name}' applies in every namespace")
    return out


def check_files(paths: Iterable[str],
                known_by_node: Dict[str, Iterable[str]] | None = None,
                specs_by_node: Dict[str, Iterable] | None = None,
                namespace: str = '/') -> None:
    """Load every file once (syntax, empty, layout), refuse sections naming a misspelt node and,
    for the nodes in known_by_node / specs_by_node, keys they do not declare and values of the
    wrong type. ParamFileError with every problem, one per line."""
    problems = []
    for path in dict.fromkeys(paths):
        try:
            load(path)
        except ParamFileError as exc:
            problems.append(str(exc))
            continue
        problems += misspelt_nodes(path)
        for node, known in (known_by_node or {}).items():
            problems += unknown_keys(path, node, known, namespace)
        for node, specs in (specs_by_node or {}).items():
            problems += wrong_values(path, node, specs, namespace)
    if problems:
        raise ParamFileError('\n'.join(dict.fromkeys(problems)))

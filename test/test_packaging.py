"""The package installs like an ament_python package: share data, ament index, executables."""
import configparser
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODES = ['attitude_plant', 'reference_model', 'controller', 'recorder', 'replay', 'mavlink_bridge']


def test_package_xml_is_format3_ament_python_with_runtime_deps():
    root = ET.parse(os.path.join(ROOT, 'package.xml')).getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'fo_control_ros'
    assert root.find('export').findtext('build_type') == 'ament_python'
    deps = {e.text for e in root.findall('exec_depend')}
    for dep in ['rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'std_srvs']:
        assert dep in deps, dep


# import name -> rosdep key in package.xml (pip packages by rosdep's pip keys)
ROSDEP = {'rclpy': 'rclpy', 'rcl_interfaces': 'rcl_interfaces', 'builtin_interfaces': 'builtin_interfaces',
          'std_msgs': 'std_msgs', 'geometry_msgs': 'geometry_msgs', 'sensor_msgs': 'sensor_msgs',
          'diagnostic_msgs': 'diagnostic_msgs', 'rosgraph_msgs': 'rosgraph_msgs', 'std_srvs': 'std_srvs',
          'ament_index_python': 'ament_index_python', 'launch': 'launch', 'launch_ros': 'launch_ros',
          'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
          'matplotlib': 'python3-matplotlib', 'tqdm': 'python3-tqdm', 'zstandard': 'python3-zstandard',
          'lz4': 'python3-lz4', 'dask': 'python3-dask', 'distributed': 'python3-distributed',
          'pyarrow': 'python3-pyarrow', 'plotly': 'python3-plotly', 'optuna': 'python3-optuna',
          'pymavlink': 'python3-pymavlink-pip', 'mcap': 'python3-mcap-pip', 'rosbags': 'python3-rosbags-pip',
          'pymittagleffler': 'python3-pymittagleffler-pip', 'numba': 'python3-numba-pip'}
# pip names of the pip keys (setup.py install_requires must list them too)
PIP_NAME = {'python3-pymavlink-pip': 'pymavlink', 'python3-mcap-pip': 'mcap', 'python3-rosbags-pip': 'rosbags',
            'python3-pymittagleffler-pip': 'pymittagleffler', 'python3-numba-pip': 'numba'}


def _runtime_imports():
    """Top-level modules imported by the runtime code (fo_control_ros/, launch/), outside the
    standard library and the package itself."""
    import ast
    found = set()
    for base in ('fo_control_ros', 'launch'):
        for root, _, files in os.walk(os.path.join(ROOT, base)):
            for f in files:
                if f.endswith('.py'):
                    tree = ast.parse(open(os.path.join(root, f)).read())
                    for n in ast.walk(tree):
                        if isinstance(n, ast.Import):
                            found |= {a.name.split('.')[0] for a in n.names}
                        elif isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
                            found.add(n.module.split('.')[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != 'fo_control_ros'}


def test_package_xml_lists_every_runtime_import():
    """rosdep installs what package.xml names: every module the runtime imports has an
    <exec_depend> (the pip-only ones by their pip keys), so a colcon workspace can run the
    recorder, replay, MAVLink and fractional code."""
    deps = {e.text for e in ET.parse(os.path.join(ROOT, 'package.xml')).getroot().findall('exec_depend')}
    third = _runtime_imports()
    unknown = third - set(ROSDEP)
    assert not unknown, f'imports with no rosdep key here: {sorted(unknown)}'
    missing = {ROSDEP[m] for m in third} - deps
    assert not missing, f'package.xml lacks {sorted(missing)}'
    assert {'pymavlink', 'mcap', 'rosbags', 'pymittagleffler'} <= third
    setup = open(os.path.join(ROOT, 'setup.py')).read()
    runtime = setup.split('install_requires=')[1].split('extras_require')[0]
    for key in deps & set(PIP_NAME):
        assert f"'{PIP_NAME[key]}" in runtime, key   # pip installs the same


def test_setup_cfg_uses_underscore_script_dirs():
    cfg = configparser.ConfigParser()
    cfg.read(os.path.join(ROOT, 'setup.cfg'))
    assert cfg['develop']['script_dir'] == '$base/lib/fo_control_ros'
    assert cfg['install']['install_scripts'] == '$base/lib/fo_control_ros'


def test_regular_install_ships_share_data_and_ament_index(tmp_path):
    # Build the wheel a regular `pip install` would use (never install it: that would replace the
    # editable install of this venv), then lay its data out as a prefix and ask ament_index.
    subprocess.run([sys.executable, '-m', 'pip', 'wheel', '--quiet', '--no-deps', '--no-build-isolation',
                    '-w', str(tmp_path), ROOT], check=True, cwd=tmp_path)
    wheel = next(tmp_path.glob('fo_control_ros-*.whl'))
    prefix = tmp_path / 'prefix'
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        data = [n for n in names if '.data/data/' in n]
        for name in data:
            target = prefix / name.split('.data/data/', 1)[1]
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(zf.read(name))
        entry_points = zf.read(next(n for n in names if n.endswith('entry_points.txt'))).decode()
    share = prefix / 'share' / 'fo_control_ros'
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'fo_control_ros').is_file()
    assert (share / 'package.xml').is_file()
    for folder in ['config', 'launch', 'sim']:
        for dirpath, _, files in os.walk(os.path.join(ROOT, folder)):
            for name in files:
                if name.endswith('.pyc'):
                    continue
                rel = os.path.relpath(os.path.join(dirpath, name), ROOT)
                assert (share / rel).is_file(), f'{rel} not installed'
    # ament_index_python finds it from the prefix alone, as in a sourced workspace.
    probe = ('from ament_index_python.packages import get_package_share_directory as g;'
             'print(g("fo_control_ros"))')
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix))
    out = subprocess.run([sys.executable, '-c', probe], env=env, check=True, capture_output=True, text=True,
                         cwd=tmp_path).stdout.strip()
    assert out == str(share)
    for node in NODES:
        assert f'{node} = fo_control_ros.nodes.{node}:main' in entry_points, node
    assert 'fo-control = fo_control_ros.cli:main' in entry_points

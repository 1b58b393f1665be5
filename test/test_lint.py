"""ruff (configuration in ruff.toml) finds nothing in the package, the tests, benchmarks, launch."""
import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_ruff_finds_nothing():
    ruff = shutil.which('ruff', path=os.path.dirname(sys.executable)) or shutil.which('ruff')
    if ruff is None:
        pytest.fail('ruff is not installed: pip install -e ".[test]"')
    res = subprocess.run([ruff, 'check', '--no-cache', 'fo_control_ros', 'test', 'benchmarks', 'launch'],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr

"""python -m fo_control_ros.cli"""
import sys

from fo_control_ros.cli import main

sys.exit(main())

"""MAVLink bridge logic and the SITL-style vehicle (ROS-free).

MAVLink 2 is selected here, before anything imports pymavlink: mavutil reads MAVLINK20 when it
picks a dialect module. The parsers below use the v20 dialect modules directly anyway, so a
pymavlink imported earlier in MAVLink 1 mode cannot downgrade our links.
"""
import os

os.environ['MAVLINK20'] = '1'

"""rosbag2-compatible MCAP bags (ROS-free): writing from CDR bytes, damage-tolerant reading, tools.
"""
from .reader import (BagCorruptError, BagCorruptWarning, BagMessage, BagReader, TopicInfo,
                     read_messages)
from .writer import BagWriter

__all__ = ['BagWriter', 'BagReader', 'BagMessage', 'TopicInfo', 'BagCorruptError',
           'BagCorruptWarning',
           'read_messages']

"""Everything about messages: the topic table, conversions, MCAP bag I/O, recorder and player.

Importing this package sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` as a default (a
value the user set is kept), so DDS discovery never leaves this machine.
"""

from msgs_py.ros_env import ensure_localhost_discovery

ensure_localhost_discovery()

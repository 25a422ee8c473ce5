"""Everything about messages: the topic table, conversions, MCAP bag I/O, recorder and player.

Importing it changes nothing in the process: every shell calls
``msgs_py.ros_env.ensure_localhost_discovery()`` itself right before ``rclpy.init``.
"""

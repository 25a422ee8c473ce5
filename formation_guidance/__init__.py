"""formation-guidance: spacecraft formation guidance algorithms (pure numpy/scipy).

Nothing here imports rclpy except ``guidance_node`` (the ROS shell).
"""

__version__ = "0.1.0"

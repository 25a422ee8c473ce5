"""formation-guidance: spacecraft formation guidance (the guidance core is pure numpy/scipy).

The core imports neither ROS, formation_sim nor msgs_py, so it runs onboard without them
(test/test_layering.py); the shells here (guidance_node, viz_node, demo, cli, bag_cli) may.
"""

__version__ = "0.1.0"

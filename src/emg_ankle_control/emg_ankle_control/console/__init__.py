"""The operator console (``console``): a terminal program that watches and steers a running graph.

:mod:`.state` and :mod:`.plot` hold its logic without ROS, :mod:`.ros_link` its ROS 2 node and
thread, :mod:`.recording` the ``bag_record`` child, :mod:`.app` the Textual screen.
"""

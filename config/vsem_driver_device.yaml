# The real VSeM's CAN bus: scripts/start_graph.sh without --sim passes this file after
# config/vsem_driver.yaml (unless --driver names another driver file). Every other parameter
# (safety limits, timeouts, autostart) is the one of config/vsem_driver.yaml.
vsem_driver_node:
  ros__parameters:
    can_interface: socketcan                # python-can interface of the device's bus
    can_channel: can0

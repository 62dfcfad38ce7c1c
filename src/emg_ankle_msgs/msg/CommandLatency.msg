# A torque frame written for a torque command: which command, and how long after its stamp the
# frame went out. Published by vsem_driver_node on ~/command_latency (publish_command_latency)
# and by the bare relay chain's sink of the live benchmark.
#
# header.stamp: the command's own stamp (AnkleTorque.header.stamp, the acquisition time of the
# EMG sample it was computed from).
std_msgs/Header header
# The command's sequence number (AnkleTorque.sequence): a frame is matched to its command.
uint64 sequence
# Seconds from the command's stamp to the return of bus.send() of its torque frame (the bare
# chain's sink: to its receipt of the command).
float64 latency

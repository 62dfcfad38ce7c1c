# Ankle torque estimated by the EMG-driven MSK model (paper eq. 12); the torque command of the
# prosthesis. Sign: + dorsiflexion, - plantarflexion (N*m).
#
# header.stamp: acquisition time of the EMG sample the torque was computed from, so that
# stamp-to-CAN-frame latency is end-to-end.
std_msgs/Header header
# Sequence counter copied from the EMG packet the torque comes from.
uint64 sequence
# Net ankle torque, N*m, + dorsiflexion.
float64 torque
# Contribution of the dorsiflexor, N*m (>= 0 with the default geometry).
float64 dorsiflexor_torque
# Contribution of the plantarflexor, N*m (<= 0); torque = dorsiflexor_torque + plantarflexor_torque.
float64 plantarflexor_torque
# Ankle angle used by the model, rad, clinical convention (+ dorsiflexion).
float64 ankle_angle
# Ankle angular velocity used by the model, rad/s, + dorsiflexion.
float64 ankle_velocity

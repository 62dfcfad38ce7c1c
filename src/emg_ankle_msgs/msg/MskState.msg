# Diagnostic state of the musculoskeletal model at the instant of an AnkleTorque.
# header.stamp: acquisition time of the EMG sample the state was computed from.
std_msgs/Header header
uint64 sequence
# ankle angle used, clinical convention: rad, 0 = foot perpendicular to shank, + dorsiflexion
float64 ankle_angle
# ankle angular velocity used, rad/s, + dorsiflexion
float64 ankle_velocity
MuscleState dorsiflexor
MuscleState plantarflexor

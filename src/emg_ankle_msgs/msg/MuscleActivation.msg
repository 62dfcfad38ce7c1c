# Activation of the two virtual muscles for one packet of EMG samples (paper eqs. 1-2).
# Every array has samples_per_channel entries, one per EMG sample of the packet.
#
# header.stamp: acquisition time of the first EMG sample of the packet this was computed from.
std_msgs/Header header
# Sequence counter copied from the EmgSamples packet.
uint64 sequence
# Samples per second (Hz) of the arrays below.
float64 sample_rate
uint32 samples_per_channel
# Dorsiflexor = tibialis anterior (TA); plantarflexor = medial gastrocnemius (GAS).
# envelope e(t): rectified, enveloped, MVC-normalised EMG (dimensionless, 1 = MVC).
float64[] envelope_dorsiflexor
float64[] envelope_plantarflexor
# neural activation u(t) of eq. 1 (dimensionless).
float64[] neural_dorsiflexor
float64[] neural_plantarflexor
# muscle activation a(t) of eq. 2 (dimensionless, 0..1).
float64[] activation_dorsiflexor
float64[] activation_plantarflexor

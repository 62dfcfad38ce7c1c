# One packet of EMG samples of several channels (paper II.B input).
#
# header.stamp: acquisition time of the FIRST sample of the packet (sample k was acquired at
#               stamp + k / sample_rate). header.frame_id: the source ("synthetic", "file", "lsl", "bag").
std_msgs/Header header
# Packet counter of the source, +1 for every packet; a jump means packets were lost.
uint64 sequence
# Samples per second of each channel (Hz).
float64 sample_rate
# Channel names in the order of `data`, e.g. ["tibialis_anterior", "gastrocnemius_medialis"].
string[] channel_names
# Number of samples of each channel in this packet (>= 1).
uint32 samples_per_channel
# false: raw surface EMG in volts (V). true: already high-passed, rectified, enveloped and
# MVC-normalised envelopes (dimensionless, 1 = MVC), as in OpenSim `emgFilt.sto` files.
bool is_envelope
# Channel-major samples: data[c * samples_per_channel + k] is sample k of channel c.
# Unit: V when is_envelope is false, dimensionless when true.
float64[] data

# The device profile of the emg_ankle_control nodes: their settings on the prosthesis with a
# person wearing it (docs/safety.md, "Profiles"); the model parameters are the person's, written
# by `calibrate` or the console. scripts/start_graph.sh without --sim reads this file and no other.
# The EMG source is the user's choice on the command line (--emg-source lsl: the amplifier);
# start_graph.sh refuses the synthetic and file sources on the device unless --bench-emg says it
# is a bench test.
# ROS 2 parameter file: `--ros-args --params-file config/device/graph.yaml`.
emg_acquisition_node:
  ros__parameters:
    # source: not set here. The user names it: start_graph.sh --emg-source lsl (the amplifier).
    # Unnamed, the node's default is the synthetic subject, which the device path refuses (and
    # synthetic / file only with --bench-emg): the device never runs on a source nobody chose.
    channel_names: [tibialis_anterior, gastrocnemius_medialis]
    samples_per_packet: 10       # samples per channel per message: 10 = 100 packets/s at 1 kHz
                                 # (1 works, but needs ~1.3 cores for the graph: docs/benchmarks.md)
    loop: false                  # a bench recording plays once, then the watchdog stops the motor
    rate_factor: 1.0             # file / synthetic replay speed (1 = real time)
    publish_intact: false        # no intact side on the device
    start_after_subscribers: 0   # synthetic / file: start once /emg/raw has this many subscribers
    start_after_intact_subscribers: 0  # ... and /intact/joint_states this many (0 .. 100)
    synthetic_task: standing_on_toes   # sit_to_stand | standing_on_toes | squatting | seated
    synthetic_seed: 1
    sample_rate: 1000.0          # Hz, synthetic source only (100 .. 4000)
    file_path: ''                # file source: CSV, OpenSim .sto/.mot, OpenSim trial folder or bag
    file_emg: auto               # file source: auto (raw for CSV, envelopes for OpenSim) | raw | envelope
    file_columns: ''             # file source: the CLI's --columns, e.g. 'emg_ta=TA_r,emg_gas=mean(GL_r,Sol_r)'
    file_side: r                 # file source: r | l, side of the default column names (--side)
    file_emg_unit: ''            # file source: raw EMG unit where the file states none: '' (V) | V | mV | uV
    lsl_stream_name: ''          # lsl source: stream name (empty: first stream of lsl_stream_type)
    lsl_stream_type: EMG
    lsl_channel_labels: []       # lsl source: labels of the TA and GAS channels in the stream's
                                 # description, e.g. ['EMG 1 (TA_r)', 'EMG 2 (MG_r)'] ([]: by index)
    lsl_channel_indices: [0, 1]  # lsl source: indices of the TA and GAS channels (no labels given)
    lsl_resolve_timeout: 10.0    # s
    allow_fault_injection: false # tests only: accept EMG faults on ~/inject_fault (never on a device in use)

activation_node:
  ros__parameters:
    dorsiflexor_channel: tibialis_anterior
    plantarflexor_channel: gastrocnemius_medialis
    input: auto                  # auto (follow is_envelope) | raw | envelope
    clock_jump_tolerance: 0.25   # s, EMG stamps further off than this count as a clock jump
    quality:                     # raw-EMG watch (emg_ankle_control/model/emg_quality.py), on /diagnostics
      window: 0.2                # s, flat-line run length; time constant of the other indicators
      flat_level: 0.0000001      # V, every |x[k] - x[k-1]| below for window s: electrode off
      saturation_level: 0.01     # V, |x| at or beyond: saturated (more than 5 % of samples)
      mains_frequency: 50.0      # Hz (60 in the Americas)
      mains_fraction: 0.5        # mains-band power above this fraction of the power > 20 Hz

msk_node:
  ros__parameters:
    angle_source: prosthesis     # prosthesis (/prosthesis/state, closed loop) | intact (/intact/joint_states)
    angle_sync: latest           # latest | stamp (pair each EMG sample with the angle of its time)
    max_angle_age: 0.05          # s; an older angle means no torque command (driver watchdog takes over)
    velocity_cutoff: 1.0         # Hz, low-pass of the ankle velocity the model sees (docs/closed_loop.md)

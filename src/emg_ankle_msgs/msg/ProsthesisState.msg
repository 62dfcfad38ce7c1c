# State of the VSeM ankle prosthesis as decoded by the driver from the device's CAN frames.
# header.stamp: time the driver received the device's state frame.
std_msgs/Header header

# Driver fault bits (latched until re-enabled through the enable service).
uint32 FAULT_WATCHDOG = 1        # no fresh torque command within the watchdog timeout
uint32 FAULT_INVALID_COMMAND = 2 # NaN / inf / out-of-range torque command received
uint32 FAULT_RANGE_OF_MOTION = 4 # ankle angle outside the configured range of motion
uint32 FAULT_HEARTBEAT = 8       # device heartbeat or state frames lost
uint32 FAULT_DEVICE = 16         # device reported fault bits
uint32 FAULT_CAN = 32            # CAN error, bus-off or malformed frames
uint32 FAULT_STALE_STATE = 64    # device state too old to be trusted
uint32 FAULT_UNAUTHORISED = 128  # torque command from a publisher that is not allowed
uint32 FAULT_MOTOR_OFF = 256     # device reports its motor off while the driver commands torque

# Encoder ankle angle, rad, clinical convention: 0 = foot perpendicular to shank, + dorsiflexion.
float64 ankle_angle
# Ankle angular velocity, rad/s, + dorsiflexion.
float64 ankle_velocity
# Loadcell ankle torque, N*m, + dorsiflexion.
float64 loadcell_torque
# Motor current, A.
float64 motor_current
# Torque reference last written to the CAN bus (after saturation and rate limit), N*m.
float64 commanded_torque
# Device reports its motor enabled.
bool enabled
# Driver holds the device in its safe state (zero torque command, motor disabled).
bool safe_state
# Fault bits reported by the device's status frame (see config/vsem_protocol.yaml).
uint32 device_fault_bits
# Latched driver faults, the FAULT_* bits above.
uint32 driver_fault_bits
# Human-readable reasons of the latched faults in the order they latched: the first names the
# cause of the safe state, later ones follow as '; then ...'. Empty when none.
string fault_text

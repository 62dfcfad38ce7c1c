# Source this file (bash):  source scripts/env.sh
# It activates the project's venv (when scripts/setup.sh made one), the workspace overlay, puts
# the project's tools on PATH, and sets loopback-only ROS 2 discovery over Fast DDS's UDP transport.
#
# Discovery: ROS_AUTOMATIC_DISCOVERY_RANGE defaults to LOCALHOST, so no DDS traffic leaves this
# machine. To split the graph across hosts (EMG computer, prosthesis computer), export the plain
# ROS 2 settings BEFORE sourcing this file, e.g.
#     export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET            # or: =LOCALHOST plus
#     export ROS_STATIC_PEERS='192.0.2.10;192.0.2.11'         # the other hosts' addresses
#     export ROS_DOMAIN_ID=42                                  # the same on every host
# (see docs/networking.md). Tests ignore such overrides and always use LOCALHOST.
# colcon's setup.bash reads unset variables: tolerate callers that run with `set -u`.
case $- in *u*) _emg_ankle_nounset=1; set +u ;; *) _emg_ankle_nounset= ;; esac
_emg_ankle_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
_emg_ankle_venv=${EMG_ANKLE_VENV:-$_emg_ankle_root/.venv}

if [ -f "$_emg_ankle_venv/bin/activate" ]; then
  # shellcheck disable=SC1091
  source "$_emg_ankle_venv/bin/activate"
  # The wheel-built ROS libraries and interface packages live in the venv prefix.
  export AMENT_PREFIX_PATH="$_emg_ankle_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$_emg_ankle_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
if [ -f "$_emg_ankle_root/install/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "$_emg_ankle_root/install/setup.bash"
fi
# Console scripts of the packages (predict, fit, evaluate, ... and the nodes) as plain commands.
for _emg_ankle_pkg in emg_ankle_control vsem_driver; do
  case ":$PATH:" in
    *":$_emg_ankle_root/install/$_emg_ankle_pkg/lib/$_emg_ankle_pkg:"*) ;;
    *) export PATH="$_emg_ankle_root/install/$_emg_ankle_pkg/lib/$_emg_ankle_pkg:$PATH" ;;
  esac
done

export EMG_ANKLE_ROOT="$_emg_ankle_root"
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# Fast DDS over UDP only, unless the user chose (DEFAULT = shared memory + UDP): its shared-memory
# transport can hold a publish(), and with it the driver's whole process, for 0.2-0.3 s when
# processes start and stop (docs/benchmarks.md, "publish() can stall").
export FASTDDS_BUILTIN_TRANSPORTS=${FASTDDS_BUILTIN_TRANSPORTS:-UDPv4}
# Lab Streaming Layer (EMG systems): discovery on this machine only, unless the user set one.
export LSLAPICFG=${LSLAPICFG:-$_emg_ankle_root/config/lsl_api.cfg}
export RMW_IMPLEMENTATION=${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}
# Python output unbuffered, so logs of background nodes arrive in order.
export PYTHONUNBUFFERED=1
[ -n "$_emg_ankle_nounset" ] && set -u
unset _emg_ankle_root _emg_ankle_venv _emg_ankle_pkg _emg_ankle_nounset

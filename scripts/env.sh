# Source this file (bash):  source scripts/env.sh
# It activates the project's venv (when scripts/setup.sh made one), the workspace overlay, puts
# the project's tools on PATH, and keeps ROS 2 on loopback: Fast DDS with the profile
# config/fastdds_loopback.xml (UDPv4 on 127.0.0.1 only, no shared memory, no multicast),
# ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT so that the profile decides (docs/networking.md).
#
# Fails closed: when the profile file is missing it returns 1 and sets nothing up, because
# SYSTEM_DEFAULT without a profile multicasts on the network interface.
# To split the graph across hosts (EMG computer, prosthesis computer), point
# FASTRTPS_DEFAULT_PROFILES_FILE at a profile of your own BEFORE sourcing this file (an example
# for two hosts is in docs/networking.md). Tests always use config/fastdds_loopback.xml.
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
_emg_ankle_profile=${FASTRTPS_DEFAULT_PROFILES_FILE:-$_emg_ankle_root/config/fastdds_loopback.xml}
if [ ! -f "$_emg_ankle_profile" ]; then
  echo "env.sh: Fast DDS profile $_emg_ankle_profile not found: refusing to set up ROS 2" \
       "(without it discovery would multicast on the network; see docs/networking.md)" >&2
  unset ROS_AUTOMATIC_DISCOVERY_RANGE FASTRTPS_DEFAULT_PROFILES_FILE FASTDDS_DEFAULT_PROFILES_FILE
  [ -n "$_emg_ankle_nounset" ] && set -u
  unset _emg_ankle_root _emg_ankle_venv _emg_ankle_pkg _emg_ankle_nounset _emg_ankle_profile
  return 1
fi
_emg_ankle_profile=$(cd "$(dirname "$_emg_ankle_profile")" && pwd)/$(basename "$_emg_ankle_profile")
export FASTRTPS_DEFAULT_PROFILES_FILE=$_emg_ankle_profile
export FASTDDS_DEFAULT_PROFILES_FILE=$_emg_ankle_profile
export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
# the profile names the peers and the transports
unset ROS_STATIC_PEERS FASTDDS_BUILTIN_TRANSPORTS
# Lab Streaming Layer (EMG systems): discovery on this machine only, unless the user set one.
export LSLAPICFG=${LSLAPICFG:-$_emg_ankle_root/config/lsl_api.cfg}
# The profile is a Fast DDS one: another RMW would ignore it (and multicast).
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
# Python output unbuffered, so logs of background nodes arrive in order.
export PYTHONUNBUFFERED=1
[ -n "$_emg_ankle_nounset" ] && set -u
unset _emg_ankle_root _emg_ankle_venv _emg_ankle_pkg _emg_ankle_nounset _emg_ankle_profile

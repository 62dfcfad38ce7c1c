#!/usr/bin/env bash
# Starts the emg-ankle node graph (no launch files): EMG acquisition, activation, MSK torque and
# the VSeM driver; with --sim also the loopback CAN bus and the simulated VSeM. Every node runs
# from its installed executable (install/<pkg>/lib/<pkg>/<exe>, what `ros2 run` runs) with the
# YAML files of a profile in config/. It waits until all nodes are up, forwards Ctrl-C / SIGTERM
# to all of them and exits only when all have stopped; a node that dies stops the graph.
#
# Usage: scripts/start_graph.sh [--sim] [--profile device|sim] [--params FILE]
#          [--emg-source SOURCE] [--bench-emg] [--no-acquisition] [--graph FILE] [--driver FILE]
#          [--sim-config FILE] [--free-foot] [--log-dir DIR] [--set NODE:NAME:=VALUE ...]
#          [--realtime PRIORITY] [--dry-run]
# Without --sim: the real VSeM, the device profile (config/device/). Before anything starts it
# refuses (exit 2, one line per reason) EMG that is not the person's (the synthetic or file
# source, or --no-acquisition) unless --bench-emg; model parameters without measured MVC values
# (--params must be the person's file from `calibrate` or the console); the simulator's driver
# settings; a CAN bus that cannot be opened. The driver then waits DISARMED: the operator arms
# it (console: a, then y). docs/safety.md, "Profiles".
#   --sim             the simulated VSeM on a loopback CAN bus, worn by the simulated person
#                     (config/sim/person.yaml), with the simulator profile (config/sim/)
#   --profile NAME    device | sim: the driver and node settings (default: sim with --sim,
#                     device without); --sim --profile device rehearses the device profile on the
#                     simulated hardware (the driver waits for the operator's arm)
#   --params FILE     model parameters, read by activation and MSK (default config/msk_params.yaml;
#                     with --sim and the acquisition node: config/msk_params_synthetic_subject.yaml,
#                     Table I with the MVC of the synthetic EMG the acquisition plays)
#   --emg-source SRC  the acquisition node's source: lsl | synthetic | file (default on the
#                     simulator: synthetic; the device profile sets none: name it, e.g. lsl)
#   --bench-emg       on the device: allow recorded EMG (synthetic, file, a bag) for a bench test;
#                     start_graph.sh says so in its log
#   --no-acquisition  no acquisition node: EMG comes from `bag_play` / `ros2 bag play`
#   --graph FILE      node settings (default: the profile's graph.yaml)
#   --driver FILE     driver parameters (default: the profile's vsem_driver.yaml)
#   --sim-config FILE simulator parameters (default config/sim/vsem_sim.yaml)
#   --free-foot       with --sim: nobody wears it (no human coupling: the foot hangs free)
#   --log-dir DIR     the nodes' logs (default log/graph)
#   --set N:P:=V      one more parameter for node N, e.g. --set msk_node:angle_source:=intact
#                     (written to LOG_DIR/overrides.yaml, the last parameter file of every node;
#                     V is read as YAML, and text that is not YAML, such as a column mapping
#                     'emg_ta=EMG: TA,emg_gas=EMG: MG', as a string)
#   --realtime PRIO   the control nodes (acquisition, activation, MSK, driver) run under
#                     SCHED_FIFO at priority PRIO (1-99, `chrt --fifo`) from the moment the
#                     graph is up (they start under normal scheduling); never the simulated
#                     hardware. Refused if this user may not (docs/realtime.md)
#   --dry-run         the same checks, then each node's effective parameters (files merged,
#                     overrides applied) as YAML under its name; starts nothing
# Works the same on an apt-installed ROS 2 Jazzy with the workspace built by colcon.
set -uo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
# shellcheck source=env.sh
source "$ROOT/scripts/env.sh" || exit 1

SIM=0 ACQUISITION=1 FREE_FOOT=0 BENCH_EMG=0 DRY_RUN=0
PROFILE= PARAMS= REALTIME= EMG_SOURCE= GRAPH= DRIVER=
CONFIG=$ROOT/config
# The files of the profiles: their one home is emg_ankle_control/profiles.py
# (test/test_profiles.py checks that these paths are its paths).
DEVICE_DRIVER=$CONFIG/device/vsem_driver.yaml DEVICE_GRAPH=$CONFIG/device/graph.yaml
SIM_DRIVER=$CONFIG/sim/vsem_driver.yaml SIM_GRAPH=$CONFIG/sim/graph.yaml
SIM_CONFIG=$CONFIG/sim/vsem_sim.yaml
PERSON=$CONFIG/sim/person.yaml
PROTOCOL=$CONFIG/vsem_protocol.yaml
MODEL_DEFAULTS=$CONFIG/msk_params.yaml
MODEL_SYNTHETIC_SUBJECT=$CONFIG/msk_params_synthetic_subject.yaml
LOG_DIR=$ROOT/log/graph
EXTRA=()
while [ $# -gt 0 ]; do
  case "$1" in
    --params|--graph|--driver|--sim-config|--log-dir|--set|--realtime|--profile|--emg-source)
      [ $# -ge 2 ] || { echo "start_graph.sh: $1 needs a value (see --help)" >&2; exit 2; } ;;
  esac
  case "$1" in
    --sim) SIM=1 ;;
    --free-foot) FREE_FOOT=1 ;;
    --no-acquisition) ACQUISITION=0 ;;
    --bench-emg) BENCH_EMG=1 ;;
    --dry-run) DRY_RUN=1 ;;
    --profile) PROFILE=$2; shift ;;
    --params) PARAMS=$2; shift ;;
    --emg-source) EMG_SOURCE=$2; shift ;;
    --graph) GRAPH=$2; shift ;;
    --driver) DRIVER=$2; shift ;;
    --sim-config) SIM_CONFIG=$2; shift ;;
    --log-dir) LOG_DIR=$2; shift ;;
    --set) EXTRA+=("$2"); shift ;;
    --realtime) REALTIME=$2; shift ;;
    -h|--help) sed -n '2,48p' "$0"; exit 0 ;;
    *) echo "start_graph.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
if [ -z "$PROFILE" ]; then
  PROFILE=device
  [ $SIM -eq 1 ] && PROFILE=sim
fi
case "$PROFILE" in
  device) GRAPH=${GRAPH:-$DEVICE_GRAPH}; DRIVER=${DRIVER:-$DEVICE_DRIVER} ;;
  sim)
    if [ $SIM -eq 0 ]; then
      echo "start_graph.sh: refused: --profile sim is the simulator's (loopback bus, autostart," \
        "its timeouts): the real device runs the device profile (or add --sim)" >&2
      exit 2
    fi
    GRAPH=${GRAPH:-$SIM_GRAPH}; DRIVER=${DRIVER:-$SIM_DRIVER} ;;
  *) echo "start_graph.sh: --profile $PROFILE is not device or sim" >&2; exit 2 ;;
esac
case "$EMG_SOURCE" in
  ''|lsl|synthetic|file) ;;
  *) echo "start_graph.sh: --emg-source $EMG_SOURCE is not lsl, synthetic or file" >&2; exit 2 ;;
esac
if [ -z "$PARAMS" ]; then
  PARAMS=$MODEL_DEFAULTS
  [ $SIM -eq 1 ] && [ $ACQUISITION -eq 1 ] && PARAMS=$MODEL_SYNTHETIC_SUBJECT
fi
SIM_FILES=()
if [ $SIM -eq 1 ]; then
  SIM_FILES=("$SIM_CONFIG")
  [ $FREE_FOOT -eq 0 ] && SIM_FILES+=("$PERSON")
fi
for f in "$PARAMS" "$GRAPH" "$DRIVER" "$PROTOCOL" "${SIM_FILES[@]}"; do
  [ -f "$f" ] || { echo "start_graph.sh: $f does not exist" >&2; exit 2; }
done
# --realtime: checked before anything starts. The control nodes start under normal scheduling
# (their interpreters' start-up under SCHED_FIFO kept the simulated hardware off both cores for
# up to 0.75 s) and are raised to SCHED_FIFO once the graph is up (raise_realtime); the
# simulated hardware never is (it stands for the device's own processor).
if [ -n "$REALTIME" ]; then
  if ! [[ $REALTIME =~ ^[0-9]+$ ]] || [ "$REALTIME" -lt 1 ] || [ "$REALTIME" -gt 99 ]; then
    echo "start_graph.sh: --realtime $REALTIME is not a SCHED_FIFO priority: use an integer in [1, 99]" >&2
    exit 2
  fi
  if ! chrt --fifo "$REALTIME" true 2>/dev/null; then
    echo "start_graph.sh: --realtime $REALTIME: this user may not use SCHED_FIFO priority $REALTIME" \
      "(the rtprio limit is $(ulimit -r); it needs rtprio >= $REALTIME or CAP_SYS_NICE: see docs/realtime.md)" >&2
    exit 2
  fi
fi
declare -A PIDS=()
ORDER=()

# The --set values go into a node-specific parameter file passed last: a plain `-p` override is
# a wildcard one, and rcl lets a node's own section of config/*.yaml win over it. It is written
# to a directory of its own for the checks, and kept in LOG_DIR once the graph starts.
CHECK_DIR=$(mktemp -d "${TMPDIR:-/tmp}/start_graph.XXXXXX")
trap 'rm -rf "$CHECK_DIR"' EXIT
OVERLAY=$CHECK_DIR/overrides.yaml
write_overlay() {
  python - "$OVERLAY" "${EXTRA[@]}" <<'PY'
import sys
import yaml
path, items = sys.argv[1], sys.argv[2:]
nodes = {}
for item in items:
    node, _, assignment = item.partition(':')
    name, assigned, value = assignment.partition(':=')
    if not (node and name and assigned):
        sys.exit(f'start_graph.sh: --set {item!r} is not NODE:NAME:=VALUE')
    section = nodes.setdefault(node, {'ros__parameters': {}})['ros__parameters']
    *groups, leaf = name.split('.')
    for group in groups:
        section = section.setdefault(group, {})
    try:   # typed as YAML, like `-p NAME:=VALUE`; text that is not YAML stays a string
        section[leaf] = yaml.safe_load(value)
    except yaml.YAMLError:
        section[leaf] = value
with open(path, 'w') as stream:
    yaml.safe_dump(nodes, stream)
PY
}

# start NAME PACKAGE EXECUTABLE ARGS...: one process, output prefixed with its name
start() {
  local name=$1 pkg=$2 exe=$3; shift 3
  local path=$ROOT/install/$pkg/lib/$pkg/$exe
  [ -x "$path" ] || { echo "start_graph.sh: $path is not installed (run scripts/setup.sh or colcon build)" >&2; stop_all; exit 1; }
  # the simulated hardware (bus, simulator) runs in a session of its own: a terminal's Ctrl-C
  # (SIGINT to the script's whole process group) reaches the nodes, not the device they use,
  # which stop_all stops once they have ended (setsid: a background job is no group leader, so
  # it execs in place and $! stays the hardware's pid)
  local detach=()
  case "$name" in can_bus|vsem_sim_node) detach=(setsid) ;; esac
  # the log pipe ignores Ctrl-C (it reaches the whole process group): it ends when the node
  # closes its output, so what the node says while it stops is kept
  "${detach[@]}" "$path" "$@" > >(trap '' INT; sed -u "s/^/[$name] /" | tee -a "$LOG_DIR/$name.log") 2>&1 &
  PIDS[$name]=$!
  ORDER+=("$name")
}

STOPPING=0
# stop_all: every process, with emg_ankle_control.processes (SIGINT, then SIGTERM after 10 s,
# then SIGKILL after 5 s more; each escalation is logged: "NAME did not stop within ..."), in
# reverse start order: the driver sees its command stop last, so it ends in the safe state, and
# the simulated hardware (simulator, then bus) stops only once every node that uses it has, so
# that the driver's disable reaches the device and nobody loses the bus.
stop_all() {
  STOPPING=1
  local i name stages=()
  for (( i=${#ORDER[@]}-1; i>=0; i-- )); do
    name=${ORDER[$i]}
    case "$name" in vsem_sim_node|can_bus) stages+=(--then) ;; esac
    stages+=("$name=${PIDS[$name]}")
  done
  [ ${#stages[@]} -gt 0 ] && python -m emg_ankle_control.processes --prefix 'start_graph.sh: ' \
    "${stages[@]}"
  for name in "${ORDER[@]}"; do wait "${PIDS[$name]}" 2>/dev/null; done
}

EXTRA+=("vsem_driver_node:protocol_file:=$PROTOCOL" "activation_node:parameter_file:=$PARAMS")
[ -n "$EMG_SOURCE" ] && EXTRA+=("emg_acquisition_node:source:=$EMG_SOURCE")
if [ $SIM -eq 1 ]; then
  CAN_PORT=${EMG_ANKLE_CAN_PORT:-$(python -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}
  for node in vsem_sim_node vsem_driver_node; do
    EXTRA+=("$node:can_interface:=remote" "$node:can_channel:=ws://127.0.0.1:$CAN_PORT"
            "$node:protocol_file:=$PROTOCOL")
  done
fi
write_overlay || exit 2

# The checks, before any process starts (emg_ankle_control.cli.graph_check): the device profile
# on the real device refuses what must not move a person's prosthesis; --dry-run prints what
# each node would run with.
CHECKS=(--profile "$PROFILE")
[ $SIM -eq 1 ] && CHECKS=(--profile sim)
[ $BENCH_EMG -eq 1 ] && CHECKS+=(--bench-emg)
[ $DRY_RUN -eq 1 ] && CHECKS+=(--dry-run)
CHECKS+=(--node vsem_driver_node "$DRIVER" "$OVERLAY"
         --node msk_node "$PARAMS" "$GRAPH" "$OVERLAY"
         --node activation_node "$PARAMS" "$GRAPH" "$OVERLAY")
[ $ACQUISITION -eq 1 ] && CHECKS+=(--node emg_acquisition_node "$PARAMS" "$GRAPH" "$OVERLAY")
[ $SIM -eq 1 ] && CHECKS+=(--node vsem_sim_node "${SIM_FILES[@]}" "$OVERLAY")
python -m emg_ankle_control.cli.graph_check "${CHECKS[@]}" 2> "$CHECK_DIR/checks.txt"
status=$?
cat "$CHECK_DIR/checks.txt" >&2
[ $status -eq 0 ] || exit $status
[ $DRY_RUN -eq 1 ] && exit 0

mkdir -p "$LOG_DIR"
cp "$OVERLAY" "$LOG_DIR/overrides.yaml"
OVERLAY=$LOG_DIR/overrides.yaml
cat "$CHECK_DIR/checks.txt" >> "$LOG_DIR/start_graph.log"
trap 'echo "start_graph.sh: stopping the graph"; stop_all; exit 0' INT TERM HUP

NODES=()
if [ $SIM -eq 1 ]; then
  # the bus clients connect once: wait (up to 30 s) until the server listens, which takes
  # seconds on a loaded machine (the log is appended to: count the server's announcements)
  listening() { local n; n=$(grep -c 'listening on' "$LOG_DIR/can_bus.log" 2>/dev/null); echo "${n:-0}"; }
  listening_before=$(listening)
  start can_bus vsem_driver can_loopback_server --host 127.0.0.1 --port "$CAN_PORT"
  for _ in $(seq 300); do
    [ "$(listening)" -gt "$listening_before" ] && break
    kill -0 "${PIDS[can_bus]}" 2>/dev/null || break
    sleep 0.1
  done
  SIM_ARGS=()
  for f in "${SIM_FILES[@]}"; do SIM_ARGS+=(--params-file "$f"); done
  start vsem_sim_node vsem_driver vsem_sim_node --ros-args "${SIM_ARGS[@]}" --params-file "$OVERLAY"
  NODES+=(vsem_sim_node)
fi
start vsem_driver_node vsem_driver vsem_driver_node --ros-args --params-file "$DRIVER" \
  --params-file "$OVERLAY"
for node in msk_node activation_node; do
  start $node emg_ankle_control $node --ros-args --params-file "$PARAMS" --params-file "$GRAPH" \
    --params-file "$OVERLAY"
done
NODES+=(vsem_driver_node msk_node activation_node)
if [ $ACQUISITION -eq 1 ]; then
  start emg_acquisition_node emg_ankle_control emg_acquisition_node --ros-args \
    --params-file "$PARAMS" --params-file "$GRAPH" --params-file "$OVERLAY"
  NODES+=(emg_acquisition_node)
fi

# The device profile's driver does not start by itself (autostart: false): once every node is
# up it is configured (the bus opened, the safe state sent) and activated here, and waits for
# the operator's arm.
BRING_UP=()
[ "$PROFILE" = device ] && BRING_UP=(--activate vsem_driver_node)
if ! python -m emg_ankle_control.cli.wait_for_nodes "${NODES[@]}" --timeout 30 "${BRING_UP[@]}"; then
  echo "start_graph.sh: the graph did not come up (logs in $LOG_DIR)" >&2
  stop_all; exit 1
fi
# raise_realtime: every thread of each control node (chrt --all-tasks: DDS's included) and the
# driver's state-relay child to SCHED_FIFO $REALTIME; threads started later inherit it
raise_realtime() {
  local name pid task
  for name in "${ORDER[@]}"; do
    case "$name" in can_bus|vsem_sim_node) continue ;; esac
    pid=${PIDS[$name]}
    for task in "$pid" $(pgrep -P "$pid" -f multiprocessing); do
      chrt --fifo --all-tasks --pid "$REALTIME" "$task" || return 1
    done
  done
}
if [ -n "$REALTIME" ] && ! raise_realtime; then
  echo "start_graph.sh: --realtime $REALTIME: the control nodes could not be raised to SCHED_FIFO" >&2
  stop_all; exit 1
fi
ARMING="the driver arms itself (autostart)"
[ "$PROFILE" = device ] && ARMING="the driver is DISARMED: arm it from the console (a, then y)"
echo "start_graph.sh: graph up: ${NODES[*]} (profile $PROFILE, ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}," \
  "DDS profile $FASTRTPS_DEFAULT_PROFILES_FILE${REALTIME:+, control nodes SCHED_FIFO $REALTIME});" \
  "$ARMING; Ctrl-C stops it"

# Any process that ends stops the graph.
while true; do
  wait -n "${PIDS[@]}"
  [ $STOPPING -eq 1 ] && exit 0
  for name in "${ORDER[@]}"; do
    if ! kill -0 "${PIDS[$name]}" 2>/dev/null; then
      wait "${PIDS[$name]}"; status=$?
      if [ $status -eq 0 ]; then
        # a node ends with status 0 only when told to stop: Ctrl-C in a terminal reaches the
        # whole process group, and bash may take the node's exit before its own SIGINT (then
        # the trap never runs); that is a stop request, not a failure
        echo "start_graph.sh: $name stopped on request: stopping the graph"
        stop_all
        exit 0
      fi
      echo "start_graph.sh: $name stopped (exit status $status): stopping the graph (log: $LOG_DIR/$name.log)" >&2
      stop_all
      exit 1
    fi
  done
done

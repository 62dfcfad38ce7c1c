#!/usr/bin/env bash
# Soak of the closed loop at 1 kHz with seeded random fault injection (test/faults/soak.py):
# reports faults injected, max time to safe state, torque frames over the limit (must be 0),
# messages lost and the memory of every process; exits 1 if a torque frame exceeded a limit, a
# fault did not reach the safe state or a process died.
#   scripts/soak.sh [--minutes N] [--seed S] [--report FILE.json] [--log-dir DIR]
# Default 2 minutes (the test suite runs 1: test/faults/test_soak.py); 30 on request:
#   scripts/soak.sh --minutes 30
# Loopback only; bounded: it stops by itself (and is stopped after N minutes + 5 at the latest).
set -uo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
if [ ! -f install/setup.bash ]; then
  echo "soak.sh: the workspace is not built: run scripts/setup.sh first" >&2
  exit 2
fi
minutes=2
args=("$@")
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes=${2:-2}; shift 2 ;;
    --minutes=*) minutes=${1#--minutes=}; shift ;;
    *) shift ;;
  esac
done
# shellcheck source=env.sh
source scripts/env.sh || exit 1
export EMG_ANKLE_TEST_DOMAIN_BASE=$(( $$ % 50 ))
limit=$(python -c "import sys; print(int(float(sys.argv[1]) * 60 + 300))" "$minutes" 2>/dev/null) \
  || { echo "error: --minutes = $minutes is not a number" >&2; exit 2; }
exec timeout --signal=INT --kill-after=30 "$limit" python test/faults/soak.py "${args[@]}"

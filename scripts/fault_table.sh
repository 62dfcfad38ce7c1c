#!/usr/bin/env bash
# The fault table of docs/faults.md: runs the fault suite (test/faults) REPEAT times (default 3)
# and prints the measured time to safe state of every case (max and median over the repeats).
#   scripts/fault_table.sh [REPEAT] [extra pytest arguments, e.g. -k node_faults]
set -uo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
repeat=${1:-3}
shift || true
log=$(mktemp --suffix=.jsonl)
EMG_ANKLE_FAULT_REPEAT=$repeat EMG_ANKLE_FAULT_LOG=$log \
  bash scripts/test.sh test/faults -q --ignore=test/faults/test_soak.py "$@"
status=$?
# shellcheck source=env.sh
source scripts/env.sh >/dev/null || exit 1
python test/faults/fault_table.py "$log"
rm -f "$log"
exit $status

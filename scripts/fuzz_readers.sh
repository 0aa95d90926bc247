#!/usr/bin/env bash
# A longer round of the hostile-input tests (issue 23): every reader of planeloc-io against
# CASES mutated or random inputs each (default 100000; the suite runs 256).
#
#   scripts/fuzz_readers.sh [CASES]
#
# Prints the test summary; a panic or an error that does not name its file fails the run
# and proptest prints the smallest failing input.
set -euo pipefail
cd "$(dirname "$0")/.."
cases=${1:-100000}
PLANELOC_FUZZ_CASES=$cases cargo test -q -p planeloc-io --test hostile_readers
echo "hostile_readers: $cases cases per reader property, no panic"

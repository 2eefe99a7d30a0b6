#!/usr/bin/env bash
# Instructions per axis per cycle, counted by valgrind's callgrind (stable whatever the
# machine's load, so a change can be compared across commits): the pure step in hold
# and the full cycle over the simulated bus (the daemon's part: the simulated drives'
# own instructions, counted apart, subtracted), for 1, 2, 8, 16 and 32 axes.
# Each count is the difference between a run of 2*N and one of N measured cycles, so
# start-up and warm-up cancel out.
# Usage: bench/callgrind.sh [CYCLES]   (default 100). Prints a Markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
cycles=${1:-100}
command -v valgrind >/dev/null || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq valgrind >/dev/null; }
bench=$(cargo bench --bench cycle --no-run 2>&1 | sed -n 's/.*Executable .* (\(.*\))$/\1/p' | tail -1)
[ -x "$bench" ] || { echo "callgrind.sh: could not build bench/cycle.rs" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# inclusive KIND AXES CYCLES FUNCTION: inclusive instructions of FUNCTION in one run.
inclusive() {
    local f="$work/cg.$1.$2.$3"
    if [ ! -s "$f" ]; then
        valgrind --tool=callgrind --callgrind-out-file="$f" --toggle-collect='*measured_*' \
            "$bench" --callgrind "$1" "$2" "$3" >/dev/null 2>&1
    fi
    callgrind_annotate --inclusive=yes "$f" 2>/dev/null |
        awk -v fn="$4" 'index($0, fn) { gsub(",", "", $1); t += $1 } END { print t + 0 }'
}
per() { # instructions per axis per cycle from two runs' difference
    awk -v a="$1" -v b="$2" -v n="$3" -v c="$cycles" 'BEGIN { printf "%.0f", (b - a) / (n * c) }'
}
echo "| axes | pure step, hold | full cycle, the daemon's part | the simulated drives' part |"
echo "|---|---|---|---|"
for axes in 1 2 8 16 32; do
    echo "callgrind: $axes axes ..." >&2
    p1=$(inclusive pure "$axes" "$cycles" measured_pure)
    p2=$(inclusive pure "$axes" $((2 * cycles)) measured_pure)
    f1=$(inclusive full "$axes" "$cycles" measured_full)
    f2=$(inclusive full "$axes" $((2 * cycles)) measured_full)
    s1=$(( $(inclusive full "$axes" "$cycles" simulated_send) + $(inclusive full "$axes" "$cycles" simulated_advance) ))
    s2=$(( $(inclusive full "$axes" $((2 * cycles)) simulated_send) + $(inclusive full "$axes" $((2 * cycles)) simulated_advance) ))
    echo "| $axes | $(per "$p1" "$p2" "$axes") | $(per $((f1 - s1)) $((f2 - s2)) "$axes") | $(per "$s1" "$s2" "$axes") |"
done
echo
echo "Instructions per axis per cycle (valgrind --tool=callgrind, $cycles and $((2 * cycles)) cycles)."

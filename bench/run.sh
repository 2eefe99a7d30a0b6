#!/usr/bin/env bash
# Every benchmark, one command: regenerates bench/results.md (the machine, the exact
# commands, the tables) and bench/plots/*.png, prints a short summary, and shows its
# progress on stderr. About 75 min at the defaults (the latency comparison is 30 min of
# it, the memory run 10 min, the two VM parts 10-20 min).
#
# Usage: bench/run.sh [--quick] [PART...]
#   PART: compute latency ipc console bus peer memory (default: all, in that order; the
#   memory run, which is not timing, runs beside the VM parts bus and peer)
#   --quick: every duration cut about tenfold, to check the scripts (figures meaningless)
# Run on a quiet machine: nothing else building or running. Root is needed for
# SCHED_FIFO, mlockall, the packages (rt-tests, stress-ng, valgrind, strace) and the VM.
set -euo pipefail
cd "$(dirname "$0")/.."
quick=
parts=()
for a in "$@"; do
    case $a in
        --quick) quick=1 ;;
        compute | latency | ipc | bus | console | memory | peer) parts+=("$a") ;;
        *) echo "usage: bench/run.sh [--quick] [compute|latency|ipc|bus|console|memory|peer ...]" >&2; exit 2 ;;
    esac
done
[ ${#parts[@]} -gt 0 ] || parts=(compute latency ipc console bus peer memory)
# shellcheck source=bench/lib.sh
. bench/lib.sh
out=bench/out
plots=bench/plots
mkdir -p "$out" "$plots"
sections="$out/sections"
rm -rf "$sections"
mkdir -p "$sections"
t_start=$SECONDS
k=0
progress() { echo "bench [$k/${#parts[@]}, $(((SECONDS - t_start) / 60)) min] $*" >&2; }
d() { if [ -n "$quick" ]; then echo "$2"; else echo "$1"; fi; } # full quick
cargo build --release --quiet --bins -p rtobd -p vcan-sim
plot=$(bench_executable plot)

part_compute() {
    progress "compute per cycle: cargo bench --bench cycle, then callgrind"
    {
        echo "## Compute per cycle, on the daemon's own path (\`cargo bench --bench cycle\`, \`bench/callgrind.sh\`)"
        echo
        echo "$(date -u +%Y-%m-%dT%H:%MZ)."
        echo
        echo "Pure step: \`Controller::step\`, every axis through the one per-axis step (velocity"
        echo "estimate, DOB, RTOB, the mode's law, current limit). Full cycle: \`Cycle::run_once\`"
        echo "over the simulated bus in lockstep, CiA 402 drives in hold: SYNC, feedback decoded,"
        echo "estimation, control, supervision, commands encoded and sent; the simulated drives'"
        echo "own work (their plants, RK4 at 10 us, and frame handling) is timed apart and"
        echo "subtracted. Goal: at most 1 us per axis per cycle, linear in the axes."
        echo
        "$(bench_executable cycle)" --csv "$out/cycle.csv"
        echo
        bash bench/callgrind.sh "$(d 100 20)"
        echo
        echo "![compute per axis](plots/compute_per_axis.png)"
    } >"$sections/1-compute.md"
    "$plot" axes "$plots/compute_per_axis.png" "$out/cycle.csv"
}

part_latency() {
    progress "wake-up latency against cyclictest (1 and 4 kHz, idle, cpu, memory)"
    local secs
    secs=$(d 40 8)
    bash bench/latency.sh "$secs" "1000 4000" "idle cpu memory" "$out/latency" >"$sections/2-latency.md"
    for rate in 1000 4000; do
        for load in idle cpu memory; do
            local f="$out/latency/$rate-$load"
            "$plot" latency "$plots/latency-$rate-$load.png" "wake-up latency, $rate Hz, $load" \
                "cyclictest=$f-cyclictest.txt" "rtobd sleep alone=$f-sleep.txt" \
                "rtobd cycle alone=$f-cycle.txt" "rtobd daemon=$f-daemon.txt" \
                "daemon, others elsewhere=$f-isolated.txt"
            echo "![latency $rate Hz $load](plots/latency-$rate-$load.png)" >>"$sections/2-latency.md"
        done
    done
}

part_ipc() {
    progress "shared memory: cargo bench --bench ipc_latency (about 1 min)"
    {
        echo "## Shared memory: publish cost and end-to-end latency (\`cargo bench --bench ipc_latency\`)"
        echo
        echo "Latency is \`now - sample.monotonic_ns\` in a reader in another process than the"
        echo "daemon's; the stamp is taken in the cycle just before the sample is queued."
        echo
        "$(bench_executable ipc_latency)"
    } >"$sections/3-ipc.md"
}

part_bus() {
    progress "bus: frames, bits and rates (cargo bench --bench bus_load), then frames counted on vcan (VM)"
    {
        "$(bench_executable bus_load)"
        echo
        bash bench/bus_frames.sh "$(d 10 3)"
    } >"$sections/4-bus.md"
}

part_console() {
    progress "the whole console, 28 axes on 4 buses (bench/console.sh)"
    bash bench/console.sh "$(d 60 8)" "$(d 10 3)" >"$sections/5-console.md"
}

memory_pid=
start_memory() {
    [ -z "$memory_pid" ] || return 0
    progress "memory: allocations, resident memory and page faults (bench/memory.sh, $(d 10 1) min, in the background)"
    bash bench/memory.sh "$(d 600 30)" >"$sections/6-memory.md" &
    memory_pid=$!
}
part_memory() {
    start_memory
    progress "memory: waiting for bench/memory.sh"
    wait "$memory_pid"
}

part_peer() {
    progress "a peer: a minimal C loop against rtobd over vcan (bench/peer.sh, VM)"
    bash bench/peer.sh "$(d 30 5)" >"$sections/7-peer.md"
}

for p in "${parts[@]}"; do
    k=$((k + 1))
    case " ${parts[*]} " in
        *" memory "*) if [ "$p" = bus ] || [ "$p" = peer ]; then start_memory; fi ;;
    esac
    "part_$p"
done

# results.md: the machine and how it was run, then every part's section (a part not
# rerun keeps its section from the previous results when run.sh is given some parts).
{
    echo "# Benchmark results"
    echo
    echo "Generated by \`bench/run.sh${quick:+ --quick}\` on $(date -u +%Y-%m-%dT%H:%MZ), commit $(git rev-parse --short HEAD)$(git diff --quiet || echo ' (with local changes)'), in $(((SECONDS - t_start) / 60)) min."
    echo "Parts run this time: ${parts[*]}; any other section is from an earlier run (its own heading says when)."
    echo "Only same-run ratios mean much on this machine: it is a VM that shares its host."
    echo
    echo "| machine | |"
    echo "|---|---|"
    echo "| CPU | $(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) CPUs |"
    echo "| memory | $(awk '/MemTotal/ { printf "%.1f GiB", $2 / 1048576 }' /proc/meminfo) |"
    echo "| kernel | $(uname -r) $(uname -v | cut -c1-60) |"
    echo "| OS | $(. /etc/os-release && echo "$PRETTY_NAME") |"
    echo "| Rust | $(rustc --version) |"
    echo "| load during the run | $(cut -d' ' -f1-3 /proc/loadavg) (1, 5, 15 min averages at the end) |"
    echo
    echo "Analysis of these figures: docs/performance.md."
    for n in 1-compute 2-latency 3-ipc 4-bus 5-console 6-memory 7-peer; do
        f="$sections/$n.md"
        [ -s "$f" ] || f="$out/last/$n.md"
        [ -s "$f" ] || continue
        echo
        cat "$f"
    done
} >"$out/results.md"
mkdir -p "$out/last"
cp "$sections"/*.md "$out/last/" 2>/dev/null || true
cp "$out/results.md" bench/results.md

echo "bench: done in $(((SECONDS - t_start) / 60)) min: bench/results.md, bench/plots/" >&2
echo "Summary:"
if [ -s "$sections/1-compute.md" ]; then
    awk -F'|' '/^\| 32 \|/ && !seen++ { printf "  compute, 32 axes: pure step %s ns/axis, the daemon'"'"'s full cycle %s ns/axis (goal 1000)\n", $3, $7 }' "$sections/1-compute.md"
fi
if [ -s "$sections/2-latency.md" ]; then
    awk '/^### / { what = substr($0, 5) } /\*\*rtobd daemon\*\*/ { split($0, c, "|"); printf "  %s: daemon/cyclictest p50 %s, p99 %s, p99.9 %s\n", what, c[9], c[10], c[11] }' "$sections/2-latency.md"
fi
[ -s "$sections/6-memory.md" ] && grep -E 'page faults of the real-time|allocations' "$sections/6-memory.md" | sed 's/^/  /' | cut -c1-160
true

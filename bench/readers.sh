#!/usr/bin/env bash
# Every sample to every reader, over a long run: the most readers a topic takes (8: seven
# rtob-log processes and the Python reader) on the daemon at 1 kHz (config/sim.toml) and
# on publish_dummy at 4 kHz (a classic bus cannot carry the simulated pair at 4 kHz), each
# idle and with the other core loaded (stress-ng --cpu 1 pinned to CPU 1). Prints, per
# run, each reader's samples and drops by its cycle counter, and the publisher's losses.
#
# Usage: bench/readers.sh [seconds]   (default 60; needs root only to install stress-ng)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
command -v stress-ng >/dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq stress-ng >/dev/null
cargo build --release --quiet --lib --bin rtobd --bin rtob-log --example publish_dummy -p rtobd -p rtobd-reader
bin=target/release
work=$(mktemp -d /dev/shm/rtobd-rd.XXXX)  # short: the shared memory path is at most 56 bytes
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT

# Starts the eight readers of `socket` for `samples` samples each; their logs in $work/$tag.
start_readers() {
    local tag=$1 socket=$2 samples=$3
    mkdir -p "$work/$tag"
    for k in 1 2 3 4 5 6 7; do
        "$bin/rtob-log" --socket "$socket" --samples "$samples" --duration $((seconds * 3)) \
            2>"$work/$tag/rtob-log-$k.txt" &
    done
    python3 examples/python/read_estimates.py --socket "$socket" --library "$bin/librtobd_reader.so" \
        --samples "$samples" --duration $((seconds * 3)) >/dev/null 2>"$work/$tag/python.txt" &
}

report() {
    local tag=$1 samples=$2
    for f in "$work/$tag"/rtob-log-*.txt; do
        sed -n 's/^rtob-log: \([0-9]*\) estimate samples .*drops \([0-9]*\),.*/\1 \2/p' "$f" | tail -1
    done | awk -v t="$tag" -v n="$samples" '{s += $1; d += $2; if ($1 == n && $2 == 0) ok++} END {printf "%-22s rtob-log x7: %d of %d samples each in %d, drops %d in total\n", t, s / NR, n, ok, d}'
    sed -n 's/^total \([0-9]*\) samples, drops \([0-9]*\).*/\1 \2/p' "$work/$tag/python.txt" \
        | awk -v t="$tag" -v n="$samples" '{printf "%-22s python:      %d of %d samples, drops %d\n", t, $1, n, $2}'
}

load() { taskset -c 1 stress-ng --cpu 1 --timeout $((seconds * 3))s >/dev/null 2>&1 & echo $!; }

for loaded in idle loaded; do
    stress=
    [ "$loaded" = loaded ] && stress=$(load)
    # 1 kHz: the daemon on its built-in simulation, its socket in $work/d-$loaded.
    tag="1kHz-daemon-$loaded" socket=$work/d-$loaded/control.sock
    sed -e "s|/dev/shm/rtobd-sim/control.sock|$socket|" config/sim.toml >"$work/$tag.toml"
    "$bin/rtobd" --config "$work/$tag.toml" 2>"$work/$tag-daemon.txt" &
    daemon=$!
    for _ in $(seq 100); do [ -d "${socket%/*}/iceoryx2" ] && break; sleep 0.1; done
    [ -d "${socket%/*}/iceoryx2" ] || { cat "$work/$tag-daemon.txt"; exit 1; }
    samples=$((seconds * 1000))
    start_readers "$tag" "$socket" "$samples"
    wait $(jobs -p | grep -v "^$daemon$" | grep -v "^${stress:-x}$") 2>/dev/null || true
    kill -TERM "$daemon"; wait "$daemon" || true
    report "$tag" "$samples"
    # 4 kHz: publish_dummy, which waits for all eight readers before its first sample.
    tag="4kHz-dummy-$loaded" socket=$work/p-$loaded/control.sock
    samples=$((seconds * 4000))
    start_readers "$tag" "$socket" "$samples"
    "$bin/examples/publish_dummy" --socket "$socket" --rate 4000 \
        --samples "$samples" --wait-readers 8 --axes 2 2>"$work/$tag-publisher.txt"
    wait $(jobs -p | grep -v "^${stress:-x}$") 2>/dev/null || true
    report "$tag" "$samples"
    sed -n 's/^publish_dummy: \([0-9]* samples published.*\)/                       publisher:   \1/p' "$work/$tag-publisher.txt"
    [ -n "$stress" ] && { kill "$stress" 2>/dev/null || true; wait "$stress" 2>/dev/null || true; }
done

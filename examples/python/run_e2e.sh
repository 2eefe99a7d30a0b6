#!/usr/bin/env bash
# End-to-end check of the shared-memory interface across processes and languages:
# publish_dummy (Rust, 1 kHz) -> read_estimates.py (Python iceoryx2 bindings)
#                             -> rtob-log --csv --mcap -> check_recording.py (mcap package)
#                             -> rtob-log --plot
# Usage: bash examples/python/run_e2e.sh   (creates a venv in $VENV, default /tmp/rtobd-ipc-venv)
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV=${VENV:-/tmp/rtobd-ipc-venv}
if [ ! -x "$VENV/bin/python" ] && ! python3 -m venv "$VENV" >/dev/null 2>&1; then
    # Debian's own python3 needs python3-venv for ensurepip.
    if [ "$(id -u)" -eq 0 ]; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
    fi
    rm -rf "$VENV"
    python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install -q --disable-pip-version-check -r examples/python/requirements.txt
cargo build --release --quiet --bin rtob-log --example publish_dummy
bin=${CARGO_TARGET_DIR:-target}/release

svc="rtobd-e2e/$$"
out=$(mktemp -d)
samples=3000
# The readers stop after exactly $samples samples (60 s is only a timeout) and the
# publisher waits until both are registered, so no step depends on how fast this host
# starts a process.
"$VENV/bin/python" examples/python/read_estimates.py --service "$svc" --samples $samples \
    --duration 60 >"$out/py.txt" 2>"$out/py.err" &
py=$!
"$bin/rtob-log" --service "$svc" --status-service "$svc/status" --samples $samples \
    --duration 60 --csv "$out/rec.csv" --mcap "$out/rec.mcap" 2>"$out/log.txt" &
log=$!
"$bin/examples/publish_dummy" --service "$svc" --samples $samples --wait-readers 2 --axes 2 --arms 1
wait "$py" "$log"

cat "$out/py.txt" "$out/py.err" "$out/log.txt"
# Python got every sample (consecutive cycles 0..samples-1), the RTOB values of both axes
# in bilateral mode, and the arm's tip force (x = 1 N, y = -0.5 N).
grep -q "^total $samples samples, drops 0, last cycle $((samples - 1))$" "$out/py.err"
grep -Eq 'drops 0  cycle [0-9]+  mode bilateral  rtob_nm \[[-+0-9.]+ [-+0-9.]+\]  arm0_tip_force_n \[\+1\.000 -0\.500 [-+0-9.]+\]$' "$out/py.txt"
"$VENV/bin/python" examples/python/check_recording.py "$out/rec.mcap" "$out/rec.csv" --estimates $samples
"$bin/rtob-log" --plot "$out/rec.csv" --out "$out/png"
test -s "$out/png/axis0.png" && test -s "$out/png/rtob.png" && test -s "$out/png/arm0_tip.png"
rm -rf "$out"
echo "e2e: 1 passed, 0 failed"

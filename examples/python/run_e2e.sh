#!/usr/bin/env bash
# End-to-end check of the shared-memory interface across processes and languages:
# publish_dummy (Rust, 1 kHz) -> read_estimates.py (Python, ctypes over librtobd_reader.so)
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
cargo build --release --quiet --lib --bin rtob-log --example publish_dummy -p rtobd -p rtobd-reader
bin=${CARGO_TARGET_DIR:-target}/release

svc="rtobd-e2e/$$"
out=$(mktemp -d)
# publish_dummy stands in for the daemon, with its socket's directory (where the shared
# memory lives) on a RAM file system; it is removed at the end.
socket_dir=/dev/shm/rtobd-e2e-$$
socket=$socket_dir/control.sock
trap 'rm -rf "$out" "$socket_dir"' EXIT
samples=3000
# As root, across users: the publisher runs as root with group `users` (the daemon's
# command group; readers trust a daemon of root, their own user or `rtobd`), both readers
# as uid 61002, a member of `users`. Otherwise everything runs as this user.
reader_as=() group=()
rec=$out
if [ "$(id -u)" = 0 ]; then
    users_gid=$(getent group users | cut -d: -f3)
    reader_as=(setpriv --reuid=61002 --regid=61002 "--groups=$users_gid")
    group=(--group users)
    # The readers' copies, where uid 61002 can run them wherever this checkout is, in
    # root's 0755 directories (nobody can swap what root runs later); their output in a
    # directory of their own.
    chmod 0755 "$out"
    mkdir "$out/bin" "$out/rec"
    cp "$bin/rtob-log" "$bin/librtobd_reader.so" examples/python/read_estimates.py "$out/bin/"
    chmod -R a+rX "$out/bin"
    chown 61002 "$out/rec"
    rec=$out/rec
    echo "across users: publisher as root (group users), readers uid 61002 (member of users)"
fi
reader_bin=$bin
[ -d "$out/bin" ] && reader_bin=$out/bin
reader_script=examples/python/read_estimates.py
[ -f "$reader_bin/read_estimates.py" ] && reader_script=$reader_bin/read_estimates.py
# The readers stop after exactly $samples samples (60 s is only a timeout) and the
# publisher waits until both are registered, so no step depends on how fast this host
# starts a process; they wait for the publisher's directory if they start first.
# The reader needs only the standard library (ctypes): the system's python3.
"${reader_as[@]}" /usr/bin/python3 "$reader_script" --socket "$socket" --service "$svc" \
    --library "$reader_bin/librtobd_reader.so" --samples $samples --duration 60 >"$out/py.txt" 2>"$out/py.err" &
py=$!
"${reader_as[@]}" "$reader_bin/rtob-log" --socket "$socket" --service "$svc" --status-service "$svc/status" --samples $samples \
    --duration 60 --csv "$rec/rec.csv" --mcap "$rec/rec.mcap" 2>"$out/log.txt" &
log=$!
"$bin/examples/publish_dummy" --socket "$socket" --service "$svc" --samples $samples \
    --wait-readers 2 --axes 2 --arms 1 "${group[@]}"
wait "$py" "$log"

cat "$out/py.txt" "$out/py.err" "$out/log.txt"
# Python got every sample (consecutive cycles 0..samples-1), the RTOB values of both axes
# in bilateral mode, and the arm's tip force (x = 1 N, y = -0.5 N).
grep -q "^total $samples samples, drops 0, last cycle $((samples - 1))$" "$out/py.err"
grep -Eq 'drops 0  cycle [0-9]+  mode bilateral  rtob_nm \[[-+0-9.]+ [-+0-9.]+\]  arm0_tip_force_n \[\+1\.000 -0\.500 [-+0-9.]+\]$' "$out/py.txt"
"$VENV/bin/python" examples/python/check_recording.py "$rec/rec.mcap" "$rec/rec.csv" --estimates $samples
"$bin/rtob-log" --plot "$rec/rec.csv" --out "$out/png"
test -s "$out/png/axis0.png" && test -s "$out/png/rtob.png" && test -s "$out/png/arm0_tip.png"
rm -rf "$out" "$socket_dir"
echo "e2e: 1 passed, 0 failed"

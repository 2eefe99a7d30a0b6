#!/usr/bin/env bash
# Frames per cycle on vcan0, counted with candump, against rtobd's own arithmetic (the
# frames per cycle `rtobd check-config` counts for the same file). vcan-sim and rtobd
# (release binaries) run the vcan suite's robot (tests/vcan.rs: config/sim.toml's two
# axes on vcan0 without their disturbances and hand, VM-tolerant safety limits, hold)
# as CiA 402 standard, CiA 402 compact, Damiao MIT classic and Damiao MIT over CAN FD
# with BRS, each for the given seconds, inside scripts/vcan-run.sh (natively where the
# kernel has vcan, else a QEMU VM: 500 Hz there, as the vcan suite, else 1 kHz).
#
# Counted per exchange actually done, not per nominal period: the window starts at the
# first SYNC (CiA 402) or first command of motor 1 (MIT) after the start-up is over and
# the daemon holds, and ends at the last one before the end; an exchange is one SYNC /
# one such command. Frames that are not periodic at the cycle rate (heartbeats 0x701-
# 0x77F incl. the host's, EMCY 0x081-0x0FF, SDO 0x581-0x67F, NMT 0x000) are counted
# apart and left out of "periodic", as check-config leaves them out.
#
# Usage: bench/bus_frames.sh [seconds]   (default 10 per configuration). Markdown on
# stdout, progress on stderr; exits non-zero on any error, a latched fault, dropped
# frames or a disagreement.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "${1:-}" != --inside ]; then
    secs=${1:-10}
    [[ "$secs" =~ ^[1-9][0-9]*$ ]] || { echo "usage: $0 [seconds]  (a positive integer)" >&2; exit 2; }
    echo "bus_frames: cargo build --release --bins -p rtobd -p vcan-sim ..." >&2
    cargo build --release --quiet --bins -p rtobd -p vcan-sim
    export RTOBD_BUS_FRAMES_COMMAND="bench/bus_frames.sh${1:+ $1}"
    exec scripts/vcan-run.sh "$PWD/bench/bus_frames.sh" --inside "$secs"
fi

# ---- inside scripts/vcan-run.sh ---------------------------------------------------------
secs=$2
mode=${RTOBD_VCAN_MODE:-native}
rate=1000
[ "$mode" = vm ] && rate=500
bin=$PWD/target/release
for b in rtobd rtobctl vcan-sim; do
    [ -x "$bin/$b" ] || { echo "bus_frames: error: $bin/$b missing" >&2; exit 1; }
done
command -v candump >/dev/null || { echo "bus_frames: error: candump not found (apt-get install can-utils)" >&2; exit 1; }
t_start=$SECONDS
# On a RAM file system (the shared memory beside the control socket must not be paged to
# disk), and short: iceoryx2's socket paths under it must fit a Unix socket address.
work=$(mktemp -d /dev/shm/rtbf.XXXXXX 2>/dev/null || mktemp -d /tmp/rtbf.XXXXXX)
pids=()
# shellcheck disable=SC2317  # invoked by the EXIT trap
cleanup() {
    local p
    if [ ${#pids[@]} -gt 0 ]; then
        for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
        sleep 1
        for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
    fi
    rm -rf "$work"
}
trap cleanup EXIT
die() { echo "bus_frames: error: $*" >&2; exit 1; }
forget() { # drop a reaped pid from the cleanup list (its number may be reused)
    local p keep=()
    for p in "${pids[@]}"; do [ "$p" = "$1" ] || keep+=("$p"); done
    pids=("${keep[@]}")
}
say() { echo "bus_frames: $*" >&2; }

# The daemon's file: tests/vcan.rs's vcan_robot_toml and daemon_config (and, for MIT,
# vcan_damiao_fd_robot) applied to config/sim.toml.
make_config() { # kind out socket tag
    python3 - "$@" "$rate" <<'EOF'
import sys
kind, out, sock, tag, rate = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5])
text = open("config/sim.toml").read()
lines = [l for l in text.split("\n") if not l.startswith(("disturbance = ", "hand = "))]
assert len(text.split("\n")) - len(lines) == 3, "config/sim.toml's two disturbances and one hand"
s = "\n".join(lines)
def once(s, a, b):
    assert s.count(a) == 1, f"{a!r} once in config/sim.toml"
    return s.replace(a, b)
mit = kind.startswith("mit")
bus = 'kind = "socketcan"\ninterface = "vcan0"\nsdo-timeout-ms = 2000\n'
# MIT motors have no SYNC: their samples follow the wall clock (the vcan suite's rig too).
bus += 'drive-clock = "wall"\n' if mit else 'drive-clock = "sync-locked"\n'
if kind == "mit-fd":
    bus += "fd = true\ndata-bitrate = 5_000_000\nbit-rate-switch = true\n"
s = once(s, 'kind = "sim"\n', bus)
s = once(s, 'sim-mode = "paced"\n', "")
s = once(s, "loop-rate-hz = 1000", f"loop-rate-hz = {rate}\nreceive-deadline-fraction = 0.9\ncpu-affinity = [0]")
s = once(s, 'command-socket = "/dev/shm/rtobd-sim/control.sock"', f'command-socket = "{sock}"')
s = once(s, 'mode-at-start = "bilateral"', 'mode-at-start = "hold"')
cia = 'protocol = "cia402"\n'
assert s.count(cia) == 2, "two CiA 402 axes"
if kind == "cia402-compact":
    for n in (1, 2):
        s = once(s, f"node-id = {n}\n", f'node-id = {n}\npdo-mapping = "compact"\n')
elif mit:
    parts = s.split(cia)
    s = parts[0] + "".join(
        f'protocol = "mit-damiao"\nmit-reply-id = {0x10 + i:#x}\n' + p for i, p in enumerate(parts[1:], 1)
    )
    # A Damiao motor stops after 50 ms without a command (default); the VM can stall longer.
    s = s.replace("[axis.sim]\n", "[axis.sim]\ncommand-timeout-ms = 1000\n")
jump = 0.5 * 1000 / rate
s += (
    "\n[safety]\nfeedback-missing-cycles = 100\noverrun-storm-cycles = 1000000\n"
    "heartbeat-timeout-ms = 2000\nhost-heartbeat-ms = 50\ndrive-watchdog-ms = 1000\n"
    f"max-position-jump-rad = {jump}\n"
    f'[ipc]\nestimate-service = "{tag}/estimate"\nstatus-service = "{tag}/status"\n'
)
open(out, "w").write(s)
EOF
}

# vcan-sim's own keys: tests/vcan.rs's SIM_CLOCK (CiA 402: time locked to SYNC) and, for
# MIT motors (no SYNC: wall clock, coarser RK4 substeps to keep up in the VM), the keys of
# mit_damiao_axes_over_can_fd_with_brs. No truth service.
sim_keys() {
    if [[ "$1" == mit* ]]; then
        printf 'truth-service = ""\nclock = "wall"\nstep-us = 1000\nsubstep-us = 200.0\nrealtime-priority = 90\ncpu-affinity = [1]\n'
    else
        printf 'truth-service = ""\nclock = "sync-locked"\nfree-run-after-ms = 2000\nstep-us = 1000\nrealtime-priority = 90\ncpu-affinity = [1]\n'
    fi
}

field() { sed -n "s/^$1: \([0-9]*\).*/\1/p" <<<"$2"; }
alive() { kill -0 "$1" 2>/dev/null; }
# Wait (bounded) for `needle` in `file` while process `pid` lives.
wait_for() { # file needle pid seconds what
    local end=$((SECONDS + $4))
    until grep -q -- "$2" "$1" 2>/dev/null; do
        alive "$3" || { tail -n 30 "$1" >&2; die "$5 exited before saying \"$2\""; }
        [ "$SECONDS" -lt "$end" ] || { tail -n 30 "$1" >&2; die "$5: no \"$2\" within $4 s"; }
        sleep 0.2
    done
}
stop() { # pid seconds what: SIGTERM, then wait (bounded)
    local end=$((SECONDS + $2))
    kill -TERM "$1" 2>/dev/null || true
    while alive "$1"; do
        [ "$SECONDS" -lt "$end" ] || { kill -KILL "$1" 2>/dev/null || true; say "warning: $3 killed after $2 s"; }
        sleep 0.2
    done
    wait "$1" 2>/dev/null || true
    forget "$1"
}

rows=()
ids_rows=()
failures=()

run_one() { # kind short-name label
    local kind=$1 label=$3
    local dir=$work/$2 tag="rtobd-bus-frames-$$-$2"
    mkdir -p "$dir"
    local cfg=$dir/rtobd.toml sock=$dir/control.sock
    make_config "$kind" "$cfg" "$sock" "$tag"
    sim_keys "$kind" >"$dir/sim.toml"
    # What rtobd's arithmetic says of this very file.
    local report computed
    report=$("$bin/rtobd" check-config "$cfg" 2>"$dir/check.err") ||
        { cat "$dir/check.err" >&2; die "$label: check-config refused the configuration"; }
    computed=$(sed -n 's/^bus load by format: \([0-9]*\) classic frames .*, \([0-9]*\) CAN FD frames .*/\1 \2/p' <<<"$report")
    [ -n "$computed" ] || { echo "$report" >&2; die "$label: no frame count in check-config's report"; }
    local classic fdn
    read -r classic fdn <<<"$computed"
    local load
    load=$(sed -n 's/^bus: .* load \([0-9.]*\) % (\([0-9]*\) of \([0-9]*\) worst-case bits per cycle.*/\1 % (\2 of \3 bits)/p' <<<"$report")

    say "$label: vcan-sim, rtobd at $rate Hz, ${secs} s of hold ..."
    timeout -s INT $((secs + 600)) candump -L -d -r 8388608 vcan0 >"$dir/dump.log" 2>"$dir/candump.err" &
    local dump=$!
    pids+=("$dump")
    "$bin/vcan-sim" --interface vcan0 --robot "$cfg" --config "$dir/sim.toml" 2>"$dir/sim.log" >/dev/null &
    local sim=$!
    pids+=("$sim")
    wait_for "$dir/sim.log" "vcan-sim: " "$sim" 60 "vcan-sim"
    local t_boot=$SECONDS
    "$bin/rtobd" --config "$cfg" >"$dir/rtobd.out" 2>"$dir/rtobd.log" &
    local daemon=$!
    pids+=("$daemon")
    # Start-up (bring-up SDOs, enabling) takes 30 s and more in the emulated VM.
    wait_for "$dir/rtobd.log" "mode idle -> hold" "$daemon" 180 "rtobd"
    local ctl=("$bin/rtobctl" --socket "$sock")
    local before="" after status end=$((SECONDS + 60))
    until [ -n "$(field cycles "$before")" ]; do
        [ "$SECONDS" -lt "$end" ] || die "$label: no cycles in rtobctl stats: $before"
        sleep 0.2
        before=$("${ctl[@]}" stats 2>&1) || true
    done
    say "$label: holding after $((SECONDS - t_boot)) s of start-up; counting for ${secs} s"
    # The two stats calls, each bracketed by the clock (in the VM the loop's real-time
    # threads leave this shell little CPU: a call can take seconds). The frames are
    # counted between the calls (inner window), the cycles checked against the exchanges
    # in both the inner and the outer window (from the first call's start to the second's end).
    local ta0 tb0 ta1 tb1
    ta0=$(date +%s.%N)
    before=$("${ctl[@]}" stats) || die "$label: rtobctl stats failed: $before"
    tb0=$(date +%s.%N)
    sleep "$secs"
    ta1=$(date +%s.%N)
    after=$("${ctl[@]}" stats) || die "$label: rtobctl stats failed: $after"
    tb1=$(date +%s.%N)
    status=$("${ctl[@]}" status) || die "$label: rtobctl status failed: $status"
    local t_stop=$SECONDS
    stop "$daemon" 60 rtobd
    stop "$sim" 10 vcan-sim
    kill -INT "$dump" 2>/dev/null || true
    wait "$dump" 2>/dev/null || true
    forget "$dump"
    say "$label: stopped in $((SECONDS - t_stop)) s"
    grep -q "stopped: drives disabled" "$dir/rtobd.log" || failures+=("$label: rtobd did not report its safe stop")
    local faults="none"
    grep -q "faults: none" <<<"$status" || { faults=$(sed -n 's/^faults: //p' <<<"$status"); failures+=("$label: fault latched: $faults"); }
    local cycles=$(( $(field cycles "$after") - $(field cycles "$before") ))
    local overruns=$(( $(field overruns "$after") - $(field overruns "$before") ))
    local missed=$(( $(field "missed feedback" "$after") - $(field "missed feedback" "$before") ))
    # Every cycle the daemon ran, start-up to safe stop (its "cycle stopped cycle=N").
    local total_cycles
    total_cycles=$(sed 's/\x1b\[[0-9;]*m//g' "$dir/rtobd.log" | sed -n 's/.*cycle stopped cycle=\([0-9]*\).*/\1/p' | tail -n 1)
    [ -n "$total_cycles" ] || die "$label: no \"cycle stopped\" in rtobd's log"
    local drops
    drops=$(grep -c DROPCOUNT "$dir/dump.log" || true)
    [ "$drops" = 0 ] || failures+=("$label: candump reported dropped frames ($(grep DROPCOUNT "$dir/dump.log" | tail -n 1))")
    local marker=080
    [[ "$kind" == mit* ]] && marker=001
    # candump -L: "(sec.usec) vcan0 ID#DATA", FD "ID##FDATA" (F: flags nibble, 1 = BRS).
    # Ids that are not periodic at the cycle rate (decimal: awk has no hex constants):
    # NMT 0x000, EMCY 0x081-0x0FF (129-255), SDO 0x581-0x67F (1409-1663), heartbeats
    # 0x701-0x77F (1793-1919, the host's 0x77F among them).
    local counts
    counts=$(awk -v t0="$tb0" -v t1="$ta1" -v o0="$ta0" -v o1="$tb1" -v marker="$marker" '
        function hex(h,   v, i) {
            v = 0; h = toupper(h)
            for (i = 1; i <= length(h); i++) v = v * 16 + index("0123456789ABCDEF", substr(h, i, 1)) - 1
            return v
        }
        function periodic(h,   id) {
            id = hex(h)
            return !(id == 0 || (id >= 1793 && id <= 1919) || (id >= 129 && id <= 255) || (id >= 1409 && id <= 1663))
        }
        /^\(/ {
            split($3, a, "#")
            if (a[1] == marker) total++
            if (periodic(a[1])) total_frames++
            ts = substr($1, 2, length($1) - 2) + 0
            if (ts >= o0 && ts <= o1) { if (a[1] == marker) outer++; if (periodic(a[1])) outer_frames++ }
            if (ts < t0 || ts > t1) next
            if (periodic(a[1])) inner_frames++
            n++; T[n] = ts; I[n] = a[1]
            F[n] = (index($3, "##") > 0) ? 1 + (substr($3, length(a[1]) + 3, 1) ~ /[13579bdfBDF]/) : 0
            if (a[1] == marker) { inner++; if (!first) first = n; last = n }
        }
        END {
            if (!first || first == last) { print "none"; exit }
            for (i = first; i < last; i++) {
                c[I[i]]++; all++
                if (F[i] == 2) brs++
                if (F[i] >= 1) fd++
                id = hex(I[i])
                if (id == 0) nmt++
                else if (id >= 1793 && id <= 1919) hb++
                else if (id >= 129 && id <= 255) emcy++
                else if (id >= 1409 && id <= 1663) sdo++
            }
            printf "%d %d %d %d %d %d %d %d %.6f %.6f %d %d %d %d %d %d", c[marker], all, all - hb - emcy - sdo - nmt, hb, emcy, sdo + nmt, fd, brs, T[first], T[last], inner, outer, total, inner_frames, outer_frames, total_frames
            for (k in c) printf " %s=%d", k, c[k]
            print ""
        }' "$dir/dump.log")
    [ "$counts" != none ] || die "$label: no exchanges ($marker) on vcan0 in the window (candump: $(wc -l <"$dir/dump.log") lines)"
    local ex all periodic hb emcy sdo fd brs ta tb inner outer total inner_frames outer_frames total_frames rest
    read -r ex all periodic hb emcy sdo fd brs ta tb inner outer total inner_frames outer_frames total_frames rest <<<"$counts"
    local comp=$((classic + fdn))
    local per per_all agree
    per=$(awk -v p="$periodic" -v e="$ex" 'BEGIN { printf "%.3f", p / e }')
    per_all=$(awk -v p="$all" -v e="$ex" 'BEGIN { printf "%.3f", p / e }')
    agree=$(awk -v p="$per" -v c="$comp" 'BEGIN { d = p - c; if (d < 0) d = -d; print (d <= 0.01 * c) ? "yes" : "no" }')
    [ "$agree" = yes ] || failures+=("$label: $per periodic frames per exchange counted, $comp computed")
    if [ "$fdn" -gt 0 ] && [ "$brs" -ne "$periodic" ]; then
        failures+=("$label: $brs of $periodic periodic frames CAN FD with BRS, expected all")
    fi
    if [ "$fdn" -eq 0 ] && [ "$fd" -ne 0 ]; then
        failures+=("$label: $fd CAN FD frames on a classic configuration")
    fi
    # The stats' cycle count is that of the latest 10 Hz status sample: up to one status
    # period (rate/10 cycles) older than the call.
    local lag=$((rate / 10)) consistent=yes
    if [ "$cycles" -lt $((inner - lag)) ] || [ "$cycles" -gt $((outer + lag)) ]; then
        consistent=no
        failures+=("$label: rtobctl counted $cycles cycles, vcan0 carried $inner-$outer exchanges between the calls")
    fi
    [ "$total" = "$total_cycles" ] || failures+=("$label: $total exchanges on vcan0 over the whole run, rtobd ran $total_cycles cycles")
    local span per_cycle
    span=$(awk -v a="$ta" -v b="$tb" -v w0="$tb0" -v w1="$ta1" 'BEGIN { printf "%.1f s (%.1f s between the calls)", b - a, w1 - w0 }')
    # Periodic frames between the calls (inner) and from the first call's start to the
    # second's end (outer), over the cycles the stats counted between them.
    per_cycle=$(awk -v a="$inner_frames" -v b="$outer_frames" -v c="$cycles" 'BEGIN { printf "%.3f-%.3f", a / c, b / c }')
    local whole
    whole=$(awk -v f="$total_frames" -v c="$total_cycles" 'BEGIN { printf "%.3f", f / c }')
    local fdtxt="$fdn"
    [ "$fdn" -gt 0 ] && fdtxt="$fdn (counted: $brs FD with BRS)"
    rows+=("| $label | $span | $ex | $all = $periodic + $hb / $emcy / $sdo | $per ($per_all with the others) | $classic + $fdtxt = $comp | $agree | $cycles ($overruns overruns, $missed missed feedback) | $inner-$outer: $consistent | $per_cycle | $total / $total_cycles; $total_frames periodic frames, $whole per cycle | $load |")
    local kv k v list=""
    for kv in $rest; do
        k=${kv%=*}
        v=${kv#*=}
        list+="$(printf '0x%s: %d (%.3f)' "$k" "$v" "$(awk -v a="$v" -v b="$ex" 'BEGIN { print a / b }')"), "
    done
    ids_rows+=("| $label | ${list%, } |")
    say "$label: $ex exchanges, $periodic periodic frames ($per per exchange; computed $comp), faults $faults"
}

run_one cia402-standard std "CiA 402 standard, 2 axes, classic"
run_one cia402-compact cmp "CiA 402 compact, 2 axes, classic"
run_one mit-classic mit "MIT Damiao, 2 axes, classic"
run_one mit-fd fd "MIT Damiao, 2 axes, CAN FD with BRS"

echo "## Frames per cycle on vcan0: counted against rtobd's arithmetic"
echo
echo "Command: \`${RTOBD_BUS_FRAMES_COMMAND:-bench/bus_frames.sh $secs}\` ($(date -u +%Y-%m-%dT%H:%MZ), $mode: kernel $(uname -r), loop $rate Hz, ${secs} s of hold counted per configuration; commit $(git rev-parse --short HEAD 2>/dev/null || echo '?')$(git status --porcelain 2>/dev/null | grep -q . && echo ', with local changes'))."
echo
echo "Frames: \`candump -L -d -r 8388608 vcan0\`, from before vcan-sim starts to after rtobd stops. Counted from the first exchange to the last (exclusive) between two \`rtobctl stats\` calls ${secs} s apart, once the daemon holds; an exchange is a SYNC (0x080, CiA 402) or a command of motor 1 (0x001, MIT), one per cycle the daemon runs. Periodic: every frame but NMT 0x000, EMCY 0x081-0x0FF, SDO 0x581-0x67F and heartbeats 0x701-0x77F (the host's is 0x77F), which check-config does not count. Computed: the frames per cycle \`rtobd check-config\` counts for the same file (\`bus load by format: N classic frames, M CAN FD frames\`). rtobctl's cycles are those of its latest 10 Hz status sample, and each call can take seconds in the VM: they are checked against the exchanges between the calls (inner: from the first's end to the second's start; outer: from the first's start to the second's end) within one status period; whole run: exchanges on vcan0 against the cycles rtobd reports at its stop (\`cycle stopped cycle=N\`)."
echo
echo "| configuration | counted span | exchanges | frames = periodic + heartbeat / EMCY / SDO+NMT | periodic frames per exchange, counted | computed (check-config) | agree | cycles between the stats calls (rtobctl) | exchanges between the calls, inner-outer: consistent | periodic frames per rtobctl cycle, inner-outer | whole run, start-up to safe stop: exchanges / cycles (rtobd); periodic frames per cycle | worst-case load at $rate Hz (check-config) |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
printf '%s\n' "${rows[@]}"
echo
echo "Frames by id in the window (count, per exchange):"
echo
echo "| configuration | id: count (per exchange) |"
echo "|---|---|"
printf '%s\n' "${ids_rows[@]}"
echo
say "done in $((SECONDS - t_start)) s inside vcan-run ($mode)"
if [ ${#failures[@]} -gt 0 ]; then
    printf 'bus_frames: FAILED: %s\n' "${failures[@]}" >&2
    exit 1
fi

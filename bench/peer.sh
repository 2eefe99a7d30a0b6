#!/usr/bin/env bash
# A peer, measured in the same run: a minimal C loop (bench/peer/loop.c) doing rtobd's
# SocketCAN exchange (SYNC out, each axis's TPDO1 + TPDO2 in, its RPDO1 out) against the
# same responder: vcan-sim simulating config/sim.toml's two CiA 402 drives on vcan0.
# Inside scripts/vcan-run.sh (a QEMU VM where the kernel has no vcan; natively where it
# has), blocks alternate: rtobd for N s, the C loop for N s, again (2 pairs by default);
# both at 1 kHz, SCHED_FIFO 80 on CPU 0, vcan-sim at SCHED_FIFO 90 on CPU 1. Prints their
# wake-up latency and per-cycle time and the ratio rtobd / C (in the emulated VM only the
# ratio means anything).
#
# Usage: bench/peer.sh [seconds]   (default 30 per block). Markdown on stdout, progress
# on stderr; exits non-zero when the responder does not answer or rtobd does not start.
# Environment: RTOBD_PEER_BLOCKS (pairs of blocks, default 2), RTOBD_PEER_RATE_HZ (both
# loops' rate, default 1000; 250/500/2000/4000/10000), RTOBD_PEER_LOGS=DIR (keep the
# run's logs and configurations in DIR, which must be outside /tmp in the VM).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

say() { echo "peer: $*" >&2; }
die() { echo "peer: error: $*" >&2; exit 1; }

prio=80    # both loops (rtobd's default realtime-priority)
loop_cpu=0 # both loops
sim_cpu=1  # vcan-sim, at SCHED_FIFO 90 (tests/vcan.rs SIM_CLOCK)
window=0.9 # receive window after the SYNC, fraction of the period (the vcan suite's)
# Both loops' supervision (rtobd's keys; the C loop writes the same objects): the host
# heartbeat of the shipped files; watchdogs long enough for the emulated VM's stalls. The
# drives produce a heartbeat every heartbeat-timeout / 3 (rtobd's rule).
host_hb_ms=50
hb_timeout_ms=3000
watchdog_ms=3000
nodes=1,2
inc_per_rev=1003846 # config/sim.toml

# ---- inside the vcan run (VM or native): the measurement --------------------------------
if [ "${1:-}" = --in-vcan ]; then
    secs=$2 work=$3 blocks=$4 rate_hz=$5
    results=$work/results.txt
    # The guest's own /tmp (RAM in the VM) for the binaries, configurations and logs: a
    # binary paged in over the VM's 9p root took rtobctl tens of seconds to start. The
    # sockets and shared memory on /dev/shm (the socket's directory: at most 56 bytes).
    gw=$(mktemp -d)
    shm=$(mktemp -d /dev/shm/rtobd-peer.XXXXXX)
    pids=()
    # shellcheck disable=SC2317  # invoked by the EXIT trap
    cleanup() {
        local p
        for p in "${pids[@]}"; do
            if kill -0 "$p" 2>/dev/null; then
                kill -TERM "$p" 2>/dev/null || true
                for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
                kill -KILL "$p" 2>/dev/null || true
            fi
        done
        if [ -n "${RTOBD_PEER_LOGS:-}" ]; then
            if mkdir -p "$RTOBD_PEER_LOGS"; then
                cp "$gw"/*.log "$gw"/*.out "$gw"/*.toml "$RTOBD_PEER_LOGS"/ 2>/dev/null || true
            fi
        fi
        rm -rf "$gw" "$shm"
    }
    trap cleanup EXIT
    strip_ansi() { sed 's/\x1b\[[0-9;]*m//g' "$@"; }
    tail_log() { echo "--- $1 (last 30 lines) ---" >&2; strip_ansi "$1" | tail -n 30 >&2; }
    now_ms() { echo $(($(date +%s%N) / 1000000)); }
    [ "$(nproc)" -ge 2 ] || die "needs 2 CPUs (loops on CPU $loop_cpu, vcan-sim on CPU $sim_cpu); this has $(nproc)"
    cp "$work"/bin/* "$gw"/
    rtobd=$gw/rtobd rtobctl=$gw/rtobctl sim=$gw/vcan-sim loop=$gw/loop

    # The robot, as tests/vcan.rs's daemon-over-vcan tests make it from config/sim.toml
    # (its disturbances and hand removed, on vcan0, in hold), with two differences:
    # - drive-clock "wall" (vcan-sim on the wall clock too): the receive window is then
    #   the configured fraction of the period, as in the C loop ("sync-locked" waits up
    #   to 250 ms for every answer);
    # - no gravity (the links' masses and the identified gravity amplitude 0): in the
    #   emulated VM neither loop keeps its rate, and a joint on the wall clock then falls
    #   faster than a starved loop holds it (rtobd latched "position jump, velocity limit"
    #   0.3 s into hold in a trial run). The per-cycle work is the same: rtobd still
    #   evaluates its gravity model (amplitude 0), the C loop its PD hold.
    template=$gw/rtobd.toml.in
    grep -Ev '^(disturbance|hand) = ' "$root/config/sim.toml" |
        grep -v '^sim-mode = "paced"$' |
        sed -e 's|^kind = "sim"$|kind = "socketcan"\ninterface = "vcan0"\nsdo-timeout-ms = 2000\ndrive-clock = "wall"|' \
            -e "s|^loop-rate-hz = 1000\$|loop-rate-hz = $rate_hz\nrealtime-priority = $prio\ncpu-affinity = [$loop_cpu]\nreceive-deadline-fraction = $window|" \
            -e 's|^command-socket = .*|command-socket = "@SOCKET@"|' \
            -e 's|^mode-at-start = "bilateral"$|mode-at-start = "hold"|' \
            -e 's|^gravity = { amplitude-motor-nm = [0-9.e-]*,|gravity = { amplitude-motor-nm = 0.0,|' \
            -e 's|^link-shaft-mass-kg = .*|link-shaft-mass-kg = 0.0|' \
            -e 's|^link-load-mass-kg = .*|link-load-mass-kg = 0.0|' >"$template"
    cat >>"$template" <<EOF

[safety]
feedback-missing-cycles = 100
overrun-storm-cycles = 1000000
heartbeat-timeout-ms = $hb_timeout_ms
host-heartbeat-ms = $host_hb_ms
drive-watchdog-ms = $watchdog_ms

[ipc]
estimate-service = "@SERVICE@/estimate"
status-service = "@SERVICE@/status"
EOF
    for key in 'kind = "socketcan"' 'drive-clock = "wall"' "loop-rate-hz = $rate_hz" \
        "cpu-affinity = \[$loop_cpu\]" 'command-socket = "@SOCKET@"' 'mode-at-start = "hold"'; do
        [ "$(grep -c "^$key" "$template")" = 1 ] || die "config/sim.toml changed: cannot make the vcan robot ($key)"
    done
    for key in 'gravity = { amplitude-motor-nm = 0.0,' 'link-shaft-mass-kg = 0.0' 'link-load-mass-kg = 0.0'; do
        [ "$(grep -c "^$key" "$template")" = 2 ] || die "config/sim.toml changed: cannot take gravity out ($key)"
    done
    ! grep -Eq '^(disturbance|hand|sim-mode) = ' "$template" || die "config/sim.toml changed: disturbances left"
    robot() { sed -e "s|@SOCKET@|$1|" -e "s|@SERVICE@|$2|" "$template"; }
    robot "$shm/check/control.sock" "peer-check" >"$gw/robot.toml"
    "$rtobd" check-config "$gw/robot.toml" >"$gw/check-config.out" 2>&1 ||
        { cat "$gw/check-config.out" >&2; die "rtobd check-config refused the robot"; }

    # The responder: one vcan-sim for the whole run, simulating the same robot.
    cat >"$gw/vcan-sim.toml" <<EOF
truth-service = ""
clock = "wall"
step-us = 1000
realtime-priority = 90
cpu-affinity = [$sim_cpu]
EOF
    "$sim" --robot "$gw/robot.toml" --interface vcan0 --config "$gw/vcan-sim.toml" >/dev/null 2>"$gw/vcan-sim.log" &
    sim_pid=$!
    pids+=("$sim_pid")
    for _ in $(seq 600); do
        grep -q '^vcan-sim: .*drive' "$gw/vcan-sim.log" && break
        kill -0 "$sim_pid" 2>/dev/null || { tail_log "$gw/vcan-sim.log"; die "vcan-sim did not start"; }
        sleep 0.1
    done
    grep -q '^vcan-sim: .*drive' "$gw/vcan-sim.log" || { tail_log "$gw/vcan-sim.log"; die "vcan-sim not ready within 60 s"; }
    ! grep -q 'warning: .*refused' "$gw/vcan-sim.log" ||
        { tail_log "$gw/vcan-sim.log"; die "vcan-sim: real-time scheduling refused"; }
    say "responder up: $(head -n 1 "$gw/vcan-sim.log" | sed 's/^vcan-sim: //')"
    # rtobd's full histograms (for p99.9), where the binary can write them at its stop.
    histogram_flag=0
    if "$rtobd" --help 2>/dev/null | grep -q -- '--latency-histogram'; then histogram_flag=1; fi
    echo "where mode=${RTOBD_VCAN_MODE:-?} kernel=$(uname -r) cpus=$(nproc)" >"$results"

    # The p99.9 (us, upper bucket edge, capped at $3) of kind $2 in an rtobd
    # --latency-histogram file ("kind lower_us upper_us count" per non-empty bucket).
    file_p999() {
        awk -v k="$2" -v cap="$3" '
            $1 == k { hi[n] = $3; c[n] = $4; tot += $4; n++ }
            END {
                if (tot == 0) { print "n/a"; exit }
                r = int(tot * 999 / 1000); if (r < tot * 999 / 1000) r++; if (r < 1) r = 1
                for (i = 0; i < n; i++) { s += c[i]; if (s >= r) { v = hi[i]; break } }
                if (v > cap + 0) v = cap
                printf "%.1f", v
            }' "$1"
    }
    field() { sed -n "s/^$1: \([0-9]*\).*/\1/p" <<<"$2"; }
    frames_of() { sed -n 's/^bus [^:]*: frames sent \([0-9]*\) received \([0-9]*\),.*/\1 \2/p' <<<"$1"; }

    # The wire, seen by a third socket (candump, kernel receive stamps; vcan delivers a
    # frame to every socket while its sender writes it): per SYNC, the responder's time to
    # its 4th TPDO and the loop's from that 4th TPDO to its first RPDO (its own work
    # between the feedback and the commands), in the same way for both loops.
    candump_ok=0
    if command -v candump >/dev/null; then candump_ok=1; fi
    wire_start() { # $1: dump file; sets wire_pid
        wire_pid=""
        [ "$candump_ok" = 1 ] || return 0
        candump -t a vcan0 >"$1" 2>/dev/null &
        wire_pid=$!
        pids+=("$wire_pid")
    }
    wire_stop() { # $1: dump file; sets wire to "wire_syncs=... wire_resp_p50_us=... wire_own_p50_us=... wire_own_p99_us=..."
        wire="wire_syncs=0 wire_resp_p50_us=n/a wire_own_p50_us=n/a wire_own_p99_us=n/a"
        [ -n "$wire_pid" ] || return 0
        # In this shell (not a $(...) subshell), so that candump is waited for and its
        # output complete.
        kill -TERM "$wire_pid" 2>/dev/null || true
        wait "$wire_pid" 2>/dev/null || true
        local q
        # shellcheck disable=SC2016  # awk programs
        q='{ a[n++] = $1 } END { if (!n) { print "n/a"; exit } r = int(p * n); if (r >= n) r = n - 1; printf "%.0f", a[r] }'
        awk -v resp="$1.resp" -v own="$1.own" '
            { t = substr($1, 2, length($1) - 2) + 0; id = $3 }
            # A SYNC counts when it and the one before were answered in full (4 different
            # TPDOs) before the loop commanded: no late answer can be taken for its own.
            id == "080" {
                ok = s && r && nt == 4 && length(seen) == 15
                if (ok && prev_ok) { printf "%.1f\n", (lt - s) * 1e6 > resp; printf "%.1f\n", (r - lt) * 1e6 > own }
                prev_ok = ok; s = t; nt = 0; r = 0; seen = ""; next
            }
            !s || r { next }
            id == "181" || id == "182" || id == "281" || id == "282" {
                if (index(seen, id) == 0) seen = seen (seen == "" ? "" : ",") id
                nt++; lt = t; next
            }
            id == "201" || id == "202" { r = t }' "$1"
        touch "$1.resp" "$1.own"
        wire="wire_syncs=$(wc -l <"$1.own") wire_resp_p50_us=$(sort -n "$1.resp" | awk -v p=0.5 "$q")"
        wire="$wire wire_own_p50_us=$(sort -n "$1.own" | awk -v p=0.5 "$q")"
        wire="$wire wire_own_p99_us=$(sort -n "$1.own" | awk -v p=0.99 "$q")"
        rm -f "$1" "$1.resp" "$1.own"
    }

    run_rtobd() {
        local b=$1 dir=$shm/b$1 log=$gw/rtobd-$1.log hist=$gw/rtobd-$1.hist cfg=$gw/rtobd-$1.toml
        local before="" after status pid rc t0 t_before t_after wire extra=()
        robot "$dir/control.sock" "peer-$$-$b" >"$cfg"
        if [ "$histogram_flag" = 1 ]; then extra=(--latency-histogram "$hist"); fi
        say "block $b: rtobd, ${secs} s (after its start-up and enabling) ..."
        t0=$SECONDS
        "$rtobd" --config "$cfg" "${extra[@]}" >/dev/null 2>"$log" &
        pid=$!
        pids+=("$pid")
        # Started once both drives are enabled and the start mode is on.
        while ! strip_ansi "$log" | grep -q 'mode idle -> hold'; do
            kill -0 "$pid" 2>/dev/null || { tail_log "$log"; die "rtobd did not start (exited)"; }
            [ $((SECONDS - t0)) -lt 240 ] || { tail_log "$log"; die "rtobd did not start within 240 s"; }
            sleep 0.2
        done
        for _ in $(seq 100); do
            if before=$("$rtobctl" --socket "$dir/control.sock" stats 2>/dev/null) &&
                grep -q '^cycles:' <<<"$before"; then
                break
            fi
            before=""
            sleep 0.2
        done
        t_before=$(now_ms)
        [ -n "$before" ] || { tail_log "$log"; die "rtobctl stats: no answer from rtobd"; }
        say "block $b: rtobd running (start-up took $((SECONDS - t0)) s)"
        wire_start "$gw/wire-rtobd-$b.txt"
        sleep "$secs"
        after=$("$rtobctl" --socket "$dir/control.sock" stats) || die "rtobctl stats failed"
        t_after=$(now_ms)
        wire_stop "$gw/wire-rtobd-$b.txt"
        status=$("$rtobctl" --socket "$dir/control.sock" status) || die "rtobctl status failed"
        kill -TERM "$pid" 2>/dev/null || true
        rc=0
        wait "$pid" || rc=$?
        [ "$rc" = 0 ] || { tail_log "$log"; die "rtobd exited $rc after SIGTERM"; }
        strip_ansi "$log" | grep -q 'stopped: drives disabled' || { tail_log "$log"; die "rtobd did not stop cleanly"; }
        local wake comp cyc b_sent b_recv a_sent a_recv faults w999=n/a c999=n/a
        read -r -a wake < <(sed -n 's/^wake-up latency us: p50 \([0-9.]*\) p90 \([0-9.]*\) p99 \([0-9.]*\) max \([0-9.]*\)$/\1 \2 \3 \4/p' <<<"$after")
        read -r -a comp < <(sed -n 's/^compute time us: p50 \([0-9.]*\) p99 \([0-9.]*\) max \([0-9.]*\)$/\1 \2 \3/p' <<<"$after")
        if [ "${#wake[@]}" != 4 ] || [ "${#comp[@]}" != 3 ]; then
            echo "$after" >&2
            die "cannot read rtobctl stats"
        fi
        read -r b_sent b_recv < <(frames_of "$before")
        read -r a_sent a_recv < <(frames_of "$after")
        cyc=$(($(field cycles "$after") - $(field cycles "$before")))
        [ "$cyc" -gt 0 ] || die "rtobd's loop did not advance"
        faults=$(sed -n 's/^faults: //p' <<<"$status" | tr ' ' '_')
        if [ "$histogram_flag" = 1 ] && [ -s "$hist" ]; then
            w999=$(file_p999 "$hist" wake "${wake[3]}")
            c999=$(file_p999 "$hist" compute "${comp[2]}")
        fi
        echo "loop=rtobd block=$b cycles=$cyc elapsed_ms=$((t_after - t_before))" \
            "overruns=$(($(field overruns "$after") - $(field overruns "$before")))" \
            "no_feedback_axis_cycles=$(($(field 'missed feedback' "$after") - $(field 'missed feedback' "$before")))" \
            "frames_out=$((a_sent - b_sent)) frames_in=$((a_recv - b_recv))" \
            "wake_p50_us=${wake[0]} wake_p99_us=${wake[2]} wake_p999_us=$w999 wake_max_us=${wake[3]}" \
            "ovh_p50_us=${comp[0]} ovh_p99_us=${comp[1]} ovh_p999_us=$c999 ovh_max_us=${comp[2]}" \
            "faults=${faults:-?} $wire" >>"$results"
        say "block $b: rtobd: $cyc cycles, wake-up p50 ${wake[0]} us, per-cycle p50 ${comp[0]} us, faults ${faults:-?}"
    }

    run_c() {
        local b=$1 out=$gw/c-$1.out log=$gw/c-$1.log rc=0 line wire
        say "block $b: C loop, ${secs} s (after its bring-up; enabling included) ..."
        # Its bring-up is bounded by its SDO and boot-up timeouts; timeout is a backstop.
        local args=(-i vcan0 -n "$nodes" -r "$rate_hz" -p "$prio" -c "$loop_cpu" -d "$secs" -w "$window"
            -H "$host_hb_ms" -b $((hb_timeout_ms / 3)) -W "$watchdog_ms" -k "$inc_per_rev" -s 2000 -B 10000)
        [ "$b" != 1 ] || echo "c_args ${args[*]}" >>"$results"
        wire_start "$gw/wire-c-$b.txt"
        timeout --signal=TERM --kill-after=10 $((secs + 300)) "$loop" "${args[@]}" >"$out" 2>"$log" || rc=$?
        wire_stop "$gw/wire-c-$b.txt"
        if [ "$rc" != 0 ]; then
            tail_log "$log"
            [ "$rc" != 3 ] || die "the C loop: the responder did not answer (exit 3)"
            die "the C loop exited $rc"
        fi
        line=$(sed -n 's/^peer-loop: //p' "$out")
        [ -n "$line" ] || { tail_log "$log"; die "the C loop printed no result"; }
        echo "loop=c block=$b elapsed_ms=$((secs * 1000)) $line $wire" >>"$results"
        say "block $b: C loop: $(awk '{ for (i = 1; i <= NF; i++) if ($i ~ /^(cycles|wake_p50_us|ovh_p50_us)=/) printf "%s ", $i }' <<<"$line")"
    }

    for b in $(seq "$blocks"); do
        run_rtobd "$b"
        run_c "$b"
    done
    kill -0 "$sim_pid" 2>/dev/null || { tail_log "$gw/vcan-sim.log"; die "vcan-sim died during the run"; }
    echo "sim_behind_warnings=$(grep -c 'behind real time' "$gw/vcan-sim.log" || true)" >>"$results"
    exit 0
fi

# ---- on the host: build, measure in the vcan environment, print ------------------------
secs=${1:-30}
blocks=${RTOBD_PEER_BLOCKS:-2}
rate_hz=${RTOBD_PEER_RATE_HZ:-1000}
if ! [[ "$secs" =~ ^[0-9]+$ ]] || [ "$secs" -lt 2 ]; then die "seconds: a whole number >= 2, not '$secs'"; fi
if ! [[ "$blocks" =~ ^[0-9]+$ ]] || [ "$blocks" -lt 1 ]; then
    die "RTOBD_PEER_BLOCKS: a whole number >= 1, not '$blocks'"
fi
case "$rate_hz" in 250 | 500 | 1000 | 2000 | 4000 | 10000) ;; *) die "RTOBD_PEER_RATE_HZ: one of rtobd's rates 250, 500, 1000, 2000, 4000, 10000, not '$rate_hz'" ;; esac
command -v gcc >/dev/null || die "gcc not found (apt-get install gcc)"
for bin in rtobd rtobctl vcan-sim; do
    if [ ! -x "target/release/$bin" ]; then
        say "building the release binaries ..."
        cargo build --release --quiet --bins -p rtobd -p vcan-sim
        break
    fi
done
# On the filesystem the VM shares (its /tmp is its own).
mkdir -p target
work=$(mktemp -d "$root/target/bench-peer.XXXXXX")
trap 'rm -rf "$work"' EXIT
mkdir "$work/bin"
gcc -std=c99 -O2 -Wall -Wextra -Werror -o "$work/bin/loop" bench/peer/loop.c
# Copies, so that a rebuild during the run cannot change the binaries between blocks;
# stripped (symbols only), so that the VM pages in less.
for bin in rtobd rtobctl vcan-sim; do
    strip -o "$work/bin/$bin" "target/release/$bin" 2>/dev/null || cp "target/release/$bin" "$work/bin/$bin"
done
built=$(date -u -r target/release/rtobd +%Y-%m-%dT%H:%MZ)
head=$(TZ=UTC git log -1 --format='%h of %cd' --date=format-local:%Y-%m-%dT%H:%MZ 2>/dev/null || echo '?')
git diff --quiet HEAD -- src core vcan-sim 2>/dev/null || head="$head, with uncommitted changes in src, core or vcan-sim"
say "C loop built; $blocks x (rtobd ${secs} s, C loop ${secs} s) at ${rate_hz} Hz in scripts/vcan-run.sh ..."
# How busy the host was with other work meanwhile: all CPU time (/proc/stat) minus this
# script's children's (the VM's included).
cpu_ticks() { awk '/^cpu / { print $2 + $3 + $4 + $5 + $6 + $7 + $8 + $9, $5 + $6; exit }' /proc/stat; }
children_ticks() { # sets ticks: user + system time of the reaped children, in clock ticks
    times >"$work/times" # in this shell: a subshell (pipe, $(...)) has no children of its own
    ticks=$(awk -v hz="$(getconf CLK_TCK)" 'NR == 2 {
        for (i = 1; i <= 2; i++) { split($i, a, "m"); sub("s", "", a[2]); t += a[1] * 60 + a[2] }
        printf "%.0f", t * hz }' "$work/times")
}
read -r total0 idle0 < <(cpu_ticks)
children_ticks
ours0=$ticks
load0=$(cut -d' ' -f1 /proc/loadavg)
t0=$SECONDS
rc=0
scripts/vcan-run.sh bench/peer.sh --in-vcan "$secs" "$work" "$blocks" "$rate_hz" || rc=$?
[ "$rc" = 0 ] || die "the measurement failed (exit $rc)"
read -r total1 idle1 < <(cpu_ticks)
children_ticks
ours1=$ticks
load1=$(cut -d' ' -f1 /proc/loadavg)
others=$(awk -v t=$((total1 - total0)) -v i=$((idle1 - idle0)) -v o=$((ours1 - ours0)) \
    'BEGIN { x = t ? 100 * (t - i - o) / t : 0; printf "%.0f", x < 0 ? 0 : x }')
say "measured in $((SECONDS - t0)) s; other processes used $others % of the host's CPU time meanwhile"

results=$work/results.txt
[ "$(grep -c '^loop=' "$results")" = $((2 * blocks)) ] || die "incomplete results"
read -r mode kernel cpus < <(sed -n 's/^where mode=\([^ ]*\) kernel=\([^ ]*\) cpus=\([0-9]*\)$/\1 \2 \3/p' "$results")
case "$mode" in
vm) where="in the VM (QEMU without KVM, kernel $kernel, $cpus vCPUs) on a host with $(nproc) CPUs" ;;
*) where="natively (kernel $kernel, $cpus CPUs)" ;;
esac
c_args=$(sed -n 's/^c_args //p' "$results")
cmd="bench/peer.sh $secs"
[ "$rate_hz" = 1000 ] || cmd="RTOBD_PEER_RATE_HZ=$rate_hz $cmd"
[ "$blocks" = 2 ] || cmd="RTOBD_PEER_BLOCKS=$blocks $cmd"
period_us=$((1000000 / rate_hz))
if [ "$mode" = vm ]; then
    caveat="In the emulated VM (QEMU without KVM, 10-50x slower than the host; its clock source
is the emulated HPET, so every clock read is a system call) neither loop may hold ${rate_hz} Hz
against a responder that needs about a millisecond to answer: then many cycles overrun, a
late wake-up is mostly the previous cycle's overrun, and most of a cycle is waiting for
answers. The ratios say how much longer rtobd's cycle is than the minimal one in this VM,
not what either costs on hardware; the wire table's loop column is the closest to each
loop's own work."
else
    caveat="Natively, the ratios compare the two loops on this machine's kernel and vcan; vcan
has no bit timing, so the exchange is faster than on a 1 Mbit/s bus."
fi

cat <<EOF
## A peer: a minimal C loop against rtobd over vcan

\`$cmd\` ($(date -u +%Y-%m-%dT%H:%MZ), through \`scripts/vcan-run.sh\`, $where;
other processes used $others % of the host's CPU time during the run, load average $load0 before, $load1 after).
One run, one responder, $blocks block$([ "$blocks" = 1 ] || echo s) of each loop alternating (rtobd, C, rtobd, C, ...), ${secs} s of
cycles each. The responder: \`vcan-sim\` simulating config/sim.toml's two CiA 402 drives
(nodes 1 and 2; no disturbances, hand or gravity) on vcan0, wall clock, SCHED_FIFO 90 on
CPU $sim_cpu. rtobd: that robot over vcan0 in hold (tests/vcan.rs's daemon robot with
\`drive-clock = "wall"\`, \`loop-rate-hz = $rate_hz\`, \`realtime-priority = $prio\`, \`cpu-affinity = [$loop_cpu]\`,
\`receive-deadline-fraction = $window\`, \`heartbeat-timeout-ms = $hb_timeout_ms\`, \`host-heartbeat-ms = $host_hb_ms\`,
\`drive-watchdog-ms = $watchdog_ms\`; \`target/release/rtobd\` of $built, HEAD $head). The C loop: \`loop $c_args\`.

Each loop's own stamps (wake-up latency: stamp on waking - deadline; per-cycle time: stamp
on waking to the end of sending; rtobd's from \`rtobctl stats\`):

| loop | cycles | cycles/s | overruns | wake-up p50 us | wake-up p99 us | wake-up p99.9 us | wake-up max us | per-cycle p50 us | per-cycle p99 us | per-cycle max us | missed feedback (axis-cycles) | frames out / in per cycle |
|---|---|---|---|---|---|---|---|---|---|---|---|---|
EOF
awk -v axes=2 -v wire_out="$work/wire.md" '
    function v(k,   i) { for (i = 1; i <= NF; i++) if (index($i, k "=") == 1) return substr($i, length(k) + 2); return "" }
    function f1(x) { return x == "" || x == "n/a" ? "n/a" : sprintf("%.1f", x) }
    function f0(x) { return x == "" || x == "n/a" ? "n/a" : sprintf("%.0f", x) }
    function ratio(a, b) { return (a == "" || b == "" || a == "n/a" || b == "n/a" || b + 0 == 0) ? "n/a" : sprintf("%.2f", a / b) }
    function mean(l, k) { return NA[l, k] || !n[l] ? "n/a" : S[l, k] / n[l] }
    function row(name, c, ms, o, w50, w99, w999, wmax, o50, o99, omax, nofb, fo, fi) {
        printf "| %s | %d | %.0f | %d (%.0f %%) | %s | %s | %s | %s | %s | %s | %s | %d (%.1f %%) | %.2f / %.2f |\n",
            name, c, c * 1000 / ms, o, 100 * o / c, f1(w50), f1(w99), f1(w999), f1(wmax),
            f1(o50), f1(o99), f1(omax), nofb, 100 * nofb / (axes * c), fo / c, fi / c
    }
    function wrow(name, syncs, resp, own50, own99) {
        printf "| %s | %d | %s | %s | %s |\n", name, syncs, f0(resp), f0(own50), f0(own99) > wire_out
    }
    BEGIN { nk = split("wake_p50_us wake_p99_us wake_p999_us ovh_p50_us ovh_p99_us wire_resp_p50_us wire_own_p50_us wire_own_p99_us", ks, " ") }
    /^loop=/ {
        l = v("loop"); n[l]++; c = v("cycles"); name = (l == "rtobd" ? "rtobd" : "C loop") ", block " v("block")
        C[l] += c; MS[l] += v("elapsed_ms"); O[l] += v("overruns"); NFB[l] += v("no_feedback_axis_cycles")
        FO[l] += v("frames_out"); FI[l] += v("frames_in"); WS[l] += v("wire_syncs")
        for (j = 1; j <= nk; j++) { x = v(ks[j]); if (x == "n/a" || x == "") NA[l, ks[j]] = 1; else S[l, ks[j]] += x }
        if (v("wake_max_us") + 0 > WM[l]) WM[l] = v("wake_max_us") + 0
        if (v("ovh_max_us") + 0 > OM[l]) OM[l] = v("ovh_max_us") + 0
        row(name, c, v("elapsed_ms"), v("overruns"), v("wake_p50_us"), v("wake_p99_us"), v("wake_p999_us"), v("wake_max_us"),
            v("ovh_p50_us"), v("ovh_p99_us"), v("ovh_max_us"), v("no_feedback_axis_cycles"), v("frames_out"), v("frames_in"))
        wrow(name, v("wire_syncs"), v("wire_resp_p50_us"), v("wire_own_p50_us"), v("wire_own_p99_us"))
        if (l == "rtobd") faults = faults (faults == "" ? "" : ", ") v("faults")
        else { mf += v("missed_frames"); lf += v("late_frames"); te += v("tpdo_expected"); dr += v("dropouts"); em += v("emcy"); en = en (en == "" ? "" : ", ") v("enabled_after_cycles") }
        next
    }
    /^sim_behind_warnings=/ { behind = substr($0, 21) }
    END {
        for (li = 1; li <= 2; li++) {
            l = li == 1 ? "rtobd" : "c"; name = "**" (l == "rtobd" ? "rtobd" : "C loop") "**, all blocks"
            row(name, C[l], MS[l], O[l], mean(l, "wake_p50_us"), mean(l, "wake_p99_us"), mean(l, "wake_p999_us"), WM[l],
                mean(l, "ovh_p50_us"), mean(l, "ovh_p99_us"), OM[l], NFB[l], FO[l], FI[l])
            wrow(name, WS[l], mean(l, "wire_resp_p50_us"), mean(l, "wire_own_p50_us"), mean(l, "wire_own_p99_us"))
        }
        r = "rtobd"; c = "c"
        printf "| **ratio rtobd / C** | | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s / %s |\n",
            ratio(C[r] / MS[r], C[c] / MS[c]), ratio(O[r] / C[r], O[c] / C[c]),
            ratio(mean(r, "wake_p50_us"), mean(c, "wake_p50_us")), ratio(mean(r, "wake_p99_us"), mean(c, "wake_p99_us")),
            ratio(mean(r, "wake_p999_us"), mean(c, "wake_p999_us")), ratio(WM[r], WM[c]),
            ratio(mean(r, "ovh_p50_us"), mean(c, "ovh_p50_us")), ratio(mean(r, "ovh_p99_us"), mean(c, "ovh_p99_us")),
            ratio(OM[r], OM[c]), ratio(NFB[r] / C[r], NFB[c] / C[c]),
            ratio(FO[r] / C[r], FO[c] / C[c]), ratio(FI[r] / C[r], FI[c] / C[c])
        printf "| **ratio rtobd / C** | | %s | %s | %s |\n", ratio(mean(r, "wire_resp_p50_us"), mean(c, "wire_resp_p50_us")),
            ratio(mean(r, "wire_own_p50_us"), mean(c, "wire_own_p50_us")), ratio(mean(r, "wire_own_p99_us"), mean(c, "wire_own_p99_us")) > wire_out
        printf "\nAll blocks: quantiles are the mean of the blocks'\''; max, the largest. Per-cycle time at the median, rtobd minus C: %+.0f us.\n",
            mean(r, "ovh_p50_us") - mean(c, "ovh_p50_us")
        printf "rtobd'\''s faults at the end of each block: %s. C loop: %d of %d expected TPDOs not in their receive window (%d read late, at the next cycle, and used as the previous SYNC'\''s, as rtobd does), %d drive drop-outs, %d EMCY; drives enabled after %s cycles. vcan-sim fell behind real time: %s warnings (at most one a second).\n",
            faults, mf, te, lf, dr, em, en, behind
    }' "$results"

cat <<EOF

On the wire, the same for both loops: a third socket on vcan0 (\`candump -t a\`, the kernel's
receive stamps; vcan hands a frame to every socket while its sender writes it) during each
block. Per SYNC answered in full before the loop commanded, and after a SYNC answered so
(no late answer taken for its own): the responder's time from the SYNC to the 4th TPDO,
and the loop's own work from that 4th TPDO to its first RPDO (waking on the frame, reading,
decoding, estimating and controlling, the first write):

| loop | SYNCs counted | responder: SYNC -> 4th TPDO p50 us | loop: 4th TPDO -> 1st RPDO p50 us | p99 us |
|---|---|---|---|---|
EOF
cat "$work/wire.md"

cat <<EOF

**What each loop does per cycle** (2 CiA 402 axes, standard PDO mapping):

- Both: \`clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)\` to the next deadline of an absolute
  grid and a CLOCK_MONOTONIC stamp (a wake a period or more late counts as an overrun, and
  the missed periods are skipped, never caught up); the frames already queued (answers that
  missed the previous window) are read and used as the previous SYNC's samples; out: SYNC
  (0x080, 0 bytes) and, every $host_hb_ms ms, the host heartbeat (0x77F); in: each axis's TPDO1
  (statusword, torque, position; 8 bytes) and TPDO2 (velocity; 4 bytes), one \`ppoll\` +
  \`read\` each, until all 4 are in or the receive deadline (SYNC + ${window} x ${period_us} us) passed;
  out: one RPDO1 per axis (controlword, target torque; 4 bytes), one \`write\` each. On the
  wire per cycle: 3 frames out (+1 every $host_hb_ms ms), 4 in (+1 heartbeat per drive every
  $((hb_timeout_ms / 3)) ms); the last column of the first table counts them. The drives are
  enabled by the first cycles (CiA 402 state machine through the controlword), in both.
- rtobd (\`target/release/rtobd\`, copied and stripped): also the e-stop line and the command
  channel; draining costs a \`ppoll(0)\` + \`read\` per queued frame and one more \`ppoll\`;
  every frame goes through the drive codecs, the drive heartbeat and EMCY consumers; per
  axis the velocity observer, DOB, RTOB (friction and gravity models), the hold law
  (gravity model + damping) and the current limit; supervision (limits, position jump,
  heartbeats, drive faults, bus-off, send failures); after the commands, the telemetry
  hand-off (the 4968-byte estimate sample copied into a queue, which wakes the publisher
  thread). Its per-cycle time (\`rtobctl stats\` "compute time") ends after that hand-off;
  every 100th cycle the status (both histograms' quantiles) follows, outside it. Off the
  real-time thread: the iceoryx2 publisher, control-socket and main threads, normal
  priority, not pinned.
- C loop (\`bench/peer/loop.c\`): draining costs a \`read\` per queued frame and one more; the
  statusword and position decoded by hand; per axis one CiA 402 state-machine step and a PD
  hold (a few flops); no supervision, no telemetry, no other thread.

**How fair it is.** The same responder process, interface, rate, priority, CPU, memory
locking, receive window, overrun rule, bring-up (the C loop makes rtobd's SDO writes in
rtobd's order, and reads 0x6076), frames on the wire, and "missed feedback" rule (an
axis-cycle without a TPDO1, queued or in the window). Not the same: rtobd's histograms
are its whole loop's, start-up and enabling included (\`rtobctl stats\` cannot be reset),
its cycle and overrun counts those between two \`rtobctl stats\` ${secs} s apart (cycles/s over
the time between them, to a status period); the C loop's cover exactly its ${secs} s, its
enabling included. rtobd reports quantiles at the upper edge of 1 us buckets up to 2 ms
and 100 us buckets above (p50/p99/max from \`rtobctl stats\`; p99.9 from \`--latency-histogram\`
where the binary has it, else n/a); the C loop at the upper edge of 1 us buckets (the same
rank rule). rtobd's other threads share the CPUs with vcan-sim; the C loop has none.
$caveat
EOF

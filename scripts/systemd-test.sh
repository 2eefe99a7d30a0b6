#!/usr/bin/env bash
# The Debian package under a real systemd (PID 1): a Debian 12 tree booted with
# systemd-nspawn, the .deb installed with dpkg, the service run on the built-in simulation
# as an operator would run it on a teleoperation PC. Checks, each printed with its
# measurement:
#   start      `systemctl start` returns once the daemon said READY=1; active
#   user       the daemon runs as the rtobd user
#   realtime   its real-time thread is SCHED_FIFO 80 (require-realtime = true)
#   control    root's `rtobctl status` answers through /run/rtobd/control.sock
#   telemetry  readers running as rtobd, as a surgeon in group rtobd and as root each get
#              every 1 kHz sample; a visitor outside the group is refused with the fix
#   watchdog   a SIGSTOPped daemon stops its keep-alives: systemd kills and restarts it
#   sigkill    a SIGKILLed daemon is restarted
#   stop       `systemctl stop` runs the safe stop (drives disabled) and ends "success"
#   hardening  `systemd-analyze security` exposure score of the shipped unit
#   start-limit  a configuration that cannot start (the shipped hardware file, no can0)
#              ends in a failed state (start limit hit) instead of restarting forever
#
# Usage: scripts/systemd-test.sh [path/to/rtobd.deb]   (default: the newest target/debian/*.deb)
# Needs root. Installs debootstrap and systemd-container when missing, and builds the
# Debian tree once into ${RTOBD_SYSTEMD_CACHE:-~/.cache/rtobd-systemd} (about 3 min, from
# deb.debian.org). Exit status: 0 all checks passed, 1 a check failed, 77 this machine
# cannot boot a container (printed as SKIPPED with the reason).
set -euo pipefail
cd "$(dirname "$0")/.."

deb=${1:-$(ls -t target/debian/rtobd_*.deb 2>/dev/null | head -1 || true)}
[ -n "$deb" ] && [ -f "$deb" ] || { echo "no .deb: run scripts/build-deb.sh first" >&2; exit 1; }
[ "$(id -u)" = 0 ] || { echo "SKIPPED systemd test: needs root (systemd-nspawn)"; exit 77; }

if ! command -v debootstrap >/dev/null || ! command -v systemd-nspawn >/dev/null; then
    echo "installing debootstrap and systemd-container"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        debootstrap systemd-container >/dev/null
fi

cache=${RTOBD_SYSTEMD_CACHE:-$HOME/.cache/rtobd-systemd}
tree=$cache/bookworm
if [ ! -f "$tree/.complete" ]; then
    echo "building the Debian 12 tree in $tree (first run only)"
    rm -rf "$tree" "$tree.tmp"
    mkdir -p "$cache"
    debootstrap --variant=minbase --include=systemd,systemd-sysv,dbus,procps,iproute2 \
        bookworm "$tree.tmp" http://deb.debian.org/debian >"$cache/debootstrap.log" 2>&1 \
        || { tail -20 "$cache/debootstrap.log" >&2; exit 1; }
    mv "$tree.tmp" "$tree"
    touch "$tree/.complete"
fi

work=$(mktemp -d /var/tmp/rtobd-systemd.XXXXXX)
root=$work/root
machine=rtobd-test-$$
nspawn_pid=
cleanup() {
    if [ -n "$nspawn_pid" ] && kill -0 "$nspawn_pid" 2>/dev/null; then
        kill -TERM "$nspawn_pid" 2>/dev/null || true
        for _ in $(seq 50); do kill -0 "$nspawn_pid" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$nspawn_pid" 2>/dev/null || true
    fi
    rm -rf "$work"
}
trap cleanup EXIT
cp -a "$tree" "$root"
cp "$deb" "$root/root/rtobd.deb"

failures=0
pass() { printf '  ok    %-12s %s\n' "$1" "$2"; }
fail() { printf '  FAIL  %-12s %s\n' "$1" "$2"; failures=$((failures + 1)); }
now_ms() { date +%s%3N; }

# Install as dpkg would on a real machine (no systemd running yet: postinst creates the
# user with systemd-sysusers and starts nothing).
systemd-nspawn -q -D "$root" --register=no --keep-unit dpkg -i /root/rtobd.deb >"$work/dpkg.log" 2>&1 \
    || { cat "$work/dpkg.log" >&2; fail install "dpkg -i failed"; exit 1; }
# The service's configuration: the built-in simulation, as the service would run it on a
# teleoperation PC (control socket in its runtime directory, group access, real-time
# required, the real-time thread on CPU 1).
cp "$root/etc/rtobd/rtobd.toml" "$work/hardware.toml"
sed -e 's|^command-socket = .*|command-socket = "/run/rtobd/control.sock"\ncommand-group = "rtobd"\nrealtime-priority = 80\ncpu-affinity = [1]\nrequire-realtime = true|' \
    "$root/usr/share/rtobd/sim.toml" >"$root/etc/rtobd/rtobd.toml"
grep -q '^require-realtime = true' "$root/etc/rtobd/rtobd.toml" || { fail config "sim.toml has no command-socket line"; exit 1; }

# Boot. mlockall needs CAP_IPC_LOCK, which nspawn does not grant by default.
systemd-nspawn -q -D "$root" -b --register=no --keep-unit --machine="$machine" \
    --capability=CAP_IPC_LOCK,CAP_SYS_NICE,CAP_NET_ADMIN >"$work/console.log" 2>&1 &
nspawn_pid=$!
leader=
# Up to 120 s: a container that is still starting on a slow machine is waited for, never
# skipped; only one that cannot boot at all (nspawn exited) is a skip.
for _ in $(seq 1200); do
    for child in $(ps -o pid= --ppid "$nspawn_pid" 2>/dev/null); do
        [ "$(cat "/proc/$child/comm" 2>/dev/null)" = systemd ] && leader=$child
    done
    [ -n "$leader" ] && break
    kill -0 "$nspawn_pid" 2>/dev/null || break
    sleep 0.1
done
if [ -z "$leader" ] && kill -0 "$nspawn_pid" 2>/dev/null; then
    fail boot "the container's systemd did not appear within 120 s: $(tail -5 "$work/console.log" | tr '\n' ';')"
    exit 1
elif [ -z "$leader" ]; then
    echo "SKIPPED systemd test: this machine cannot boot a container:"
    tail -5 "$work/console.log"
    exit 77
fi
ct() { nsenter -t "$leader" -a -- "$@"; }
# PID 1 exists before its manager socket does: wait for the socket, then for the boot.
for _ in $(seq 600); do
    [ -S "/proc/$leader/root/run/systemd/private" ] && break
    sleep 0.1
done
state=$(timeout 120 nsenter -t "$leader" -a -- systemctl is-system-running --wait 2>/dev/null || true)
echo "container booted: $state (systemd $(ct systemctl --version | head -1 | cut -d' ' -f2))"
main_pid() { ct systemctl show -p MainPID --value rtobd.service; }
journal() { ct journalctl -u rtobd.service --no-pager -o cat "$@"; }

# A new main PID, active, within `limit_s` of now; prints the seconds taken, or nothing.
wait_for_restart() {
    local old=$1 limit_s=$2 t0 pid
    t0=$(now_ms)
    while [ $(( $(now_ms) - t0 )) -lt $((limit_s * 1000)) ]; do
        pid=$(main_pid)
        if [ "$pid" != 0 ] && [ "$pid" != "$old" ] && [ "$(ct systemctl is-active rtobd.service)" = active ]; then
            awk -v a="$(now_ms)" -v b="$t0" 'BEGIN { printf "%.1f", (a - b) / 1000 }'
            return
        fi
        sleep 0.1
    done
}

echo "checks:"
t0=$(now_ms)
if ct systemctl start rtobd.service && [ "$(ct systemctl is-active rtobd.service)" = active ]; then
    pass start "READY and active $(( $(now_ms) - t0 )) ms after systemctl start"
else
    fail start "$(ct systemctl status rtobd.service --no-pager 2>&1 | tail -15)"
    exit 1
fi
pid=$(main_pid)
user=$(ct ps -o user= -p "$pid" | tr -d ' ')
[ "$user" = rtobd ] && pass user "main PID $pid runs as $user" || fail user "main PID $pid runs as '$user'"
fifo=$(ct ps -L -o cls=,rtprio=,comm= -p "$pid" | awk '$1 == "FF" {print $2 " " $3}' | head -1)
[ "${fifo%% *}" = 80 ] && pass realtime "SCHED_FIFO $fifo" || fail realtime "no SCHED_FIFO 80 thread: $(ct ps -L -o cls=,rtprio=,comm= -p "$pid" | tr '\n' ';')"
status=$(ct rtobctl --socket /run/rtobd/control.sock status 2>&1 || true)
grep -q "mode: bilateral" <<<"$status" && pass control "rtobctl status: $(grep -m1 'mode:' <<<"$status")" \
    || fail control "rtobctl status: $status"

# Telemetry as the service publishes it, read by four real users: the service's own, a
# surgeon in group rtobd, root, and a visitor outside the group (refused, with the fix).
ct useradd -M -G rtobd surgeon
ct useradd -M visitor
readers() {
    local who=$1 rows
    ct rm -f "/tmp/rtob-log-$who.csv"
    ct runuser -u "$who" -- timeout 30 rtob-log --samples 3000 --duration 20 --csv "/tmp/rtob-log-$who.csv" \
        >/dev/null 2>"$work/rtob-log-$who.err" || true
    # Rows, and the cycles they span (equal when no sample was lost in between).
    rows=$(ct sh -c "test -f /tmp/rtob-log-$who.csv && awk -F, 'NR == 2 {f = \$3} END {print NR - 1 \" \" (NR > 1 ? \$3 - f + 1 : 0)}' /tmp/rtob-log-$who.csv || echo '0 0'")
    echo "$rows"
}
# rtob-log stops after 3000 samples (20 s is only a timeout), so the count does not depend
# on how long the reader took to start.
for who in rtobd surgeon root; do
    rows=$(readers "$who")
    [ "$rows" = "3000 3000" ] && pass telemetry "reader as $who: 3000 of 3000 samples, consecutive cycles" \
        || fail telemetry "reader as $who: rows and cycle span '$rows', expected '3000 3000' within 20 s: $(tail -2 "$work/rtob-log-$who.err" | tr '\n' ';')"
done
rows=$(readers visitor)
if [ "$rows" = "0 0" ] && grep -q "cannot enter /run/rtobd .*usermod -aG rtobd" "$work/rtob-log-visitor.err"; then
    pass telemetry "reader as visitor (not in group rtobd): refused, $(grep -o 'cannot enter [^(]*' "$work/rtob-log-visitor.err" | head -1)"
else
    fail telemetry "reader as visitor: rows '$rows', message: $(tail -2 "$work/rtob-log-visitor.err" | tr '\n' ';')"
fi

ct kill -STOP "$pid"
took=$(wait_for_restart "$pid" 20)
if [ -n "$took" ] && journal | grep -q "Watchdog timeout"; then
    pass watchdog "SIGSTOP: watchdog timeout, restarted in ${took} s (WatchdogSec=2s, RestartSec=2s)"
else
    fail watchdog "not restarted within 20 s of SIGSTOP: $(journal | tail -5 | tr '\n' ';')"
fi
pid=$(main_pid)
ct kill -KILL "$pid"
took=$(wait_for_restart "$pid" 20)
[ -n "$took" ] && pass sigkill "restarted in ${took} s" || fail sigkill "not restarted within 20 s of SIGKILL"

ct systemctl reset-failed rtobd.service 2>/dev/null || true
t0=$(now_ms)
ct systemctl stop rtobd.service
took_ms=$(( $(now_ms) - t0 ))
result=$(ct systemctl show -p Result --value rtobd.service)
# journald takes the service's last lines asynchronously: flush before reading them.
ct journalctl --sync 2>/dev/null || true
if [ "$result" = success ] && journal | tail -20 | grep -q "drives disabled"; then
    pass stop "safe stop (drives disabled) in $took_ms ms, result $result"
else
    fail stop "result $result after $took_ms ms: $(journal | tail -5 | tr '\n' ';')"
fi

score=$(ct systemd-analyze security rtobd.service --no-pager 2>/dev/null | sed -n 's/.*Overall exposure level for rtobd.service: \([0-9.]*\) \(.*\)/\1 \2/p')
[ -n "$score" ] && pass hardening "systemd-analyze security: exposure $score" || fail hardening "no exposure score"

# The shipped hardware configuration has no can0 here: it must end failed, not loop.
cp "$work/hardware.toml" "$root/etc/rtobd/rtobd.toml"
ct systemctl reset-failed rtobd.service 2>/dev/null || true
ct systemctl start rtobd.service 2>/dev/null || true
t0=$(now_ms)
final=
while [ $(( $(now_ms) - t0 )) -lt 60000 ]; do
    # systemd 252 reports the last try's result (exit-code) and says why it gave up.
    if [ "$(ct systemctl is-active rtobd.service || true)" = failed ] \
        && journal | grep -q "Start request repeated too quickly"; then
        final=failed
        break
    fi
    sleep 0.5
done
restarts=$(ct systemctl show -p NRestarts --value rtobd.service)
if [ "$final" = failed ]; then
    pass start-limit "no can0: failed (start limit hit) after $restarts restarts, $(( ($(now_ms) - t0) / 1000 )) s; $(journal | grep -m1 -o 'Error: .*' | cut -c1-90)"
else
    fail start-limit "not failed after 60 s (state ${final:-$(ct systemctl is-active rtobd.service || true)}, $restarts restarts)"
fi

if [ "$failures" = 0 ]; then
    echo "systemd test: all checks passed"
else
    echo "systemd test: $failures check(s) failed; the daemon's journal:"
    journal | tail -40
    exit 1
fi

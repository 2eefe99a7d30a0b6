#!/usr/bin/env bash
# Runs a command with working SocketCAN interfaces vcan0 to vcan3 (MTU 72: classic and
# CAN FD frames); exits with its status.
#
#   scripts/vcan-run.sh <command> [args...]
#
# Natively when the running kernel has vcan (vcan0 already up is reused); otherwise in a
# throw-away virtme-ng VM (Debian's PREEMPT_RT kernel under QEMU, no KVM) that shares the
# host filesystem read-write, starting in the caller's directory. Missing packages are
# installed on first use (root needed). See docs/vcan.md.
#
# Environment:
#   RTOBD_VCAN_FORCE_VM=1        use the VM even if the host kernel has vcan
#   RTOBD_VCAN_BOOT_TIMEOUT=600  seconds the VM may take to boot before we give up
#   RTOBD_VCAN_MEMORY=1G, RTOBD_VCAN_CPUS=2, RTOBD_VCAN_VERBOSE=1 (show the boot console)
#   RTOBD_VCAN_ENV="NAME ..."    extra variables to pass into the VM
#   RTOBD_VCAN_CACHE=dir         where the virtme-ng venv and run files live
# The command sees RTOBD_VCAN_MODE=native or RTOBD_VCAN_MODE=vm (timing in the VM is
# meaningless: tests can relax timing assertions on it).
set -uo pipefail

prog=vcan-run
say() { echo "$prog: $*" >&2; }
die() { echo "$prog: error: $*" >&2; exit 125; }

[ $# -ge 1 ] || { echo "usage: $0 <command> [args...]" >&2; exit 125; }

export PATH="$PATH:/usr/sbin:/sbin"
if [ "$(id -u)" -eq 0 ]; then SUDO=(); elif command -v sudo >/dev/null; then SUDO=(sudo -n); else SUDO=(); fi
is_root() { [ "$(id -u)" -eq 0 ]; }

apt_updated=
apt_install() { # quiet install of the given Debian packages; log kept on failure
    is_root || die "need root to install: $* (or install them yourself)"
    local log t0=$SECONDS
    log=$(mktemp)
    if [ -z "$apt_updated" ]; then
        apt-get update -qq >"$log" 2>&1 || { cat "$log" >&2; die "apt-get update failed"; }
        apt_updated=1
    fi
    # INITRD=No: the kernel is only booted by virtme-ng, which builds its own initramfs,
    # so skip Debian's initramfs generation (saves about 80 s).
    if ! INITRD=No DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
        --no-install-recommends "$@" >>"$log" 2>&1; then
        tail -n 40 "$log" >&2
        die "apt-get install $* failed"
    fi
    rm -f "$log"
    say "installed $* in $((SECONDS - t0)) s"
}
missing_pkgs() {
    local p
    for p in "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || echo "$p"
    done
}

link_up() { ip -o link show dev "$1" 2>/dev/null | grep -Eq '<([^>]*,)?UP[,>]'; }
link_fd() { ip -o link show dev "$1" 2>/dev/null | grep -q ' mtu 72 '; }
try_native_link() { # make $1 an up vcan device that carries CAN FD (MTU 72), as far as this host allows
    link_up "$1" && link_fd "$1" && return 0
    if ! ip link show dev "$1" >/dev/null 2>&1; then
        "${SUDO[@]}" ip link add dev "$1" type vcan 2>/dev/null ||
            { command -v modprobe >/dev/null && "${SUDO[@]}" modprobe vcan 2>/dev/null &&
                "${SUDO[@]}" ip link add dev "$1" type vcan 2>/dev/null; } || return 1
    fi
    # vcan takes a new MTU only while down.
    if ! link_fd "$1"; then
        "${SUDO[@]}" ip link set dev "$1" down 2>/dev/null
        "${SUDO[@]}" ip link set dev "$1" mtu 72 2>/dev/null ||
            say "warning: cannot set $1 mtu 72: CAN FD frames will be refused on it"
    fi
    "${SUDO[@]}" ip link set dev "$1" up 2>/dev/null && link_up "$1"
}

# ---- native ----------------------------------------------------------------------------
if [ "${RTOBD_VCAN_FORCE_VM:-0}" != 1 ]; then
    mapfile -t need < <(missing_pkgs iproute2 kmod)
    if is_root && [ ${#need[@]} -gt 0 ]; then apt_install "${need[@]}"; fi
    command -v ip >/dev/null || die "ip (iproute2) not found"
    if try_native_link vcan0; then
        for dev in vcan1 vcan2 vcan3; do
            try_native_link "$dev" || say "warning: $dev unavailable (the tests that need it fail)"
        done
        say "running natively (kernel $(uname -r) has vcan)"
        export RTOBD_VCAN_MODE=native
        "$@"
        exit $?
    fi
fi

# ---- VM --------------------------------------------------------------------------------
# The VM's userspace is the host's, shared: ip, modprobe, busybox (virtme-ng's initramfs
# wants a static one), candump/cansend, python3 all come from the host.
mapfile -t need < <(missing_pkgs qemu-system-x86 linux-image-rt-amd64 iproute2 kmod busybox-static can-utils)
[ ${#need[@]} -eq 0 ] || apt_install "${need[@]}"

kimg=$(printf '%s\n' /boot/vmlinuz-*-rt-amd64 | grep -v '\*' | sort -V | tail -n 1)
[ -n "$kimg" ] || die "no PREEMPT_RT kernel found (/boot/vmlinuz-*-rt-amd64); install linux-image-rt-amd64"
kver=${kimg#/boot/vmlinuz-}
ls /lib/modules/"$kver"/kernel/drivers/net/can/vcan.ko* >/dev/null 2>&1 ||
    die "kernel $kver has no vcan module under /lib/modules/$kver"

cache=${RTOBD_VCAN_CACHE:-${XDG_CACHE_HOME:-${HOME:-/root}/.cache}/rtobd-vcan}
mkdir -p "$cache" || die "cannot create cache dir $cache"
cache=$(cd "$cache" && pwd -P)

# virtme-ng from PyPI, in a venv of its own (no "externally managed environment" trouble,
# and vng is then at a fixed path whatever python3 or pyenv is in use).
venv=$cache/venv
if ! "$venv/bin/vng" --version >/dev/null 2>&1; then
    t0=$SECONDS
    rm -rf "$venv"
    py=$(command -v python3) || die "python3 not found"
    if ! "$py" -m venv "$venv" >/dev/null 2>&1; then
        # Debian's own python3 needs python3-venv for ensurepip.
        [ -z "$(missing_pkgs python3-venv)" ] || apt_install python3-venv
        rm -rf "$venv"
        /usr/bin/python3 -m venv "$venv" >/dev/null || die "cannot create a venv in $venv"
    fi
    log=$cache/pip.log
    "$venv/bin/pip" install -q --disable-pip-version-check virtme-ng >"$log" 2>&1 ||
        { tail -n 30 "$log" >&2; die "pip install virtme-ng failed (log: $log)"; }
    "$venv/bin/vng" --version >/dev/null 2>&1 || die "vng does not run after pip install (see $log)"
    say "installed virtme-ng ($("$venv/bin/vng" --version 2>&1 | tail -n 1)) in $((SECONDS - t0)) s"
fi
export PATH="$venv/bin:$PATH"

# Run files (guest script, boot marker, exit status) must be on the shared filesystem: the
# guest's /tmp is its own. Fall back to the working directory if the cache is under /tmp.
case "$cache/" in /tmp/*) rundir_base=$PWD ;; *) rundir_base=$cache ;; esac
run=$(mktemp -d "$rundir_base/.vcan-run.XXXXXX") || die "cannot create a run dir in $rundir_base"
vng_pid=
# shellcheck disable=SC2317  # invoked by the EXIT trap
cleanup() {
    [ -n "$vng_pid" ] && kill -TERM -- "-$vng_pid" 2>/dev/null
    rm -rf "$run"
}
trap cleanup EXIT
trap 'say "interrupted"; exit 130' INT TERM

# Variables the command needs inside the VM (the guest starts with an almost empty env).
pass_env=()
while IFS= read -r name; do
    case "$name" in
    RUST_* | RTOBD_* | CARGO* | CI | TERM | NO_COLOR | CLICOLOR* | HOME | USER | PATH | LANG | LC_* | TZ | LD_LIBRARY_PATH)
        pass_env+=("$name") ;;
    esac
done < <(compgen -e)
for name in ${RTOBD_VCAN_ENV:-}; do [ -n "${!name+x}" ] && pass_env+=("$name"); done

{
    echo '#!/bin/bash'
    echo "# generated by $0"
    printf 'run=%q\n' "$run"
    cat <<'EOF'
: >"$run/booted"
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
vcan_fail() { echo "vcan-run: error: in the VM: $*" >&2; echo 125 >"$run/status"; sync; exit 125; }
modprobe vcan || vcan_fail "modprobe vcan failed"
modprobe can_raw 2>/dev/null; modprobe can_bcm 2>/dev/null
# MTU 72 (CANFD_MTU): the interfaces carry CAN FD frames as well as classic ones.
for dev in vcan0 vcan1 vcan2 vcan3; do
    ip link add dev "$dev" type vcan && ip link set dev "$dev" mtu 72 &&
        ip link set dev "$dev" up || vcan_fail "cannot set up $dev"
done
EOF
    for name in "${pass_env[@]}"; do printf 'export %s=%q\n' "$name" "${!name}"; done
    echo 'export RTOBD_VCAN_MODE=vm'
    printf 'cd %q || vcan_fail "cannot cd to %q"\n' "$PWD" "$PWD"
    printf '%q ' "$@"
    echo
    cat <<'EOF'
rc=$?
echo "$rc" >"$run/status"
sync
exit "$rc"
EOF
} >"$run/guest.sh"

vng_args=(--run "$kimg" --disable-kvm --memory "${RTOBD_VCAN_MEMORY:-1G}"
    --cpus "${RTOBD_VCAN_CPUS:-2}" --rw --exec "bash $(printf %q "$run/guest.sh")")
[ "${RTOBD_VCAN_VERBOSE:-0}" = 1 ] && vng_args+=(--verbose)

# vng hands its stdout/stderr to QEMU as /proc/self/fd/1 and 2, which QEMU reopens (a log
# file would be truncated) and sets non-blocking: give it pipes of our own instead.
mkfifo "$run/out" "$run/err" || die "mkfifo failed"
cat "$run/out" &
cat_out=$!
cat "$run/err" >&2 &
cat_err=$!
t0=$(date +%s%N)
setsid vng "${vng_args[@]}" </dev/null >"$run/out" 2>"$run/err" &
vng_pid=$!

timeout_s=${RTOBD_VCAN_BOOT_TIMEOUT:-600}
booted=
while kill -0 "$vng_pid" 2>/dev/null; do
    if [ -e "$run/booted" ]; then
        booted=$((($(date +%s%N) - t0) / 1000000))
        say "running in a VM (linux $kver, QEMU without KVM, vcan0-vcan3 up, CAN FD): booted in $((booted / 1000)).$((booted % 1000 / 100)) s"
        break
    fi
    if [ $((($(date +%s%N) - t0) / 1000000000)) -ge "$timeout_s" ]; then
        kill -TERM -- "-$vng_pid" 2>/dev/null
        wait "$vng_pid" 2>/dev/null
        vng_pid=
        wait "$cat_out" "$cat_err"
        die "VM did not boot within $timeout_s s (kernel $kimg); rerun with RTOBD_VCAN_VERBOSE=1 to see the console"
    fi
    sleep 0.2
done
wait "$vng_pid"
vng_rc=$?
vng_pid=
wait "$cat_out" "$cat_err"
[ -z "$booted" ] && [ -e "$run/booted" ] && say "running in a VM (linux $kver, QEMU without KVM, vcan0-vcan3 up)"

if [ -s "$run/status" ]; then
    rc=$(cat "$run/status")
    [ "$vng_rc" = "$rc" ] || say "warning: vng exited $vng_rc, the command $rc"
    exit "$rc"
fi
if [ -z "$booted" ] && [ ! -e "$run/booted" ]; then
    die "VM failed to boot (vng exit $vng_rc, kernel $kimg); rerun with RTOBD_VCAN_VERBOSE=1 to see the console"
fi
die "VM stopped before the command finished (vng exit $vng_rc): crash, panic or out of memory?"

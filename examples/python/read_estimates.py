#!/usr/bin/env python3
"""Read rtobd's per-cycle estimates from shared memory and print, once a second, the
sample rate, cycle-counter drops, the latest RTOB value of every axis and the tip force
of every arm.

    cargo build --release -p rtobd-reader    # librtobd_reader.so (the .deb installs it)
    python3 examples/python/read_estimates.py [--socket /run/rtobd/control.sock] \
        [--service rtobd/estimate] [--duration S] [--samples N]

It reads through librtobd_reader.so (ctypes, standard library only): the same reader as
rtob-log, in the daemon's shared-memory directory beside its control socket, which members
of the daemon's group may enter. On exit it prints `total N samples, drops D, last cycle C`
to stderr.

The ctypes structures mirror src/ipc/messages.rs byte for byte; the library's sample size
and layout version are checked at start-up.
"""

import argparse
import ctypes
import os
import sys
import time

MAX_AXES = 64
MAX_ARMS = 8
ESTIMATE_LAYOUT_VERSION = 3
TIP_FORCE_VALID = 1 << 0
MODES = {0: "idle", 1: "hold", 2: "bilateral", 3: "identify", 4: "fault-stop"}


class AxisEstimate(ctypes.Structure):
    """64 bytes: eight f64 at offsets 0, 8, ..., 56."""

    _fields_ = [
        ("position_rad", ctypes.c_double),
        ("velocity_rad_s", ctypes.c_double),
        ("current_cmd_a", ctypes.c_double),
        ("dob_nm", ctypes.c_double),
        ("rtob_nm", ctypes.c_double),
        ("gravity_nm", ctypes.c_double),
        ("friction_nm", ctypes.c_double),
        ("torque_cmd_nm", ctypes.c_double),
    ]



class ArmEstimate(ctypes.Structure):
    """104 bytes: the tip wrench (base frame, then tool frame) and its valid bits."""

    _fields_ = [
        ("force_base_n", ctypes.c_double * 3),
        ("torque_base_nm", ctypes.c_double * 3),
        ("force_tool_n", ctypes.c_double * 3),
        ("torque_tool_nm", ctypes.c_double * 3),
        ("valid", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]



class EstimateSample(ctypes.Structure):
    """4968 bytes, align 8; axis k at 40 + 64*k, arm k at 4136 + 104*k."""

    _fields_ = [
        ("layout_version", ctypes.c_uint32),
        ("axis_count", ctypes.c_uint32),
        ("cycle", ctypes.c_uint64),
        ("monotonic_ns", ctypes.c_uint64),
        ("mode", ctypes.c_uint32),
        ("fault_flags", ctypes.c_uint32),
        ("arm_count", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("axes", AxisEstimate * MAX_AXES),
        ("arms", ArmEstimate * MAX_ARMS),
    ]



assert ctypes.sizeof(AxisEstimate) == 64 and ctypes.sizeof(ArmEstimate) == 104
assert ctypes.sizeof(EstimateSample) == 4968 and ctypes.alignment(EstimateSample) == 8
assert EstimateSample.fault_flags.offset == 28 and EstimateSample.arm_count.offset == 32
assert EstimateSample.axes.offset == 40 and EstimateSample.arms.offset == 4136


# Return codes of rtobd_reader_open's status (reader/src/lib.rs).
READER_OK, READER_NO_DAEMON = 0, 1


def load_library(path):
    """librtobd_reader.so: the given path, $RTOBD_READER_LIB, the package's, this checkout's."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [path, os.environ.get("RTOBD_READER_LIB"), "/usr/lib/rtobd/librtobd_reader.so"]
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(here, "..", "..", "target"))
    candidates.append(os.path.join(target, "release", "librtobd_reader.so"))
    for c in candidates:
        if c and os.path.exists(c):
            lib = ctypes.CDLL(c)
            break
    else:
        sys.exit("librtobd_reader.so not found: cargo build --release -p rtobd-reader, "
                 "or give --library / RTOBD_READER_LIB")
    lib.rtobd_reader_open.restype = ctypes.c_void_p
    lib.rtobd_reader_open.argtypes = [ctypes.c_char_p, ctypes.c_char_p,
                                      ctypes.POINTER(ctypes.c_int), ctypes.c_char_p,
                                      ctypes.c_size_t]
    lib.rtobd_reader_wait.argtypes = [ctypes.c_void_p, ctypes.c_uint32]
    lib.rtobd_reader_receive.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]
    lib.rtobd_reader_close.argtypes = [ctypes.c_void_p]
    lib.rtobd_estimate_sample_size.restype = ctypes.c_size_t
    lib.rtobd_estimate_layout_version.restype = ctypes.c_uint32
    if lib.rtobd_estimate_sample_size() != ctypes.sizeof(EstimateSample):
        sys.exit(f"{c} copies {lib.rtobd_estimate_sample_size()}-byte samples, this script "
                 f"expects {ctypes.sizeof(EstimateSample)}: use the library of the same rtobd")
    if lib.rtobd_estimate_layout_version() != ESTIMATE_LAYOUT_VERSION:
        sys.exit(f"{c} reads layout {lib.rtobd_estimate_layout_version()}, this script "
                 f"expects {ESTIMATE_LAYOUT_VERSION}")
    return lib


def open_reader(lib, socket: str, service: str, give_up: float):
    """A reader of `service`, waiting (until `give_up`, monotonic s) for a daemon that has
    not started yet; exits with the library's message on any other failure."""
    said = False
    while True:
        status, error = ctypes.c_int(0), ctypes.create_string_buffer(1024)
        h = lib.rtobd_reader_open(os.fsencode(socket), service.encode(), ctypes.byref(status),
                                  error, len(error))
        if h:
            return h
        if status.value != READER_NO_DAEMON or time.monotonic() >= give_up:
            sys.exit(f"read_estimates: {error.value.decode(errors='replace')}")
        if not said:
            print(f"waiting for rtobd: {error.value.decode(errors='replace')}", file=sys.stderr)
            said = True
        time.sleep(0.1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--socket", default=os.environ.get("RTOBD_SOCKET", "/run/rtobd/control.sock"),
                    help="the daemon's control socket; its directory holds the shared memory")
    ap.add_argument("--service", default="rtobd/estimate", help="publish-subscribe service")
    ap.add_argument("--library", default=None, help="path of librtobd_reader.so")
    ap.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    ap.add_argument("--samples", type=int, default=None, help="stop after N samples")
    args = ap.parse_args()

    lib = load_library(args.library)
    give_up = time.monotonic() + (args.duration if args.duration is not None else float("inf"))
    reader = open_reader(lib, args.socket, args.service, give_up)
    print(f"reading {args.service} (Ctrl-C to stop)", file=sys.stderr)
    sample = EstimateSample()

    start = window = time.monotonic()
    count = total = drops = 0
    last_cycle = None
    latest = None
    try:
        while (args.duration is None or time.monotonic() - start < args.duration) and (
            args.samples is None or total < args.samples
        ):
            lib.rtobd_reader_wait(reader, 100)  # returns early when samples arrive
            while args.samples is None or total < args.samples:
                if lib.rtobd_reader_receive(reader, ctypes.byref(sample), ctypes.sizeof(sample)) != 1:
                    break
                latest = sample
                if latest.layout_version != ESTIMATE_LAYOUT_VERSION:
                    print(f"unexpected layout version {latest.layout_version}", file=sys.stderr)
                    return 1
                if last_cycle is not None and latest.cycle > last_cycle + 1:
                    drops += latest.cycle - last_cycle - 1
                last_cycle = latest.cycle
                count += 1
                total += 1
            now = time.monotonic()
            if now - window >= 1.0:
                line = f"{count / (now - window):7.1f} samples/s  drops {drops}"
                if latest is not None:
                    n = min(latest.axis_count, MAX_AXES)
                    rtob = " ".join(f"{latest.axes[k].rtob_nm:+.4f}" for k in range(n))
                    mode = MODES.get(latest.mode, "unknown")
                    line += f"  cycle {latest.cycle}  mode {mode}  rtob_nm [{rtob}]"
                    for k in range(min(latest.arm_count, MAX_ARMS)):
                        arm = latest.arms[k]
                        if arm.valid & TIP_FORCE_VALID:
                            f = " ".join(f"{v:+.3f}" for v in arm.force_base_n)
                            line += f"  arm{k}_tip_force_n [{f}]"
                        else:
                            line += f"  arm{k}_tip_force_n invalid"
                print(line, flush=True)
                window, count = now, 0
    except KeyboardInterrupt:
        pass
    lib.rtobd_reader_close(reader)
    print(f"total {total} samples, drops {drops}, last cycle {last_cycle}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

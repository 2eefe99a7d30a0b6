#!/usr/bin/env python3
"""Read rtobd's per-cycle estimates from shared memory (iceoryx2) and print, once a
second, the sample rate, cycle-counter drops, the latest RTOB value of every axis and the
tip force of every arm.

    python3 -m venv .venv && .venv/bin/pip install -r examples/python/requirements.txt
    .venv/bin/python examples/python/read_estimates.py [--service rtobd/estimate] \
        [--duration S] [--samples N]

On exit it prints `total N samples, drops D, last cycle C` to stderr.

The ctypes structures mirror src/ipc/messages.rs byte for byte; iceoryx2 refuses to
connect if the type name, size or alignment differ from the publisher's.
"""

import argparse
import ctypes
import sys
import time

import iceoryx2 as iox2

MAX_AXES = 64
MAX_ARMS = 8
# Must equal Topic::SUBSCRIBER_BUFFER for EstimateSample in src/ipc/mod.rs: while this
# many samples are unread, new ones miss this reader (a gap in the cycle counter).
SUBSCRIBER_BUFFER = 512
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

    @staticmethod
    def type_name() -> str:
        return "rtobd::AxisEstimate.v1"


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

    @staticmethod
    def type_name() -> str:
        return "rtobd::ArmEstimate.v1"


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

    @staticmethod
    def type_name() -> str:
        # Must equal #[type_name(...)] in src/ipc/messages.rs.
        return "rtobd::EstimateSample.v3"


assert ctypes.sizeof(AxisEstimate) == 64 and ctypes.sizeof(ArmEstimate) == 104
assert ctypes.sizeof(EstimateSample) == 4968 and ctypes.alignment(EstimateSample) == 8
assert EstimateSample.fault_flags.offset == 28 and EstimateSample.arm_count.offset == 32
assert EstimateSample.axes.offset == 40 and EstimateSample.arms.offset == 4136


def open_reader(node, service: str):
    """Subscriber and listener with exactly the settings rtobd uses (src/ipc/mod.rs), so
    whichever side starts first creates compatible services."""
    data = (
        node.service_builder(iox2.ServiceName.new(service))
        .publish_subscribe(EstimateSample)
        .max_publishers(1)
        .max_subscribers(8)
        .history_size(0)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(False)
        .open_or_create()
    )
    event = (
        node.service_builder(iox2.ServiceName.new(service + "/event"))
        .event()
        .max_notifiers(1)
        .max_listeners(8)
        .open_or_create()
    )
    return (
        data.subscriber_builder().buffer_size(SUBSCRIBER_BUFFER).create(),
        event.listener_builder().create(),
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--service", default="rtobd/estimate", help="publish-subscribe service")
    ap.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    ap.add_argument("--samples", type=int, default=None, help="stop after N samples")
    args = ap.parse_args()

    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)  # IOX2_LOG_LEVEL overrides
    node = (
        iox2.NodeBuilder.new()
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)  # keep Python's Ctrl-C
        .create(iox2.ServiceType.Ipc)
    )
    subscriber, listener = open_reader(node, args.service)
    print(f"reading {args.service} (Ctrl-C to stop)", file=sys.stderr)

    start = window = time.monotonic()
    count = total = drops = 0
    last_cycle = None
    latest = None
    try:
        while (args.duration is None or time.monotonic() - start < args.duration) and (
            args.samples is None or total < args.samples
        ):
            try:
                listener.timed_wait(iox2.Duration.from_millis(100))
            except iox2.ListenerWaitError:
                pass  # interrupted by a signal: fall through and check for samples
            while args.samples is None or total < args.samples:
                sample = subscriber.receive()
                if sample is None:
                    break
                # Copy out of shared memory and release the slot at once (a reader may
                # hold only two samples at a time).
                latest = EstimateSample.from_buffer_copy(sample.payload().contents)
                sample.delete()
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
    print(f"total {total} samples, drops {drops}, last cycle {last_cycle}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

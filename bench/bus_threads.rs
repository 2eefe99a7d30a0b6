//! One thread for all buses, or one reader thread per bus? Run: `cargo bench --bench
//! bus_threads -- --seconds 10` (about 2 min; `--quick` is 1 s per configuration).
//!
//! Why: the real-time cycle serves N CAN buses at 1 kHz: it sends a SYNC on every bus,
//! collects the drives' feedback from every bus until all expected frames arrived or a
//! deadline passed, then sends commands. Two designs:
//!
//! * **A**, one thread: SYNC on each bus, then each bus in turn is read with
//!   `recv(MSG_DONTWAIT)` and, when empty, `ppoll` on that one fd up to the cycle's single
//!   absolute deadline (the kernel queues the other buses' frames meanwhile).
//! * **B**, one reader thread per bus blocking in `recv` and forwarding every frame into
//!   one bounded crossbeam channel, which the cycle thread drains with `recv_deadline`.
//!
//! How: there is no CAN here, so each bus is an AF_UNIX SOCK_DGRAM socketpair carrying
//! 16-byte datagrams (the size of a `struct can_frame`). The drives are a responder in
//! another process (this binary re-executed with `--responder`), SCHED_FIFO above the
//! threads under test as hardware would be, which answers every SYNC on bus k with F
//! feedback datagrams at once (7 axes x 1 frame, or 4 axes x 2 frames). The cycle runs on
//! `clock_nanosleep(TIMER_ABSTIME)`, SCHED_FIFO 80 (readers too) when allowed. Runs are
//! interleaved A, B, A, B (half the duration each) so the VM's drift hits both designs.
//!
//! Per cycle: exchange time (first SYNC sent to last expected frame received; a missed
//! cycle counts the time it gave up, at the 500 us deadline), and as means over the
//! measured span: the cycle thread's CPU (CLOCK_THREAD_CPUTIME_ID), the whole process's
//! CPU (CLOCK_PROCESS_CPUTIME_ID, readers included; the responder is another process),
//! context switches (getrusage RUSAGE_SELF, voluntary + involuntary) and syscalls
//! counted by construction: every socket call, `ppoll` and `clock_nanosleep` of the cycle
//! and the readers, but not the channel's own (crossbeam's backoff `sched_yield`s, the
//! futex wait and wake of a hand-off). With `--count-syscalls` the process's real total
//! is also counted (perf tracepoint `raw_syscalls:sys_enter`, inherited by the readers);
//! off by default, because tracing syscalls makes every one of them slower.

use crossbeam_channel::{bounded, TryRecvError};
use std::os::fd::RawFd;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Arc;
use std::time::{Duration, Instant};

const PERIOD_NS: u64 = 1_000_000;
const DEADLINE: Duration = Duration::from_micros(500);
const WARMUP_CYCLES: u64 = 200;
const CYCLE_PRIO: i32 = 80;
const RESPONDER_PRIO: i32 = 85;
const SYNC_ID: u32 = 0x080;
const FEEDBACK_ID: u32 = 0x180;
const COMMAND_ID: u32 = 0x200;
const STOP_ID: u32 = 0x7ff;

/// A `struct can_frame` stand-in: id (LE) in bytes 0..4, the cycle number in 8..12.
type Frame = [u8; 16];

fn frame(id: u32, seq: u32) -> Frame {
    let mut f = [0u8; 16];
    f[0..4].copy_from_slice(&id.to_le_bytes());
    f[4] = 8;
    f[8..12].copy_from_slice(&seq.to_le_bytes());
    f
}

fn id_of(f: &Frame) -> u32 {
    u32::from_le_bytes([f[0], f[1], f[2], f[3]])
}

fn seq_of(f: &Frame) -> u32 {
    u32::from_le_bytes([f[8], f[9], f[10], f[11]])
}

fn is_feedback(f: &Frame, seq: u32) -> bool {
    id_of(f) & !0x7f == FEEDBACK_ID && seq_of(f) == seq
}

fn os_error(what: &str) -> ! {
    panic!("{what}: {}", std::io::Error::last_os_error())
}

/// Sends without blocking; false when the peer's queue is full.
fn send(fd: RawFd, f: &Frame) -> bool {
    let n = unsafe { libc::send(fd, f.as_ptr().cast(), f.len(), libc::MSG_DONTWAIT) };
    if n < 0 && std::io::Error::last_os_error().kind() != std::io::ErrorKind::WouldBlock {
        os_error("send");
    }
    n == 16
}

/// One datagram; None when `MSG_DONTWAIT` found the queue empty (or EINTR).
fn recv(fd: RawFd, flags: libc::c_int) -> Option<Frame> {
    let mut f = [0u8; 16];
    let n = unsafe { libc::recv(fd, f.as_mut_ptr().cast(), f.len(), flags) };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        if !matches!(
            e.kind(),
            std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
        ) {
            panic!("recv: {e}");
        }
        return None;
    }
    Some(f)
}

fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    if unsafe { libc::clock_gettime(clock, &mut ts) } != 0 {
        os_error("clock_gettime");
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn sleep_until_ns(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as _,
        tv_nsec: (t_ns % 1_000_000_000) as _,
    };
    // Returns EINTR only on a signal; the next cycle is then simply early.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
}

/// SCHED_FIFO for the calling thread; false when refused (not root, no CAP_SYS_NICE).
fn set_fifo(prio: i32) -> bool {
    let p = libc::sched_param {
        sched_priority: prio,
    };
    unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0 }
}

/// A counter of the syscalls of this thread and of the threads it starts from now on
/// (perf tracepoint `raw_syscalls:sys_enter`, inherited); None without tracefs or
/// permission.
fn syscall_counter() -> Option<RawFd> {
    let path = "/sys/kernel/tracing/events/raw_syscalls/sys_enter/id";
    let id: u64 = std::fs::read_to_string(path).ok()?.trim().parse().ok()?;
    // struct perf_event_attr, PERF_ATTR_SIZE_VER0 (64 bytes): type TRACEPOINT (2) and
    // size, config = the tracepoint's id, flags = inherit (bit 1).
    let attr: [u64; 8] = [2 | 64 << 32, id, 0, 0, 0, 1 << 1, 0, 0];
    let fd = unsafe { libc::syscall(libc::SYS_perf_event_open, attr.as_ptr(), 0, -1, -1, 0) };
    (fd >= 0).then_some(fd as RawFd)
}

fn read_counter(fd: Option<RawFd>) -> u64 {
    let Some(fd) = fd else { return 0 };
    let mut v = 0u64;
    if unsafe { libc::read(fd, (&mut v as *mut u64).cast(), 8) } != 8 {
        os_error("read the perf counter");
    }
    v
}

fn context_switches() -> u64 {
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) } != 0 {
        os_error("getrusage");
    }
    (ru.ru_nvcsw + ru.ru_nivcsw) as u64
}

/// The drives of every bus: `--responder F fd...`. Answers a SYNC with F feedback frames,
/// ignores commands, echoes STOP (which ends design B's readers) and exits once every bus
/// saw STOP.
fn responder(frames: u32, fds: &[RawFd]) {
    set_fifo(RESPONDER_PRIO);
    let mut pfds: Vec<_> = fds
        .iter()
        .map(|&fd| libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        })
        .collect();
    let (mut live, mut dropped) = (fds.len(), 0u64);
    while live > 0 {
        if unsafe { libc::poll(pfds.as_mut_ptr(), pfds.len() as _, -1) } < 0 {
            os_error("responder poll");
        }
        for p in pfds.iter_mut().filter(|p| p.fd >= 0 && p.revents != 0) {
            while let Some(f) = recv(p.fd, libc::MSG_DONTWAIT) {
                match id_of(&f) {
                    SYNC_ID => {
                        for i in 0..frames {
                            dropped += !send(p.fd, &frame(FEEDBACK_ID + i, seq_of(&f))) as u64;
                        }
                    }
                    STOP_ID => {
                        send(p.fd, &f);
                        p.fd = -1; // poll ignores it from now on
                        live -= 1;
                        break;
                    }
                    _ => {}
                }
            }
        }
    }
    if dropped > 0 {
        eprintln!("responder: {dropped} feedback frames dropped (queue full)");
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Design {
    A,
    B,
}

/// Pooled measurements of one configuration and design.
#[derive(Default)]
struct Stats {
    exchange_ns: Vec<u64>,
    missed: u64,
    thread_cpu_ns: u64,
    process_cpu_ns: u64,
    context_switches: u64,
    syscalls: u64,
    perf_syscalls: Option<u64>,
    send_drops: u64,
}

/// One run: fresh buses and responder, `cycles` measured cycles after a warm-up.
/// With `count`, also the real syscall count (which slows every syscall down).
fn run(
    design: Design,
    buses: usize,
    axes: u32,
    per_axis: u32,
    cycles: u64,
    count: bool,
    s: &mut Stats,
) {
    let frames = axes * per_axis;
    let (mut ours, mut theirs) = (Vec::new(), Vec::new());
    for _ in 0..buses {
        let mut sv = [0; 2];
        if unsafe {
            libc::socketpair(
                libc::AF_UNIX,
                libc::SOCK_DGRAM | libc::SOCK_CLOEXEC,
                0,
                sv.as_mut_ptr(),
            )
        } != 0
        {
            os_error("socketpair");
        }
        if unsafe { libc::fcntl(sv[1], libc::F_SETFD, 0) } != 0 {
            os_error("fcntl: clear FD_CLOEXEC");
        }
        ours.push(sv[0]);
        theirs.push(sv[1]);
    }
    let exe = std::env::current_exe().expect("current_exe");
    let mut child = std::process::Command::new(exe)
        .arg("--responder")
        .arg(frames.to_string())
        .args(theirs.iter().map(|fd| fd.to_string()))
        .spawn()
        .expect("spawn the responder");
    for &fd in &theirs {
        unsafe { libc::close(fd) }; // the responder's ends, now in the child
    }

    // After the responder's spawn, so that it counts this process's threads only.
    let counter = if count { syscall_counter() } else { None };
    if count && counter.is_none() {
        eprintln!("note: no perf tracepoint raw_syscalls:sys_enter, syscalls not measured");
    }
    // Design B: readers, and the count of their recv calls.
    let reader_recvs = Arc::new(AtomicU64::new(0));
    let (tx, rx) = bounded::<Frame>(256);
    let reader_fds = if design == Design::B {
        ours.clone()
    } else {
        Vec::new()
    };
    let readers: Vec<_> = reader_fds
        .into_iter()
        .map(|fd| {
            let (tx, count) = (tx.clone(), reader_recvs.clone());
            std::thread::spawn(move || {
                set_fifo(CYCLE_PRIO);
                loop {
                    let Some(f) = recv(fd, 0) else { continue };
                    count.fetch_add(1, Relaxed);
                    if id_of(&f) == STOP_ID || tx.send(f).is_err() {
                        break;
                    }
                }
            })
        })
        .collect();
    drop(tx);

    let (mut next_ns, mut sys, mut prev_missed) = (clock_ns(libc::CLOCK_MONOTONIC), 0u64, false);
    let mut start = (0, 0, 0, 0, 0);
    for c in 0..WARMUP_CYCLES + cycles {
        next_ns += PERIOD_NS;
        sleep_until_ns(next_ns);
        sys += 1;
        let now_ns = clock_ns(libc::CLOCK_MONOTONIC);
        if now_ns > next_ns + PERIOD_NS {
            next_ns = now_ns; // a stall: re-phase rather than burst
        }
        if c == WARMUP_CYCLES {
            let t = clock_ns(libc::CLOCK_THREAD_CPUTIME_ID);
            let p = clock_ns(libc::CLOCK_PROCESS_CPUTIME_ID);
            let (n, r) = (read_counter(counter), reader_recvs.load(Relaxed));
            start = (t, p, context_switches(), r, n);
            sys = 1;
        }
        let seq = c as u32;
        if design == Design::A && prev_missed {
            // Late frames of a missed cycle would overflow the 10-datagram AF_UNIX queue.
            for &fd in &ours {
                while {
                    sys += 1;
                    recv(fd, libc::MSG_DONTWAIT).is_some()
                } {}
            }
        }
        let t0 = Instant::now();
        let deadline = t0 + DEADLINE;
        for &fd in &ours {
            s.send_drops += !send(fd, &frame(SYNC_ID, seq)) as u64;
        }
        sys += buses as u64;
        let done = match design {
            Design::A => 'all: {
                for &fd in &ours {
                    let mut got = 0;
                    while got < frames {
                        sys += 1;
                        if let Some(f) = recv(fd, libc::MSG_DONTWAIT) {
                            got += is_feedback(&f, seq) as u32;
                            continue;
                        }
                        let left = deadline.saturating_duration_since(Instant::now());
                        let ts = libc::timespec {
                            tv_sec: 0,
                            tv_nsec: left.as_nanos() as _,
                        };
                        let mut p = libc::pollfd {
                            fd,
                            events: libc::POLLIN,
                            revents: 0,
                        };
                        sys += 1;
                        if left.is_zero()
                            || unsafe { libc::ppoll(&mut p, 1, &ts, std::ptr::null()) } == 0
                        {
                            break 'all None;
                        }
                    }
                }
                Some(Instant::now())
            }
            Design::B => 'all: {
                let mut got = 0;
                while got < frames * buses as u32 {
                    let f = match rx.try_recv() {
                        Ok(f) => f,
                        Err(TryRecvError::Empty) => match rx.recv_deadline(deadline) {
                            Ok(f) => f,
                            Err(_) => break 'all None,
                        },
                        Err(TryRecvError::Disconnected) => panic!("a reader thread ended"),
                    };
                    got += is_feedback(&f, seq) as u32;
                }
                Some(Instant::now())
            }
        };
        prev_missed = done.is_none();
        for &fd in &ours {
            for axis in 0..axes {
                s.send_drops += !send(fd, &frame(COMMAND_ID + axis, seq)) as u64;
            }
        }
        sys += (buses as u32 * axes) as u64;
        if c >= WARMUP_CYCLES {
            s.missed += prev_missed as u64;
            s.exchange_ns.push(
                done.unwrap_or_else(Instant::now)
                    .duration_since(t0)
                    .as_nanos() as u64,
            );
        }
    }
    s.thread_cpu_ns += clock_ns(libc::CLOCK_THREAD_CPUTIME_ID) - start.0;
    s.process_cpu_ns += clock_ns(libc::CLOCK_PROCESS_CPUTIME_ID) - start.1;
    s.context_switches += context_switches() - start.2;
    s.syscalls += sys + reader_recvs.load(Relaxed) - start.3;
    if let Some(fd) = counter {
        *s.perf_syscalls.get_or_insert(0) += read_counter(counter) - start.4;
        unsafe { libc::close(fd) };
    }

    for &fd in &ours {
        send(fd, &frame(STOP_ID, 0));
    }
    readers
        .into_iter()
        .for_each(|r| r.join().expect("reader thread panicked"));
    let status = child.wait().expect("wait for the responder");
    assert!(status.success(), "responder failed: {status}");
    for &fd in &ours {
        unsafe { libc::close(fd) };
    }
}

/// p50, p99, p99.9, max of `ns`, in us.
fn quantiles_us(ns: &mut [u64]) -> [f64; 4] {
    ns.sort_unstable();
    let q = |p: f64| ns[((ns.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
    [q(0.5), q(0.99), q(0.999), q(1.0)]
}

/// Table columns after cycles: exchange p50, p99, p99.9, max (us), missed, then per
/// cycle: thread CPU (us), process CPU (us), context switches, syscalls counted and
/// measured (NaN when not measured).
fn columns(s: &mut Stats) -> [f64; 10] {
    let n = s.exchange_ns.len() as f64;
    let [p50, p99, p999, max] = quantiles_us(&mut s.exchange_ns);
    let per = |x: u64| x as f64 / n;
    let perf = s.perf_syscalls.map_or(f64::NAN, per);
    let (thread_cpu_us, process_cpu_us) = (per(s.thread_cpu_ns) / 1e3, per(s.process_cpu_ns) / 1e3);
    let (switches, syscalls) = (per(s.context_switches), per(s.syscalls));
    [
        p50,
        p99,
        p999,
        max,
        s.missed as f64,
        thread_cpu_us,
        process_cpu_us,
        switches,
        syscalls,
        perf,
    ]
}

/// Table cells; `ratio` prints every value with 2 decimals.
fn cells(c: &[f64], ratio: bool) -> String {
    let decimals = if ratio {
        [2; 10]
    } else {
        [1, 1, 1, 1, 0, 1, 1, 2, 1, 1]
    };
    let cell = |(v, d): (&f64, &usize)| {
        if v.is_nan() {
            "-".into()
        } else {
            format!("{v:.d$}")
        }
    };
    c.iter()
        .zip(&decimals)
        .map(cell)
        .collect::<Vec<_>>()
        .join(" | ")
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--responder") {
        let frames = args[1].parse().expect("--responder FRAMES FD...");
        let fds: Vec<RawFd> = args[2..].iter().map(|a| a.parse().expect("fd")).collect();
        return responder(frames, &fds);
    }
    let (mut seconds, mut only_buses, mut count) = (10.0f64, None::<usize>, false);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--seconds" => seconds = it.next().and_then(|v| v.parse().ok()).expect("--seconds S"),
            "--quick" => seconds = 1.0,
            "--buses" => only_buses = it.next().and_then(|v| v.parse().ok()),
            "--count-syscalls" => count = true,
            "--bench" => {} // passed by `cargo bench`
            other => panic!(
                "unknown argument {other}: --seconds S, --quick, --buses N, --count-syscalls"
            ),
        }
    }
    let fifo = set_fifo(CYCLE_PRIO);
    let locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    let mut uts: libc::utsname = unsafe { std::mem::zeroed() };
    unsafe { libc::uname(&mut uts) };
    let release = unsafe { std::ffi::CStr::from_ptr(uts.release.as_ptr()) }.to_string_lossy();
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    println!("nproc {cpus}, Linux {release}, {seconds} s per design and configuration, 1 kHz, deadline 500 us");
    let sched = if fifo {
        "SCHED_FIFO 80 (readers 80, responder 85)"
    } else {
        "NOTE: SCHED_FIFO refused, default policy"
    };
    println!(
        "scheduling: {sched}; memory {}",
        if locked {
            "locked"
        } else {
            "NOT locked (mlockall refused)"
        }
    );
    println!();
    println!("| buses | frames/bus | design | cycles | p50 us | p99 us | p99.9 us | max us | missed | cycle-thread CPU us/cycle | process CPU us/cycle | ctx switches/cycle | syscalls/cycle counted | syscalls/cycle perf |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let cycles = (seconds * 1000.0 / 2.0).round().max(1.0) as u64;
    for buses in [1usize, 2, 4]
        .into_iter()
        .filter(|b| only_buses.is_none_or(|o| o == *b))
    {
        for (axes, per_axis) in [(7u32, 1u32), (4, 2)] {
            let (mut a, mut b) = (Stats::default(), Stats::default());
            for _ in 0..2 {
                run(Design::A, buses, axes, per_axis, cycles, count, &mut a);
                run(Design::B, buses, axes, per_axis, cycles, count, &mut b);
            }
            let drops = a.send_drops + b.send_drops;
            let n = a.exchange_ns.len();
            let (ca, cb) = (columns(&mut a), columns(&mut b));
            let ratio: Vec<f64> = ca
                .iter()
                .zip(&cb)
                .map(|(a, b)| if *a > 0.0 { b / a } else { f64::NAN })
                .collect();
            let cfg = format!("| {buses} | {axes}x{per_axis} |");
            println!("{cfg} A | {n} | {} |", cells(&ca, false));
            println!("{cfg} B | {n} | {} |", cells(&cb, false));
            println!("{cfg} **B/A** | | {} |", cells(&ratio, true));
            if drops > 0 {
                println!("<!-- {drops} SYNC/command frames dropped: responder queue full -->");
            }
        }
    }
}

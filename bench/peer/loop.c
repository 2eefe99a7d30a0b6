/*
 * bench/peer/loop.c: a minimal C cycle doing rtobd's SocketCAN exchange with CiA 402
 * drives, the peer bench/peer.sh measures rtobd against (issue 15).
 *
 * What it does, in this order:
 *   - SCHED_FIFO at -p, pinned to CPU -c, mlockall(MCL_CURRENT | MCL_FUTURE) (each one
 *     fatal when refused: an unfair peer is worse than none);
 *   - one raw CAN socket on -i (non-blocking; kernel filters for the drives' TPDO1,
 *     TPDO2, EMCY, heartbeat and SDO response ids, error frames on, as rtobd's);
 *   - for each node of -n, what rtobd's bring-up does (src/rt/bringup.rs and
 *     core/src/drive/cia402/startup.rs, "standard" PDO mapping): NMT reset communication,
 *     wait for the boot-up message, the same expedited SDO writes in the same order
 *     (mode 10 = CST; RPDO1 controlword + target torque, TPDO1 statusword + torque
 *     actual + position actual, TPDO2 velocity actual, all synchronous = type 1; RPDO2-4
 *     and TPDO3-4 disabled; 0x1017 producer heartbeat; 0x1016:1 host heartbeat
 *     consumer; 0x6007 = 1; 0x1006 cycle period; 0x1400:5 RPDO1 deadline), reads the
 *     rated torque 0x6076, then NMT start;
 *   - the cycle, on an absolute deadline grid at -r Hz, for -d seconds:
 *       clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, deadline), stamp (wake-up
 *       latency = stamp - deadline); late by a period or more: count an overrun and skip
 *       the missed periods (no burst), as rtobd does;
 *       read what is queued (answers that missed the previous cycle's window: late);
 *       SYNC (0x080, 0 bytes), and the host heartbeat (0x77F, [0x05]) every -H ms;
 *       receive (ppoll + read per frame) until every axis's TPDO1 and TPDO2 are in or
 *       the receive deadline passes: SYNC time + -w x period (rtobd's rule), or with -g
 *       the period's deadline + -w x period;
 *       per axis: the CiA 402 power state machine step (rtobd's next_controlword) and a
 *       PD hold at the position where the drive became enabled (a few flops), sent as
 *       RPDO1 (controlword, target torque in per mille of 0x6076), one write each;
 *       stamp (per-cycle overhead = stamp - wake-up stamp).
 *     The drives are enabled by the cycle itself (its first cycles), as rtobd's are;
 *   - then, not measured: controlword 0 until every drive is disabled, NMT
 *     pre-operational (rtobd's take-down).
 *
 * Both quantities go into 1 us histograms (up to 100 ms, then one overflow bucket);
 * quantiles are reported at their bucket's upper edge, capped at the maximum (rtobd's
 * src/rt/histogram.rs rule). At the end one machine-readable line on stdout:
 *   peer-loop: key=value ...   (cycles, frames, missed frames, quantiles in us)
 *
 * Exit status: 0 ok, 1 usage, 2 set-up refused (socket, scheduling, memory locking),
 * 3 the responder did not answer (no boot-up, SDO timeout or abort, drives not
 * enabled, no feedback).
 *
 * Build: gcc -std=c99 -O2 -Wall -Wextra -Werror -o loop bench/peer/loop.c
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <net/if.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>

#define MAX_AXES 16
#define HOST_NODE 127u
#define NS_PER_S 1000000000ull
#define NS_PER_MS 1000000ull
#define HIST_US 100000 /* 1 us buckets up to 100 ms, then the overflow bucket */
#define ENABLE_TIMEOUT_S 10
#define DISABLE_TIMEOUT_S 3

/* CiA 402 power states (statusword decoding as core/src/drive/cia402/state.rs). */
enum state {
    ST_UNKNOWN,
    ST_NOT_READY,
    ST_SWITCH_ON_DISABLED,
    ST_READY,
    ST_SWITCHED_ON,
    ST_OPERATION_ENABLED,
    ST_QUICK_STOP,
    ST_FAULT_REACTION,
    ST_FAULT
};

struct hist {
    uint32_t n[HIST_US + 1];
    uint64_t total;
    uint64_t max_ns;
};

struct counters {
    uint64_t cycles, overruns, skipped_periods;
    uint64_t frames_out, frames_in, send_failures, receive_failures;
    uint64_t tpdo_in_window, tpdo_late, missed_frames, no_feedback_axis_cycles;
    uint64_t emcy, dropouts;
};

struct axis {
    unsigned node;
    uint32_t rated_mnm;     /* 0x6076 */
    int have_state;         /* a TPDO1 was seen */
    uint16_t sw, last_cw;
    int32_t pos;            /* increments */
    int holding;            /* in Operation enabled, PD hold active */
    int32_t hold_pos;
    int have_prev;
    int32_t prev_pos;
    uint64_t prev_sample_ns;
    double vel_rad_s;
    unsigned got;           /* this cycle's window: bit 0 TPDO1, bit 1 TPDO2 */
    int fresh;              /* a TPDO1 this cycle, queued or in the window */
};

struct opts {
    const char *ifname;
    unsigned nodes[MAX_AXES];
    unsigned n_axes;
    unsigned rate_hz;
    int prio;
    int cpu;
    double secs;
    double window;
    int grid_anchor;
    unsigned host_hb_ms, producer_hb_ms, watchdog_ms;
    double inc_per_rev;
    unsigned sdo_ms, boot_ms;
};

static struct hist wake_h, ovh_h;
static struct axis axes[MAX_AXES];
static struct opts o;
static volatile sig_atomic_t stop_requested;

/* PD hold gains at the motor: about 10 Hz, damping 0.6 on the simulated joint
 * (J = 2.6e-5 kg m^2); enough to hold it against gravity (0.025 N m). */
static const double KP_NM_PER_RAD = 0.1;
static const double KD_NM_S_PER_RAD = 2.0e-3;
static const double TORQUE_MAX_NM = 0.2;
static const double TAU = 6.283185307179586;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static uint64_t now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint64_t)t.tv_sec * NS_PER_S + (uint64_t)t.tv_nsec;
}

static struct timespec ts_of(uint64_t ns)
{
    struct timespec t;
    t.tv_sec = (time_t)(ns / NS_PER_S);
    t.tv_nsec = (long)(ns % NS_PER_S);
    return t;
}

static void sleep_until(uint64_t t_ns)
{
    struct timespec t = ts_of(t_ns);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, NULL) == EINTR)
        ;
}

static void hist_add(struct hist *h, uint64_t ns)
{
    uint64_t us = ns / 1000;
    h->n[us < HIST_US ? us : HIST_US]++;
    h->total++;
    if (ns > h->max_ns)
        h->max_ns = ns;
}

/* The num/den quantile, ns: the upper edge of its bucket, capped at the maximum. */
static uint64_t hist_q(const struct hist *h, uint64_t num, uint64_t den)
{
    uint64_t rank, seen = 0;
    size_t b;
    if (h->total == 0)
        return 0;
    rank = (h->total * num + den - 1) / den;
    if (rank < 1)
        rank = 1;
    for (b = 0; b <= HIST_US; b++) {
        seen += h->n[b];
        if (seen >= rank) {
            uint64_t upper = ((uint64_t)b + 1) * 1000;
            uint64_t cap = h->max_ns > 0 ? h->max_ns : 1;
            return b == HIST_US ? h->max_ns : (upper < cap ? upper : cap);
        }
    }
    return h->max_ns;
}

static void fail(int code, const char *fmt, ...) __attribute__((format(printf, 2, 3), noreturn));

static void fail(int code, const char *fmt, ...)
{
    va_list ap;
    fputs("peer-loop: error: ", stderr);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    exit(code);
}

/* ---- frames ------------------------------------------------------------------------ */

static int send_frame(int fd, canid_t id, const uint8_t *data, uint8_t len, struct counters *c)
{
    struct can_frame f;
    memset(&f, 0, sizeof f);
    f.can_id = id;
    f.can_dlc = len;
    if (len)
        memcpy(f.data, data, len);
    if (write(fd, &f, sizeof f) == (ssize_t)sizeof f) {
        c->frames_out++;
        return 0;
    }
    c->send_failures++;
    return -1;
}

/* One frame, waiting (ppoll) until deadline_ns: 1 a frame, 0 none by then, -1 error. */
static int recv_frame(int fd, struct can_frame *f, uint64_t deadline_ns)
{
    for (;;) {
        struct pollfd p;
        struct timespec ts;
        uint64_t t = now_ns();
        ssize_t r;
        int rc;
        p.fd = fd;
        p.events = POLLIN;
        p.revents = 0;
        ts = ts_of(deadline_ns > t ? deadline_ns - t : 0);
        rc = ppoll(&p, 1, &ts, NULL);
        if (rc < 0 && errno != EINTR)
            return -1;
        if (rc > 0) {
            r = read(fd, f, sizeof *f);
            if (r == (ssize_t)sizeof *f)
                return 1;
            if (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
                return -1;
        }
        if (now_ns() >= deadline_ns)
            return 0;
    }
}

/* A queued frame without waiting: 1 a frame, 0 none. */
static int recv_queued(int fd, struct can_frame *f)
{
    return read(fd, f, sizeof *f) == (ssize_t)sizeof *f;
}

static void drain(int fd)
{
    struct can_frame f;
    while (recv_queued(fd, &f))
        ;
}

static int open_socket(const char *ifname)
{
    struct sockaddr_can addr;
    struct can_filter filters[5 * MAX_AXES];
    can_err_mask_t err_mask = CAN_ERR_MASK;
    unsigned i, k = 0;
    int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0)
        fail(2, "socket(PF_CAN): %s", strerror(errno));
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = (int)if_nametoindex(ifname);
    if (addr.can_ifindex == 0)
        fail(2, "no CAN interface %s: %s", ifname, strerror(errno));
    for (i = 0; i < o.n_axes; i++) {
        const canid_t base[5] = {0x180, 0x280, 0x080, 0x700, 0x580};
        unsigned j;
        for (j = 0; j < 5; j++) {
            filters[k].can_id = base[j] + o.nodes[i];
            filters[k].can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG;
            k++;
        }
    }
    if (setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters, (socklen_t)(k * sizeof filters[0])) != 0 ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0)
        fail(2, "CAN socket options: %s", strerror(errno));
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0)
        fail(2, "bind %s: %s", ifname, strerror(errno));
    if (fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK) != 0)
        fail(2, "O_NONBLOCK: %s", strerror(errno));
    return fd;
}

/* ---- bring-up (not measured) --------------------------------------------------------- */

static void nmt(int fd, uint8_t command, unsigned node)
{
    struct counters scratch;
    const uint8_t d[2] = {command, (uint8_t)node};
    memset(&scratch, 0, sizeof scratch);
    if (send_frame(fd, 0x000, d, 2, &scratch) != 0)
        fail(2, "NMT command %#x to node %u not sent: %s", command, node, strerror(errno));
}

/* Expedited SDO request; the response's data bytes 4-7 in *value. */
static void sdo(int fd, unsigned node, uint8_t cs, uint16_t index, uint8_t sub, uint32_t value,
                uint32_t *answer)
{
    struct counters scratch;
    struct can_frame f;
    uint8_t d[8];
    uint64_t deadline;
    memset(&scratch, 0, sizeof scratch);
    d[0] = cs;
    d[1] = (uint8_t)index;
    d[2] = (uint8_t)(index >> 8);
    d[3] = sub;
    d[4] = (uint8_t)value;
    d[5] = (uint8_t)(value >> 8);
    d[6] = (uint8_t)(value >> 16);
    d[7] = (uint8_t)(value >> 24);
    drain(fd);
    if (send_frame(fd, 0x600 + node, d, 8, &scratch) != 0)
        fail(2, "SDO request to node %u not sent: %s", node, strerror(errno));
    deadline = now_ns() + o.sdo_ms * NS_PER_MS;
    for (;;) {
        int r = recv_frame(fd, &f, deadline);
        if (r < 0)
            fail(2, "receive: %s", strerror(errno));
        if (r == 0)
            fail(3, "node %u: no SDO answer for %04x:%u within %u ms (is the responder running?)",
                 node, index, sub, o.sdo_ms);
        if (f.can_id != 0x580 + node || f.can_dlc != 8 || f.data[1] != d[1] || f.data[2] != d[2] ||
            f.data[3] != sub)
            continue;
        if (f.data[0] == 0x80)
            fail(3, "node %u: SDO abort %02x%02x%02x%02x for %04x:%u", node, f.data[7], f.data[6],
                 f.data[5], f.data[4], index, sub);
        if (answer)
            *answer = (uint32_t)f.data[4] | (uint32_t)f.data[5] << 8 | (uint32_t)f.data[6] << 16 |
                      (uint32_t)f.data[7] << 24;
        return;
    }
}

static void sdo_write(int fd, unsigned node, uint16_t index, uint8_t sub, uint32_t value, unsigned bytes)
{
    /* 0x23, 0x27, 0x2B, 0x2F: expedited download of 4, 3, 2, 1 bytes. */
    sdo(fd, node, (uint8_t)(0x23 | (4 - bytes) << 2), index, sub, value, NULL);
}

static uint32_t sdo_read(int fd, unsigned node, uint16_t index, uint8_t sub)
{
    uint32_t v = 0;
    sdo(fd, node, 0x40, index, sub, 0, &v);
    return v;
}

static void bring_up(int fd, struct axis *a)
{
    struct can_frame f;
    const unsigned n = a->node;
    const uint32_t off = 0x80000000u;
    uint64_t deadline;
    const struct {
        uint16_t index;
        uint8_t sub;
        uint32_t value;
        uint8_t bytes;
    } plan[] = {
        {0x6060, 0, 10, 1},
        /* RPDO1: controlword + target torque, synchronous */
        {0x1400, 1, off | (0x200 + n), 4},
        {0x1600, 0, 0, 1},
        {0x1600, 1, 0x60400010, 4},
        {0x1600, 2, 0x60710010, 4},
        {0x1600, 0, 2, 1},
        {0x1400, 2, 1, 1},
        {0x1400, 1, 0x200 + n, 4},
        /* TPDO1: statusword + torque actual + position actual, every SYNC */
        {0x1800, 1, off | (0x180 + n), 4},
        {0x1A00, 0, 0, 1},
        {0x1A00, 1, 0x60410010, 4},
        {0x1A00, 2, 0x60770010, 4},
        {0x1A00, 3, 0x60640020, 4},
        {0x1A00, 0, 3, 1},
        {0x1800, 2, 1, 1},
        {0x1800, 1, 0x180 + n, 4},
        /* TPDO2: velocity actual, every SYNC */
        {0x1801, 1, off | (0x280 + n), 4},
        {0x1A01, 0, 0, 1},
        {0x1A01, 1, 0x606C0020, 4},
        {0x1A01, 0, 1, 1},
        {0x1801, 2, 1, 1},
        {0x1801, 1, 0x280 + n, 4},
        /* unused PDOs off */
        {0x1401, 1, off | (0x300 + n), 4},
        {0x1402, 1, off | (0x400 + n), 4},
        {0x1403, 1, off | (0x500 + n), 4},
        {0x1802, 1, off | (0x380 + n), 4},
        {0x1803, 1, off | (0x480 + n), 4},
        /* supervision, as rtobd configures it */
        {0x1017, 0, o.producer_hb_ms, 2},
        {0x1016, 1, HOST_NODE << 16 | o.watchdog_ms, 4},
        {0x6007, 0, 1, 2},
        {0x1006, 0, 1000000u / o.rate_hz, 4},
        {0x1400, 5, o.watchdog_ms, 2},
    };
    size_t i;
    drain(fd);
    nmt(fd, 0x82, n); /* reset communication */
    deadline = now_ns() + o.boot_ms * NS_PER_MS;
    for (;;) {
        int r = recv_frame(fd, &f, deadline);
        if (r < 0)
            fail(2, "receive: %s", strerror(errno));
        if (r == 0)
            fail(3, "node %u: no boot-up message within %u ms of NMT reset communication (is the responder running on %s?)",
                 n, o.boot_ms, o.ifname);
        if (f.can_id == 0x700 + n && f.can_dlc == 1 && f.data[0] == 0)
            break;
    }
    for (i = 0; i < sizeof plan / sizeof plan[0]; i++)
        sdo_write(fd, n, plan[i].index, plan[i].sub, plan[i].value, plan[i].bytes);
    a->rated_mnm = sdo_read(fd, n, 0x6076, 0);
    if (a->rated_mnm == 0)
        fail(3, "node %u: rated torque 0x6076 is 0", n);
    nmt(fd, 0x01, n); /* start */
}

/* ---- the cycle ------------------------------------------------------------------------ */

static enum state state_of(uint16_t sw)
{
    switch (sw & 0x4F) {
    case 0x00: return ST_NOT_READY;
    case 0x40: return ST_SWITCH_ON_DISABLED;
    case 0x0F: return ST_FAULT_REACTION;
    case 0x08: return ST_FAULT;
    default: break;
    }
    switch (sw & 0x6F) {
    case 0x21: return ST_READY;
    case 0x23: return ST_SWITCHED_ON;
    case 0x27: return ST_OPERATION_ENABLED;
    case 0x07: return ST_QUICK_STOP;
    default: return ST_UNKNOWN;
    }
}

/* The controlword towards Operation enabled (rtobd's next_controlword). */
static uint16_t enable_step(enum state s, uint16_t last)
{
    switch (s) {
    case ST_FAULT: return (last & 0x80) ? 0x0000 : 0x0080; /* fault reset on a rising edge */
    case ST_SWITCH_ON_DISABLED: return 0x0006;             /* shutdown */
    case ST_READY: return 0x0007;                           /* switch on */
    case ST_SWITCHED_ON:                                    /* enable operation */
    case ST_OPERATION_ENABLED: return 0x000F;
    default: return 0x0000;                                 /* disable voltage */
    }
}

static void on_frame(const struct can_frame *f, int in_window, uint64_t sample_ns, struct counters *c)
{
    canid_t id = f->can_id & CAN_SFF_MASK;
    unsigned i;
    c->frames_in++;
    if (f->can_id & (CAN_ERR_FLAG | CAN_EFF_FLAG | CAN_RTR_FLAG))
        return;
    for (i = 0; i < o.n_axes; i++) {
        struct axis *a = &axes[i];
        if (id == 0x180 + a->node && f->can_dlc == 8) {
            int32_t pos = (int32_t)((uint32_t)f->data[4] | (uint32_t)f->data[5] << 8 |
                                    (uint32_t)f->data[6] << 16 | (uint32_t)f->data[7] << 24);
            a->sw = (uint16_t)(f->data[0] | f->data[1] << 8);
            a->pos = pos;
            a->have_state = 1;
            a->fresh = 1;
            if (a->have_prev && sample_ns > a->prev_sample_ns)
                a->vel_rad_s = (double)(int32_t)((uint32_t)pos - (uint32_t)a->prev_pos) *
                               (TAU / o.inc_per_rev) / ((double)(sample_ns - a->prev_sample_ns) * 1e-9);
            a->have_prev = 1;
            a->prev_pos = pos;
            a->prev_sample_ns = sample_ns;
            if (!in_window)
                c->tpdo_late++;
            else if (!(a->got & 1)) {
                a->got |= 1;
                c->tpdo_in_window++;
            }
            return;
        }
        if (id == 0x280 + a->node && f->can_dlc == 4) {
            /* velocity actual: exchanged as rtobd does, not used (neither does rtobd) */
            if (!in_window)
                c->tpdo_late++;
            else if (!(a->got & 2)) {
                a->got |= 2;
                c->tpdo_in_window++;
            }
            return;
        }
        if (id == 0x080 + a->node) {
            if (f->can_dlc >= 2 && (f->data[0] | f->data[1]))
                c->emcy++;
            return;
        }
    }
    /* heartbeats and anything else the filters let through: counted in frames_in only */
}

static int all_in(void)
{
    unsigned i;
    for (i = 0; i < o.n_axes; i++)
        if (axes[i].got != 3)
            return 0;
    return 1;
}

struct loop {
    int fd;
    uint64_t period_ns, window_ns, host_hb_ns;
    uint64_t deadline_ns, last_hb_ns, prev_sync_ns;
};

/* One cycle; `enable` asks for Operation enabled (else disable voltage). */
static void cycle(struct loop *L, int enable, struct counters *c, int record)
{
    struct can_frame f;
    uint64_t woke, late, deadline, sync_ns, rx_deadline;
    unsigned i;

    sleep_until(L->deadline_ns);
    woke = now_ns();
    deadline = L->deadline_ns;
    late = woke > deadline ? woke - deadline : 0;
    if (record)
        hist_add(&wake_h, late);
    if (late >= L->period_ns) {
        uint64_t skipped = late / L->period_ns;
        c->overruns++;
        c->skipped_periods += skipped;
        L->deadline_ns += (skipped + 1) * L->period_ns;
    } else {
        L->deadline_ns += L->period_ns;
    }

    for (i = 0; i < o.n_axes; i++) {
        axes[i].got = 0;
        axes[i].fresh = 0;
    }
    /* Answers that missed the previous window: the previous SYNC's samples. */
    while (recv_queued(L->fd, &f))
        on_frame(&f, 0, L->prev_sync_ns, c);

    sync_ns = now_ns();
    send_frame(L->fd, 0x080, NULL, 0, c);
    if (sync_ns - L->last_hb_ns >= L->host_hb_ns) {
        const uint8_t operational = 0x05;
        send_frame(L->fd, 0x700 + HOST_NODE, &operational, 1, c);
        L->last_hb_ns = sync_ns;
    }
    rx_deadline = (o.grid_anchor ? deadline : sync_ns) + L->window_ns;
    while (!all_in()) {
        int r = recv_frame(L->fd, &f, rx_deadline);
        if (r <= 0) {
            if (r < 0)
                c->receive_failures++;
            break;
        }
        on_frame(&f, 1, sync_ns, c);
    }
    L->prev_sync_ns = sync_ns;

    for (i = 0; i < o.n_axes; i++) {
        struct axis *a = &axes[i];
        enum state s = a->have_state ? state_of(a->sw) : ST_UNKNOWN;
        uint16_t cw = (enable && a->have_state) ? enable_step(s, a->last_cw) : 0x0000;
        int16_t pm = 0;
        uint8_t d[4];
        c->missed_frames += (unsigned)!(a->got & 1) + (unsigned)!(a->got & 2);
        c->no_feedback_axis_cycles += (unsigned)!a->fresh;
        if (enable && s == ST_OPERATION_ENABLED) {
            double e_rad, tq, x;
            if (!a->holding) {
                a->holding = 1;
                a->hold_pos = a->pos;
            }
            e_rad = (double)(int32_t)((uint32_t)a->hold_pos - (uint32_t)a->pos) * (TAU / o.inc_per_rev);
            tq = KP_NM_PER_RAD * e_rad - KD_NM_S_PER_RAD * a->vel_rad_s;
            tq = tq > TORQUE_MAX_NM ? TORQUE_MAX_NM : tq < -TORQUE_MAX_NM ? -TORQUE_MAX_NM : tq;
            x = tq * 1e6 / (double)a->rated_mnm;
            pm = (int16_t)(x >= 0 ? x + 0.5 : x - 0.5);
        } else {
            if (a->holding && enable)
                c->dropouts++;
            a->holding = 0;
        }
        a->last_cw = cw;
        d[0] = (uint8_t)cw;
        d[1] = (uint8_t)(cw >> 8);
        d[2] = (uint8_t)pm;
        d[3] = (uint8_t)((uint16_t)pm >> 8);
        send_frame(L->fd, 0x200 + a->node, d, 4, c);
    }
    if (record)
        hist_add(&ovh_h, now_ns() - woke);
    c->cycles++;
}

/* ---- command line and main ------------------------------------------------------------ */

static void usage(const char *argv0)
{
    fprintf(stderr,
            "usage: %s [-i IFACE] [-n NODES] [-r HZ] [-p PRIO] [-c CPU] [-d SECONDS] [-w FRACTION] [-g]\n"
            "          [-H HOST_HB_MS] [-b DRIVE_HB_MS] [-W WATCHDOG_MS] [-k INC_PER_REV] [-s SDO_MS] [-B BOOT_MS]\n"
            "  -i  CAN interface (default vcan0)\n"
            "  -n  CiA 402 node ids, comma separated (1,2)\n"
            "  -r  cycle rate, Hz (1000)\n"
            "  -p  SCHED_FIFO priority (80)\n"
            "  -c  CPU to pin the loop to (0; -1: not pinned)\n"
            "  -d  seconds of cycles measured, enabling included (10)\n"
            "  -w  receive window after the SYNC, fraction of the period (0.9)\n"
            "  -g  start the receive window at the period's deadline, not at the SYNC\n"
            "  -H  host heartbeat period, ms (50)\n"
            "  -b  drive heartbeat 0x1017, ms (666)\n"
            "  -W  drive watchdogs 0x1016:1 and 0x1400:5, ms (1000)\n"
            "  -k  encoder increments per motor revolution, for the PD hold (1003846)\n"
            "  -s  SDO timeout, ms (2000)\n"
            "  -B  boot-up timeout, ms (10000)\n",
            argv0);
    exit(1);
}

static double num(const char *s, const char *what, double lo, double hi)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end != '\0' || !(v >= lo && v <= hi))
        fail(1, "%s: `%s` is not a number in [%g, %g]", what, s, lo, hi);
    return v;
}

static void parse(int argc, char **argv)
{
    int ch;
    o.ifname = "vcan0";
    o.nodes[0] = 1;
    o.nodes[1] = 2;
    o.n_axes = 2;
    o.rate_hz = 1000;
    o.prio = 80;
    o.cpu = 0;
    o.secs = 10;
    o.window = 0.9;
    o.host_hb_ms = 50;
    o.producer_hb_ms = 666;
    o.watchdog_ms = 1000;
    o.inc_per_rev = 1003846;
    o.sdo_ms = 2000;
    o.boot_ms = 10000;
    while ((ch = getopt(argc, argv, "i:n:r:p:c:d:w:gH:b:W:k:s:B:h")) != -1) {
        switch (ch) {
        case 'i': o.ifname = optarg; break;
        case 'n': {
            char *s = optarg, *tok;
            o.n_axes = 0;
            while ((tok = strtok(s, ",")) != NULL) {
                s = NULL;
                if (o.n_axes == MAX_AXES)
                    fail(1, "-n: at most %d nodes", MAX_AXES);
                o.nodes[o.n_axes++] = (unsigned)num(tok, "-n", 1, 126);
            }
            if (o.n_axes == 0)
                fail(1, "-n: no node id");
            break;
        }
        case 'r': o.rate_hz = (unsigned)num(optarg, "-r", 1, 20000); break;
        case 'p': o.prio = (int)num(optarg, "-p", 1, 99); break;
        case 'c': o.cpu = (int)num(optarg, "-c", -1, CPU_SETSIZE - 1); break;
        case 'd': o.secs = num(optarg, "-d", 0.001, 1e6); break;
        case 'w': o.window = num(optarg, "-w", 0.01, 1.0); break;
        case 'g': o.grid_anchor = 1; break;
        case 'H': o.host_hb_ms = (unsigned)num(optarg, "-H", 1, 65535); break;
        case 'b': o.producer_hb_ms = (unsigned)num(optarg, "-b", 1, 65535); break;
        case 'W': o.watchdog_ms = (unsigned)num(optarg, "-W", 1, 65535); break;
        case 'k': o.inc_per_rev = num(optarg, "-k", 1, 1e12); break;
        case 's': o.sdo_ms = (unsigned)num(optarg, "-s", 1, 600000); break;
        case 'B': o.boot_ms = (unsigned)num(optarg, "-B", 1, 600000); break;
        default: usage(argv[0]);
        }
    }
    if (optind != argc)
        usage(argv[0]);
}

static void realtime(void)
{
    struct sched_param sp;
    if (o.cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET((size_t)o.cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) != 0)
            fail(2, "CPU affinity %d refused: %s", o.cpu, strerror(errno));
    }
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = o.prio;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        fail(2, "SCHED_FIFO %d refused: %s (run as root or grant CAP_SYS_NICE)", o.prio, strerror(errno));
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        fail(2, "mlockall refused: %s (grant CAP_IPC_LOCK or raise the memlock limit)", strerror(errno));
    /* Touch the histograms now: no page faults in the cycle. */
    memset(&wake_h, 0, sizeof wake_h);
    memset(&ovh_h, 0, sizeof ovh_h);
}

static double us(uint64_t ns)
{
    return (double)ns / 1000.0;
}

int main(int argc, char **argv)
{
    struct loop L;
    struct counters run, scratch;
    struct sigaction sa;
    uint64_t t0, end_ns, enable_by;
    int64_t enabled_after = -1;
    unsigned i;

    parse(argc, argv);
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    realtime();
    memset(&L, 0, sizeof L);
    L.fd = open_socket(o.ifname);
    for (i = 0; i < o.n_axes; i++) {
        axes[i].node = o.nodes[i];
        bring_up(L.fd, &axes[i]);
    }
    fprintf(stderr, "peer-loop: %u drive(s) on %s configured and started; %u Hz, SCHED_FIFO %d, CPU %d, %.0f s\n",
            o.n_axes, o.ifname, o.rate_hz, o.prio, o.cpu, o.secs);

    memset(&run, 0, sizeof run);
    memset(&scratch, 0, sizeof scratch);
    L.period_ns = NS_PER_S / o.rate_hz;
    L.window_ns = (uint64_t)((double)L.period_ns * o.window + 0.5);
    L.host_hb_ns = o.host_hb_ms * NS_PER_MS;
    t0 = now_ns();
    L.deadline_ns = t0 + L.period_ns;
    L.prev_sync_ns = t0;
    end_ns = t0 + (uint64_t)(o.secs * 1e9);
    enable_by = t0 + ENABLE_TIMEOUT_S * NS_PER_S;
    /* The measured run: the drives are enabled in its first cycles, as rtobd's are. */
    while (!stop_requested && now_ns() < end_ns) {
        cycle(&L, 1, &run, 1);
        if (enabled_after < 0) {
            int all = 1;
            for (i = 0; i < o.n_axes; i++)
                all &= axes[i].holding;
            if (all)
                enabled_after = (int64_t)run.cycles;
            else if (now_ns() > enable_by)
                break;
        }
    }
    /* Not measured: disable, then back to pre-operational. */
    {
        uint64_t until = now_ns() + DISABLE_TIMEOUT_S * NS_PER_S;
        int disabled = 0;
        while (!disabled && now_ns() < until) {
            cycle(&L, 0, &scratch, 0);
            disabled = 1;
            for (i = 0; i < o.n_axes; i++) {
                enum state s = axes[i].have_state ? state_of(axes[i].sw) : ST_UNKNOWN;
                disabled &= s != ST_OPERATION_ENABLED && s != ST_SWITCHED_ON && s != ST_READY &&
                            s != ST_QUICK_STOP;
            }
        }
        for (i = 0; i < o.n_axes; i++)
            nmt(L.fd, 0x80, axes[i].node);
    }
    if (enabled_after < 0) {
        for (i = 0; i < o.n_axes; i++)
            fprintf(stderr, "peer-loop: node %u: %s statusword %#06x\n", axes[i].node,
                    axes[i].have_state ? "last" : "no TPDO1 ever,", axes[i].sw);
        fail(3, "the drives did not all reach Operation enabled within %d s%s", ENABLE_TIMEOUT_S,
             stop_requested ? " (stopped by a signal)" : "");
    }
    if (run.tpdo_in_window == 0)
        fail(3, "no feedback frame arrived in any receive window");

    printf("peer-loop: axes=%u rate_hz=%u prio=%d cpu=%d window=%.3f anchor=%s cycles=%" PRIu64
           " overruns=%" PRIu64 " skipped_periods=%" PRIu64 " enabled_after_cycles=%" PRId64
           " frames_out=%" PRIu64 " frames_in=%" PRIu64 " tpdo_expected=%" PRIu64 " tpdo_in_window=%" PRIu64
           " missed_frames=%" PRIu64 " late_frames=%" PRIu64 " no_feedback_axis_cycles=%" PRIu64
           " send_failures=%" PRIu64 " receive_failures=%" PRIu64 " emcy=%" PRIu64 " dropouts=%" PRIu64
           " wake_p50_us=%.1f wake_p90_us=%.1f wake_p99_us=%.1f wake_p999_us=%.1f wake_max_us=%.1f"
           " ovh_p50_us=%.1f ovh_p90_us=%.1f ovh_p99_us=%.1f ovh_p999_us=%.1f ovh_max_us=%.1f\n",
           o.n_axes, o.rate_hz, o.prio, o.cpu, o.window, o.grid_anchor ? "deadline" : "sync", run.cycles,
           run.overruns, run.skipped_periods, enabled_after, run.frames_out, run.frames_in,
           run.cycles * o.n_axes * 2, run.tpdo_in_window, run.missed_frames, run.tpdo_late,
           run.no_feedback_axis_cycles, run.send_failures, run.receive_failures, run.emcy, run.dropouts,
           us(hist_q(&wake_h, 1, 2)), us(hist_q(&wake_h, 9, 10)), us(hist_q(&wake_h, 99, 100)),
           us(hist_q(&wake_h, 999, 1000)), us(wake_h.max_ns), us(hist_q(&ovh_h, 1, 2)),
           us(hist_q(&ovh_h, 9, 10)), us(hist_q(&ovh_h, 99, 100)), us(hist_q(&ovh_h, 999, 1000)),
           us(ovh_h.max_ns));
    return 0;
}

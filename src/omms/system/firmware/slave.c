/*
 * The omms slave firmware (slave.h, docs/protocol.md, version 2): the rate servo, the
 * watchdog and the protocol end of one motor's slave. C99, no heap, no OS calls, no
 * global state.
 *
 * The slave is polled: handle() answers each request addressed to it as its frame
 * completes (in omms_slave_rx or omms_slave_rx_timeout); a SYNC latches the snapshot that
 * POLL returns; omms_slave_step() only runs the servo and adds to the latch window.
 */
#include "slave.h"

#include <float.h>
#include <math.h>
#include <string.h>

/* The wire's f64 is IEEE-754 binary64, little-endian; this code assumes the C double is
   that format (64 bits, a 53-bit significand) and copies its bits through a uint64_t. */
typedef char omms_double_is_64_bits[sizeof(double) == 8 && sizeof(uint64_t) == 8 ? 1 : -1];
typedef char omms_double_is_binary64[DBL_MANT_DIG == 53 && DBL_MAX_EXP == 1024 ? 1 : -1];

/* Payload lengths. */
#define LEN_HELLO 1
#define LEN_HELLO_ACK 2
#define LEN_SYNC 4
#define LEN_POLL 0
#define LEN_STATUS 22
#define LEN_SETPOINT 24
#define LEN_RESET 0
#define LEN_ACK 3
#define LEN_VERSION_READ 0
#define LEN_VERSION 5
#define LEN_CONFIG_READ 1
#define LEN_CONFIG 9
#define LEN_ERROR 2

/* --------------------------------------------------------------------- CRC */

uint16_t omms_crc16(const uint8_t *p, int n)
{
    uint16_t crc = 0xFFFF;
    int i, b;
    if (p == NULL)
        return crc;
    for (i = 0; i < n; i++) {
        crc ^= (uint16_t)((uint16_t)p[i] << 8);
        for (b = 0; b < 8; b++) {
            if (crc & 0x8000)
                crc = (uint16_t)((uint16_t)(crc << 1) ^ 0x1021);
            else
                crc = (uint16_t)(crc << 1);
        }
    }
    return crc;
}

/* --------------------------------------------------------------------- little-endian fields */

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)((v >> 8) & 0xFFu);
    p[2] = (uint8_t)((v >> 16) & 0xFFu);
    p[3] = (uint8_t)(v >> 24);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

static void put_f64(uint8_t *p, double x)
{
    uint64_t u;
    int i;
    memcpy(&u, &x, sizeof u);
    for (i = 0; i < 8; i++)
        p[i] = (uint8_t)((u >> (8 * i)) & 0xFFu);
}

static double get_f64(const uint8_t *p)
{
    uint64_t u = 0;
    double x;
    int i;
    for (i = 0; i < 8; i++)
        u |= (uint64_t)p[i] << (8 * i);
    memcpy(&x, &u, sizeof x);
    return x;
}

static uint16_t saturate16(uint32_t v)
{
    return v > 0xFFFFu ? (uint16_t)0xFFFFu : (uint16_t)v;
}

/* --------------------------------------------------------------------- replies */

/* Queue one frame of this slave's (its address, its seq); dropped whole if it does not fit
   (the seq is then not used). */
static void queue(omms_slave *s, uint8_t type, const uint8_t *payload, uint8_t len)
{
    uint8_t *f;
    uint16_t crc;
    int total = (int)len + OMMS_OVERHEAD;
    if ((int)s->tx_n + total > OMMS_TX_CAPACITY) {
        s->counters.tx_dropped++;
        return;
    }
    f = s->tx + s->tx_n;
    f[0] = OMMS_START;
    f[1] = s->config.address;
    f[2] = type;
    f[3] = len;
    f[4] = s->tx_seq;
    if (len > 0)
        memcpy(f + 5, payload, len);
    crc = omms_crc16(f + 1, 4 + (int)len);
    f[5 + len] = (uint8_t)(crc >> 8);
    f[6 + len] = (uint8_t)(crc & 0xFFu);
    s->tx_n = (uint16_t)(s->tx_n + total);
    s->tx_seq = (uint8_t)(s->tx_seq + 1);
}

/* A rejected frame: counted, and answered with ERROR (code, detail) if answer. */
static void reject(omms_slave *s, int answer, uint8_t code, uint8_t detail)
{
    uint8_t p[LEN_ERROR];
    s->counters.rejected++;
    if (!answer)
        return;
    p[0] = code;
    p[1] = detail;
    queue(s, OMMS_ERROR, p, LEN_ERROR);
}

static void ack(omms_slave *s, uint8_t seq, uint8_t result)
{
    uint8_t p[LEN_ACK];
    p[0] = seq;
    p[1] = result;
    p[2] = omms_slave_flags(s);
    queue(s, OMMS_ACK, p, LEN_ACK);
}

uint8_t omms_slave_flags(const omms_slave *s)
{
    uint8_t f = 0;
    if (s->clipped)
        f |= OMMS_FLAG_CLIPPED;
    if (s->safe)
        f |= OMMS_FLAG_WATCHDOG;
    if (s->safe || !s->has_setpoint || !s->config_ok)
        f |= OMMS_FLAG_SAFE;
    if (!s->has_setpoint)
        f |= OMMS_FLAG_NO_SETPOINT;
    if (s->booted)
        f |= OMMS_FLAG_BOOT;
    return f;
}

uint16_t omms_slave_bad_frames(const omms_slave *s)
{
    /* Each term saturated first, so that the sum cannot wrap. */
    uint32_t sum = (uint32_t)saturate16(s->counters.corrupted) +
                   (uint32_t)saturate16(s->counters.oversize) +
                   (uint32_t)saturate16(s->counters.timed_out) +
                   (uint32_t)saturate16(s->counters.rejected);
    return saturate16(sum);
}

/* The snapshot of power-up, before any SYNC. */
static void latch_none(omms_slave *s)
{
    s->latched_tick = OMMS_NO_TICK;
    s->latched_count = 0;
    s->latched_mean = 0.0;
    s->latched_flags = omms_slave_flags(s);
    s->latched_setpoint_seq = s->setpoint_seq;
    s->latched_bad_frames = omms_slave_bad_frames(s);
    s->latched_watchdog_trips = saturate16(s->watchdog_trips);
}

/* A SYNC(tick) completed, with the encoder at count: the snapshot POLL returns; the
   window of the mean and CLIPPED restarts, and so does the resend rule's (slave.h). */
static void latch(omms_slave *s, uint32_t tick, int32_t count)
{
    s->latched_tick = tick;
    s->latched_count = count;
    s->latched_mean = s->output_n ? s->output_sum / (double)s->output_n : 0.0;
    s->latched_flags = omms_slave_flags(s);
    s->latched_setpoint_seq = s->setpoint_seq;
    s->latched_bad_frames = omms_slave_bad_frames(s);
    s->latched_watchdog_trips = saturate16(s->watchdog_trips);
    s->output_sum = 0.0;
    s->output_n = 0;
    s->clipped = 0;
    s->resend_armed = 0;
}

static void send_status(omms_slave *s)
{
    uint8_t p[LEN_STATUS];
    put_u32(p, s->latched_tick);
    put_u32(p + 4, (uint32_t)s->latched_count);    /* two's complement on the wire */
    put_f64(p + 8, s->latched_mean);
    p[16] = s->latched_flags;
    p[17] = s->latched_setpoint_seq;
    put_u16(p + 18, s->latched_bad_frames);
    put_u16(p + 20, s->latched_watchdog_trips);
    queue(s, OMMS_STATUS, p, LEN_STATUS);
}

/* CONFIG_READ's value of item (0 .. OMMS_CONFIG_ITEMS - 1). */
static double config_item(const omms_slave *s, uint8_t item)
{
    const omms_slave_config *c = &s->config;
    switch (item) {
    case 0: return (double)c->kind;
    case 1: return c->counts_per_rad;
    case 2: return c->dt;
    case 3: return c->kp;
    case 4: return c->ki;
    case 5: return c->gain;
    case 6: return c->limit;
    case 7: return c->watchdog;
    case 8: return c->ramp ? 1.0 : 0.0;
    default: return s->config_ok ? 1.0 : 0.0;
    }
}

/* RESET (docs/protocol.md, "SETPOINT and ACK"): leaves the safe state, clears BOOT (the
   master has seen the restart and re-based its count), the set-point and the integral;
   the encoder count, the rate estimate, the counters, setpoint_seq and the trips go on. */
static void reset(omms_slave *s)
{
    s->booted = 0;
    s->safe = 0;
    s->has_setpoint = 0;
    s->resend_armed = 0;      /* the last SETPOINT taken is undone: a resend of it is new */
    s->integral = 0.0;
    s->feedforward = 0.0;
    s->rate = 0.0;
    s->slope = 0.0;
    s->since = 0;
}

/* --------------------------------------------------------------------- frames */

static int device_to_master(uint8_t type)
{
    return type == OMMS_HELLO_ACK || type == OMMS_STATUS || type == OMMS_ACK ||
           type == OMMS_SENSOR_REPORT || type == OMMS_VERSION || type == OMMS_CONFIG ||
           type == OMMS_ERROR;
}

/* A broadcast frame (never answered): SYNC and RESET are taken, anything else rejected. */
static void handle_broadcast(omms_slave *s, uint8_t type, uint8_t len, const uint8_t *p)
{
    if (type == OMMS_SYNC && len == LEN_SYNC)
        latch(s, get_u32(p), s->rx_count);
    else if (type == OMMS_RESET && len == LEN_RESET)
        reset(s);
    else
        reject(s, 0, 0, 0);
}

/* A frame addressed to this slave: exactly one answer, but for SYNC (none). */
static void handle_request(omms_slave *s, uint8_t type, uint8_t len, uint8_t seq,
                           const uint8_t *p)
{
    int want;
    switch (type) {
    case OMMS_HELLO: want = LEN_HELLO; break;
    case OMMS_SYNC: want = LEN_SYNC; break;
    case OMMS_POLL: want = LEN_POLL; break;
    case OMMS_SETPOINT: want = LEN_SETPOINT; break;
    case OMMS_RESET: want = LEN_RESET; break;
    case OMMS_VERSION_READ: want = LEN_VERSION_READ; break;
    case OMMS_CONFIG_READ: want = LEN_CONFIG_READ; break;
    default:
        /* An unknown type, or one a slave does not serve (SENSOR_REQUEST, WAIT, ...). */
        reject(s, 1, OMMS_ERR_TYPE, type);
        return;
    }
    if ((int)len != want) {
        reject(s, 1, OMMS_ERR_LENGTH, type);
        return;
    }
    switch (type) {
    case OMMS_HELLO:
        if (p[0] != OMMS_PROTOCOL_VERSION) {
            reject(s, 1, OMMS_ERR_VERSION, p[0]);
        } else {
            uint8_t r[LEN_HELLO_ACK];
            r[0] = OMMS_PROTOCOL_VERSION;
            r[1] = s->config.kind;
            queue(s, OMMS_HELLO_ACK, r, LEN_HELLO_ACK);
        }
        break;
    case OMMS_SYNC:
        /* A SYNC is the master's to broadcast; addressed, it latches this slave alone and,
           as every SYNC, is not answered. */
        latch(s, get_u32(p), s->rx_count);
        break;
    case OMMS_POLL:
        send_status(s);
        break;
    case OMMS_SETPOINT: {
        double ff = get_f64(p), rate = get_f64(p + 8), slope = get_f64(p + 16);
        if (!isfinite(ff) || !isfinite(rate) || !isfinite(slope)) {
            reject(s, 1, OMMS_ERR_VALUE, type);
        } else if (s->safe) {
            s->counters.ignored++;              /* until RESET */
            ack(s, seq, OMMS_ACK_SAFE);
        } else if (s->resend_armed && seq == s->setpoint_seq) {
            s->counters.duplicates++;           /* its first copy was taken: the ramp and */
            ack(s, seq, OMMS_ACK_DUPLICATE);    /* the watchdog are not restarted */
        } else {
            s->feedforward = ff;
            s->rate = rate;
            s->slope = slope;
            s->since = 0;                       /* restarts the ramp and the watchdog */
            s->has_setpoint = 1;
            s->setpoint_seq = seq;
            s->resend_armed = 1;
            ack(s, seq, OMMS_ACK_TAKEN);
        }
        break;
    }
    case OMMS_RESET:
        reset(s);
        ack(s, seq, OMMS_ACK_TAKEN);
        break;
    case OMMS_VERSION_READ: {
        uint8_t r[LEN_VERSION];
        r[0] = OMMS_PROTOCOL_VERSION;
        r[1] = s->config.kind;
        r[2] = OMMS_FIRMWARE_MAJOR;
        r[3] = OMMS_FIRMWARE_MINOR;
        r[4] = OMMS_FIRMWARE_PATCH;
        queue(s, OMMS_VERSION, r, LEN_VERSION);
        break;
    }
    default: /* OMMS_CONFIG_READ */
        if (p[0] >= OMMS_CONFIG_ITEMS) {
            reject(s, 1, OMMS_ERR_ITEM, p[0]);
        } else {
            uint8_t r[LEN_CONFIG];
            r[0] = p[0];
            put_f64(r + 1, config_item(s, p[0]));
            queue(s, OMMS_CONFIG, r, LEN_CONFIG);
        }
        break;
    }
}

/* A frame whose CRC matched; f points at its start byte. */
static void handle(omms_slave *s, const uint8_t *f)
{
    uint8_t addr = f[1], type = f[2], len = f[3], seq = f[4];
    s->counters.frames_ok++;
    if (device_to_master(type)) {
        /* Another device's answer, or an echo of this one's, whatever its address: never
           answered, so that no two devices can start talking to each other. */
        s->counters.not_for_me++;
    } else if (addr == OMMS_ADDR_BROADCAST) {
        handle_broadcast(s, type, len, f + 5);
    } else if (addr != s->config.address || addr == OMMS_ADDR_SIMULATOR) {
        s->counters.not_for_me++;
    } else {
        handle_request(s, type, len, seq, f + 5);
    }
}

/* Drop the first k bytes of the frame buffer. */
static void drop(omms_slave *s, int k)
{
    int n = s->rx_n;
    if (k >= n) {
        s->rx_n = 0;
        return;
    }
    memmove(s->rx, s->rx + k, (size_t)(n - k));
    s->rx_n = (uint8_t)(n - k);
}

/* Consume what the buffer holds: frames, rejections, up to the next incomplete frame.
   Leaves the buffer empty or starting with a start byte. */
static void parse(omms_slave *s)
{
    for (;;) {
        int i = 0, len, total;
        uint16_t crc;
        while (i < s->rx_n && s->rx[i] != OMMS_START)
            i++;
        if (i > 0)
            drop(s, i);
        if (s->rx_n < 5)
            return;
        len = s->rx[3];
        if (len > OMMS_MAX_PAYLOAD) {
            s->counters.oversize++;
            drop(s, 1);               /* search again from the byte after the rejected start */
            continue;
        }
        total = len + OMMS_OVERHEAD;
        if (s->rx_n < total)
            return;
        crc = (uint16_t)(((uint16_t)s->rx[5 + len] << 8) | s->rx[6 + len]);
        if (omms_crc16(s->rx + 1, 4 + len) != crc) {
            s->counters.corrupted++;
            drop(s, 1);
            continue;
        }
        handle(s, s->rx);
        drop(s, total);
    }
}

void omms_slave_rx(omms_slave *s, const uint8_t *bytes, int n, int32_t encoder_count)
{
    int i;
    if (bytes == NULL || n <= 0)
        return;
    s->rx_count = encoder_count;
    for (i = 0; i < n; i++) {
        uint8_t b = bytes[i];
        s->counters.bytes++;
        if (s->rx_n == 0 && b != OMMS_START)
            continue;                 /* between frames: only a start byte matters */
        if (s->rx_n >= OMMS_MAX_FRAME)
            drop(s, 1);               /* cannot happen: parse() leaves at most 38 bytes */
        s->rx[s->rx_n++] = b;
        parse(s);
    }
}

void omms_slave_rx_timeout(omms_slave *s)
{
    /* Each round drops one start byte, so this ends within OMMS_MAX_FRAME rounds. */
    while (s->rx_n > 0) {
        s->counters.timed_out++;
        drop(s, 1);                   /* the partial frame's start byte */
        parse(s);                     /* its other bytes may hold frames, or another part */
    }
}

int omms_slave_partial(const omms_slave *s)
{
    return s->rx_n > 0;
}

int omms_slave_tx(omms_slave *s, uint8_t *out, int cap)
{
    int n;
    if (out == NULL || cap <= 0)
        return 0;
    n = s->tx_n < cap ? s->tx_n : cap;
    memcpy(out, s->tx, (size_t)n);
    memmove(s->tx, s->tx + n, (size_t)(s->tx_n - n));
    s->tx_n = (uint16_t)(s->tx_n - n);
    return n;
}

/* --------------------------------------------------------------------- the servo */

int omms_slave_init(omms_slave *s, const omms_slave_config *c)
{
    memset(s, 0, sizeof *s);
    s->config = *c;
    s->config_ok = 1;
    s->booted = 1;                    /* every STATUS carries BOOT until a RESET */
    if (!(isfinite(c->dt) && c->dt > 0.0) ||
        !(isfinite(c->counts_per_rad) && c->counts_per_rad > 0.0) ||
        !isfinite(c->kp) || !isfinite(c->ki) || !isfinite(c->gain) ||
        !(isfinite(c->limit) && c->limit >= 0.0) ||
        !(isfinite(c->watchdog) && c->watchdog >= 0.0) ||
        c->kind > OMMS_KIND_JOINT || c->address == OMMS_ADDR_MASTER ||
        c->address == OMMS_ADDR_SIMULATOR || c->address == OMMS_ADDR_BROADCAST)
        s->config_ok = 0;
    if (s->config_ok && c->watchdog > 0.0) {
        /* The first step k (0 at the first step after a SETPOINT) with k dt >= watchdog,
           with a relative tolerance of 1e-9 for watchdog/dt that is an integer but for
           rounding (0.05 / 0.001). */
        double q = c->watchdog / c->dt;
        uint32_t k;
        if (q >= 4.0e9) {
            k = 4000000000u;
        } else {
            k = (uint32_t)q;
            if ((double)k < q - 1e-9 * q)
                k++;
            if (k == 0)
                k = 1;
        }
        s->watchdog_steps = k;
    }
    latch_none(s);
    return s->config_ok ? 0 : -1;
}

double omms_slave_step(omms_slave *s, int32_t encoder_count)
{
    const omms_slave_config *c = &s->config;
    double out = 0.0;
    uint8_t clipped = 0;
    s->count = encoder_count;
    if (s->config_ok) {
        double angle = (double)encoder_count / c->counts_per_rad;
        double measured = s->started ? (angle - s->previous) / c->dt : 0.0;
        s->previous = angle;
        s->started = 1;
        s->measured = measured;
        if (s->safe || !s->has_setpoint) {
            out = 0.0;
        } else if (s->watchdog_steps != 0 && s->since >= s->watchdog_steps) {
            s->safe = 1;              /* the watchdog: brake, latch, count */
            s->integral = 0.0;
            s->watchdog_trips++;
            out = 0.0;
        } else {
            double sv = c->ramp ? (double)s->since * c->dt : 0.0;
            double e = s->rate + s->slope * sv - measured;
            s->integral = s->integral + e * c->dt;
            s->error = e;
            if (c->kind == OMMS_KIND_JOINT)
                out = s->feedforward + c->gain * (c->kp * e + c->ki * s->integral);
            else
                out = s->feedforward + c->kp * e + c->ki * s->integral;
            if (c->limit > 0.0) {
                if (out > c->limit) {
                    out = c->limit;
                    clipped = 1;
                } else if (out < -c->limit) {
                    out = -c->limit;
                    clipped = 1;
                }
            }
            if (s->since < 0xFFFFFFFFu)
                s->since++;
        }
    }
    s->output = out;
    s->last_clipped = clipped;
    if (clipped)
        s->clipped = 1;
    if (s->output_n < 0xFFFFFFFFu) { /* 49 days at 1 kHz without a SYNC: the mean stops */
        s->output_sum += out;
        s->output_n++;
    }
    return out;
}

int omms_slave_size(void)
{
    return (int)sizeof(omms_slave);
}

int omms_slave_config_size(void)
{
    return (int)sizeof(omms_slave_config);
}

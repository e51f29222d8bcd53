/*
 * The omms slave firmware: one motor's rate servo and its end of the wire protocol
 * (docs/protocol.md, protocol version 2; firmware version 2.0.0).
 *
 * Portable C99: no heap, no OS calls, no global state; every byte of state lives in an
 * omms_slave the caller owns. Only <stdint.h>, <string.h>, <float.h> and <math.h> are used.
 *
 * The caller (a microcontroller's main loop and its interrupts, or the POSIX bench shell
 * slave_posix.c) does:
 *
 *     omms_slave s;
 *     omms_slave_init(&s, &config);
 *     for (;;) {
 *         on bytes received:   omms_slave_rx(&s, bytes, n, encoder_count_now);
 *         on the line idle for t_ib while omms_slave_partial(&s):  omms_slave_rx_timeout(&s);
 *         every dt:            output = omms_slave_step(&s, encoder_count);  // the H-bridge
 *         at once:             n = omms_slave_tx(&s, buffer, sizeof buffer);  // send it
 *     }
 *
 * The slave is polled (docs/protocol.md, "Who talks when"): it answers only a frame
 * addressed to it, never a broadcast, with exactly one frame, queued by omms_slave_rx (or
 * omms_slave_rx_timeout) as the frame that asks for it completes; omms_slave_step never
 * queues anything. What it answers:
 *
 *     HELLO (its version)     HELLO_ACK (2, kind), or ERROR VERSION
 *     POLL                    STATUS: the snapshot of the last SYNC (below)
 *     SETPOINT                ACK (seq, TAKEN | DUPLICATE | SAFE, flags), or ERROR VALUE
 *     RESET                   ACK (seq, 0, flags)
 *     VERSION_READ            VERSION (2, kind, 2, 0, 0)
 *     CONFIG_READ (item)      CONFIG (item, value), or ERROR ITEM
 *     SYNC                    nothing (it latches)
 *     a wrong length          ERROR LENGTH; an unknown type, or one it does not serve
 *                             (SENSOR_REQUEST, WAIT, ...): ERROR TYPE
 *
 * A broadcast SYNC or RESET is taken, unanswered; any other broadcast is rejected
 * (counted in bad_frames), unanswered. A frame for another address (the simulator's
 * 0xFE included), and a frame of a device-to-master type whatever its address, is
 * "not for me": counted, never answered.
 *
 * SYNC latches: when a SYNC frame completes, the slave snapshots its tick, the encoder
 * count given to the omms_slave_rx call that completed it (the count at the moment its
 * last byte was received: on the robot the UART interrupt reads the encoder's timer),
 * the mean of the outputs of the steps since the previous latch (their sum divided by
 * their number, 0 if none), CLIPPED (a step since the previous latch clipped), the other
 * flags, setpoint_seq, bad_frames and watchdog_trips; the sum, the number and CLIPPED
 * restart. Every POLL returns that snapshot until the next SYNC. A step at the same
 * instant as the SYNC is the caller's to order: rx before step puts the step after the
 * latch (docs/protocol.md, "SYNC and what a device latches"). Before the first SYNC the
 * snapshot has tick 0xFFFFFFFF, count 0, mean 0 and the power-up flags and counters.
 *
 * SETPOINT: a seq equal to the last SETPOINT taken, with no SYNC (and no RESET) since, is a
 * resend whose ACK was lost: ACK DUPLICATE, not taken again (the ramp and the watchdog go
 * on). In the safe state: ACK SAFE, ignored. A non-finite value: ERROR VALUE, rejected.
 * RESET (addressed: ACK; broadcast: unanswered) leaves the safe state and clears BOOT,
 * the set-point (NO_SETPOINT) and the integral; it keeps the encoder count and the rate
 * estimate, the counters, setpoint_seq and the trip count. omms_slave_init (power-up, a
 * restart) clears everything and sets BOOT, which every STATUS carries until a RESET.
 * A slave with an invalid configuration answers everything and holds its output at 0.
 *
 * The receiver (docs/protocol.md, "Receiving") keeps at most one frame's bytes, from a
 * start byte; after an oversize length or a CRC mismatch it searches again from the byte
 * after the rejected start. omms_slave_rx_timeout is the inter-byte timeout: the line has
 * been idle for t_ib (35 bit times; 0.5 ms without a baud rate) while part of a frame is
 * held: the partial frame's start byte is dropped (timed_out) and the bytes after it are
 * searched in the same way (a whole frame among them is handled, a SYNC latching the
 * count of the last omms_slave_rx), again for each part found, until nothing is held.
 * Without it, a truncated frame takes the next frames' bytes as its own.
 *
 * The servo (docs/protocol.md, "The slave"), at each step:
 *
 *     measured = (count/counts_per_rad - previous) / dt      (0 at the first step)
 *     e        = rate + slope * s - measured                 s = k dt, k the steps since
 *     I        = I + e * dt                                    the SETPOINT (0 without ramp)
 *     joint:   output = clip(feedforward + gain * (kp * e + ki * I), +-limit)
 *     wheel:   output = clip(feedforward + kp * e + ki * I, +-limit)
 *
 * evaluated in this order, in double, so that a compiler without floating-point
 * contraction (-ffp-contract=off) gives the bits of omms.kernels.slaves.servo's joint
 * branch (and its wheel branch's but for the per-wheel set-point's last bits).
 */
#ifndef OMMS_SLAVE_H
#define OMMS_SLAVE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define OMMS_PROTOCOL_VERSION 2
#define OMMS_FIRMWARE_MAJOR 2
#define OMMS_FIRMWARE_MINOR 0
#define OMMS_FIRMWARE_PATCH 0
#define OMMS_START 0x7E
#define OMMS_MAX_PAYLOAD 32
#define OMMS_OVERHEAD 7                          /* start, 4 header bytes, the CRC's 2 */
#define OMMS_MAX_FRAME (OMMS_MAX_PAYLOAD + OMMS_OVERHEAD)
#define OMMS_TX_CAPACITY 256                     /* bytes of replies waiting to be sent */

/* Addresses. */
#define OMMS_ADDR_MASTER 0x00
#define OMMS_ADDR_SIMULATOR 0xFE                 /* lockstep runs only: never a slave's */
#define OMMS_ADDR_BROADCAST 0xFF

/* Message types. */
#define OMMS_HELLO 0x01
#define OMMS_HELLO_ACK 0x02
#define OMMS_SYNC 0x03
#define OMMS_STATUS 0x04
#define OMMS_POLL 0x05
#define OMMS_SETPOINT 0x10
#define OMMS_RESET 0x11
#define OMMS_ACK 0x12
#define OMMS_SENSOR_REQUEST 0x20
#define OMMS_SENSOR_REPORT 0x21
#define OMMS_VERSION_READ 0x30
#define OMMS_VERSION 0x31
#define OMMS_CONFIG_READ 0x32
#define OMMS_CONFIG 0x33
#define OMMS_WAIT 0x40                           /* master <-> simulator (lockstep): a */
#define OMMS_TIME 0x41                           /* slave never sees them; to it they are */
#define OMMS_BYE 0x42                            /* types it does not serve */
#define OMMS_ERROR 0x7F

/* STATUS (and ACK) flags. */
#define OMMS_FLAG_CLIPPED 0x01      /* the limit clipped the output in a step since the latch */
#define OMMS_FLAG_WATCHDOG 0x02     /* the watchdog tripped: the slave is in its safe state */
#define OMMS_FLAG_SAFE 0x04         /* the output is held at 0 (safe state, no set-point, or
                                       an invalid configuration) */
#define OMMS_FLAG_NO_SETPOINT 0x08  /* no SETPOINT taken since power-up or the last RESET */
#define OMMS_FLAG_BOOT 0x10         /* set by power-up (omms_slave_init, which a restart is: the
                                       encoder count started again from 0), cleared by RESET
                                       only: every STATUS in between carries it. */

/* ACK results. */
#define OMMS_ACK_TAKEN 0
#define OMMS_ACK_DUPLICATE 1
#define OMMS_ACK_SAFE 2

/* ERROR codes. */
#define OMMS_ERR_VERSION 1
#define OMMS_ERR_LENGTH 2
#define OMMS_ERR_TYPE 3
#define OMMS_ERR_ITEM 4
#define OMMS_ERR_VALUE 5

/* Kinds (HELLO_ACK, VERSION, CONFIG item 0). */
#define OMMS_KIND_WHEEL 0
#define OMMS_KIND_JOINT 1

/* CONFIG_READ items 0 .. OMMS_CONFIG_ITEMS - 1: kind, counts_per_rad, dt, kp, ki, gain,
   limit, watchdog, ramp (0/1), valid (0/1). */
#define OMMS_CONFIG_ITEMS 10

/* The tick of the snapshot before the first SYNC. */
#define OMMS_NO_TICK 0xFFFFFFFFu

/* The slave's configuration (flashed, not sent). */
typedef struct {
    uint8_t address;        /* 0x01..0x06 on the robot (any value but 0x00, 0xFE, 0xFF) */
    uint8_t kind;           /* OMMS_KIND_WHEEL or OMMS_KIND_JOINT */
    double counts_per_rad;  /* encoder counts per rad of the output shaft, > 0 */
    double dt;              /* s, the servo period (the step interval), > 0 */
    double kp;              /* 1/s (joint) or V s/rad (wheel) */
    double ki;              /* 1/s^2 (joint) or V/rad (wheel) */
    double gain;            /* a joint's nominal inertia M1_ii (kg m^2); 1 for a wheel */
    double limit;           /* V or N m, the output limit; 0 for none */
    double watchdog;        /* s without a SETPOINT before the safe state; 0 for none */
    uint8_t ramp;           /* 1: the set-point ramps with its slope; 0: held */
} omms_slave_config;

/* What the parser and the frame handler counted since power-up. */
typedef struct {
    uint32_t bytes;         /* bytes received */
    uint32_t frames_ok;     /* frames whose CRC matched (whoever they were for) */
    uint32_t corrupted;     /* CRC mismatches */
    uint32_t oversize;      /* a length byte over OMMS_MAX_PAYLOAD */
    uint32_t timed_out;     /* partial frames dropped by omms_slave_rx_timeout */
    uint32_t rejected;      /* for this slave: an unknown type, a wrong length, a wrong
                               version, a non-finite SETPOINT, an unknown CONFIG item (each
                               answered with ERROR); or a broadcast other than SYNC and
                               RESET, or of a wrong length (unanswered) */
    uint32_t not_for_me;    /* another device's address, or a device-to-master type */
    uint32_t ignored;       /* SETPOINTs that arrived in the safe state (ACK SAFE) */
    uint32_t duplicates;    /* SETPOINTs acknowledged as resends (ACK DUPLICATE) */
    uint32_t tx_dropped;    /* replies dropped because the transmit buffer was full */
} omms_slave_counters;

typedef struct {
    omms_slave_config config;
    int32_t config_ok;      /* 0: the configuration was invalid, the output is held at 0 */
    uint32_t watchdog_steps;  /* the watchdog trips at the step with k >= this (0: never) */

    /* The set-point (the last SETPOINT taken) and the servo. */
    double feedforward;     /* V or N m */
    double rate;            /* rad/s */
    double slope;           /* rad/s^2 */
    double integral;        /* rad, I */
    double previous;        /* rad, the encoder angle at the last step */
    double measured;        /* rad/s, the last measured rate */
    double error;           /* rad/s, the last e */
    double output;          /* V or N m, the last output (after the limit) */
    uint32_t since;         /* k: steps since the last SETPOINT (saturates) */
    int32_t count;          /* the encoder count of the last step */
    uint8_t started;        /* a previous step exists */
    uint8_t has_setpoint;   /* a SETPOINT was taken since power-up or RESET */
    uint8_t safe;           /* the safe state (the watchdog's), left only by RESET */
    uint8_t setpoint_seq;   /* the seq of the last SETPOINT taken (0: none since power-up) */
    uint8_t booted;         /* 1 from power-up until a RESET (the BOOT flag) */
    uint8_t resend_armed;   /* 1: a SETPOINT of seq setpoint_seq now is a resend (a SETPOINT
                               was taken and no SYNC or RESET came since) */
    uint8_t last_clipped;   /* the last step clipped its output */
    uint8_t clipped;        /* a step since the last latch clipped (CLIPPED) */

    /* The latch window: the outputs of the steps since the last latch. */
    double output_sum;
    uint32_t output_n;

    /* The snapshot of the last SYNC (what POLL's STATUS carries). */
    uint32_t latched_tick;  /* OMMS_NO_TICK before the first SYNC */
    int32_t latched_count;
    double latched_mean;
    uint8_t latched_flags;
    uint8_t latched_setpoint_seq;
    uint16_t latched_bad_frames;
    uint16_t latched_watchdog_trips;

    uint8_t tx_seq;         /* the seq of the next frame this slave sends */
    int32_t rx_count;       /* the encoder count given to the last omms_slave_rx */
    uint32_t watchdog_trips;
    omms_slave_counters counters;

    /* The parser: the bytes of the frame being read, the first one a start byte. */
    uint8_t rx[OMMS_MAX_FRAME];
    uint8_t rx_n;
    /* The replies waiting to be sent. */
    uint8_t tx[OMMS_TX_CAPACITY];
    uint16_t tx_n;
} omms_slave;

/* CRC-16/CCITT-FALSE (0x1021, initial 0xFFFF, no reflection, no final XOR). */
uint16_t omms_crc16(const uint8_t *p, int n);

/* Power-up (a restart is one too): clears every byte of state and sets BOOT (until a
   RESET); the snapshot is the one before any SYNC. Returns 0, or -1 for an invalid
   configuration (dt or counts_per_rad not positive and finite, a negative or non-finite
   limit or watchdog, a non-finite kp, ki or gain, a kind other than 0 or 1, address
   0x00, 0xFE or 0xFF): such a slave answers as any other but holds its output at 0 for
   ever. */
int omms_slave_init(omms_slave *s, const omms_slave_config *c);

/* Bytes received, any number, any chunking (n <= 0: nothing); encoder_count is the
   encoder count at the moment these bytes are received, latched if a SYNC completes in
   them. Queues the answers to the requests they complete, at once. */
void omms_slave_rx(omms_slave *s, const uint8_t *bytes, int n, int32_t encoder_count);

/* The line has been idle for the inter-byte timeout: while part of a frame is held, drop
   its start byte (counted as timed_out) and search the bytes after it for frames, as after
   a CRC error (a whole frame among them is handled; a SYNC latches the count given to the
   last omms_slave_rx); a part found again is dropped the same way (the line is still
   idle), until nothing is held. Nothing held: nothing happens. */
void omms_slave_rx_timeout(omms_slave *s);

/* 1 if part of a frame is held (what omms_slave_rx_timeout would drop), else 0: the
   caller's inter-byte timer need only run while this is 1. */
int omms_slave_partial(const omms_slave *s);

/* One servo period with the encoder's count since power-up; returns the output. Adds
   the output to the latch window (and CLIPPED if it clipped); queues nothing. */
double omms_slave_step(omms_slave *s, int32_t encoder_count);

/* Copies up to cap pending bytes into out and drops them from the queue; returns how many. */
int omms_slave_tx(omms_slave *s, uint8_t *out, int cap);

/* The flags as they stand now (an ACK carries them; a SYNC latches them): CLIPPED (since
   the last latch), WATCHDOG, SAFE, NO_SETPOINT and, from power-up until a RESET, BOOT.
   Reading them changes nothing. */
uint8_t omms_slave_flags(const omms_slave *s);

/* corrupted + oversize + timed_out + rejected, each saturated at 65535 and the sum
   saturating at 65535 (STATUS's bad_frames, as it stands now). */
uint16_t omms_slave_bad_frames(const omms_slave *s);

/* sizeof(omms_slave) and sizeof(omms_slave_config), for bindings that mirror the structs. */
int omms_slave_size(void);
int omms_slave_config_size(void);

#ifdef __cplusplus
}
#endif

#endif /* OMMS_SLAVE_H */

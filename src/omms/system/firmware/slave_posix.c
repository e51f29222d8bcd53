/*
 * A bench harness for the omms slave firmware on a POSIX machine (slave.h; docs/protocol.md,
 * protocol version 2).
 *
 * It runs one slave on a serial device: it opens DEVICE (a serial port such as
 * /dev/ttyUSB0, or a pseudo-terminal), puts it in raw mode (8N1, no flow control, no
 * echo, no translation), and loops: the bytes that arrive go to omms_slave_rx with the
 * current encoder count, omms_slave_step runs every dt on the monotonic clock, and the
 * slave's pending answers are written back to the device at once. The slave is polled:
 * it answers only the frames addressed to it (HELLO, POLL, SETPOINT, RESET, VERSION_READ,
 * CONFIG_READ; one answer each, pending as soon as the frame is read) and never a
 * broadcast; a SYNC (broadcast) latches the count and the mean output that the next
 * POLL's STATUS carries.
 *
 * The inter-byte timeout (docs/protocol.md, "Receiving"): when the slave holds part of a
 * frame and no byte has come for t_ib, the harness calls omms_slave_rx_timeout (which
 * drops every part held: all its bytes are that old, and hands on the whole frames among
 * them), so that a frame cut short does not take the next frames' bytes as its own. t_ib is 35 bit times at --baud
 * (17.5 us at 2,000,000 baud), and 0.5 ms without --baud (a pseudo-terminal has no baud
 * rate); the harness waits for it with select()'s timeout, so on a PC it is t_ib plus the
 * scheduler's latency.
 *
 * A PC has no encoder and no H-bridge: the encoder count is 0, or, with
 * --counts-from-stdin, the last integer read from a line of standard input (one count
 * per line, e.g. fed by a simulator), given to both omms_slave_rx (the count a SYNC
 * latches) and omms_slave_step; the output goes nowhere (its mean reaches the master in
 * STATUS, as on the robot).
 *
 *   omms_slave_posix DEVICE [--address N] [--kind wheel|joint] [--counts-per-rad K]
 *       [--dt S] [--kp X] [--ki X] [--gain X] [--limit X] [--watchdog S] [--ramp 0|1]
 *       [--baud B] [--duration S] [--counts-from-stdin]
 *
 * --baud sets the device's rate (9600 to 4,000,000: the rates this system's termios
 * has, among 9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
 * 1000000, 1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000; another is a
 * usage error) and t_ib. It prints "ready" on standard output once the device is open,
 * and the slave's counters when it stops: after --duration seconds (0, the default:
 * never), on SIGINT or SIGTERM, or when the device hangs up. Exit status 0, or 2 for a
 * usage or device error.
 */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE 1           /* glibc: CRTSCTS */

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "slave.h"

static volatile sig_atomic_t stop_requested = 0;

static void on_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int usage(const char *msg)
{
    fprintf(stderr, "omms_slave_posix: %s\n"
            "usage: omms_slave_posix DEVICE [--address N] [--kind wheel|joint] "
            "[--counts-per-rad K] [--dt S] [--kp X] [--ki X] [--gain X] [--limit X] "
            "[--watchdog S] [--ramp 0|1] [--baud B] [--duration S] [--counts-from-stdin]\n",
            msg);
    return 2;
}

static int parse_double(const char *text, double *out)
{
    char *end;
    errno = 0;
    *out = strtod(text, &end);
    return errno == 0 && end != text && *end == '\0';
}

/* The termios code of a baud rate, or B0 if this system has none for it. */
static speed_t baud_code(long baud)
{
    switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
#ifdef B57600
    case 57600: return B57600;
#endif
#ifdef B115200
    case 115200: return B115200;
#endif
#ifdef B230400
    case 230400: return B230400;
#endif
#ifdef B460800
    case 460800: return B460800;
#endif
#ifdef B500000
    case 500000: return B500000;
#endif
#ifdef B576000
    case 576000: return B576000;
#endif
#ifdef B921600
    case 921600: return B921600;
#endif
#ifdef B1000000
    case 1000000: return B1000000;
#endif
#ifdef B1152000
    case 1152000: return B1152000;
#endif
#ifdef B1500000
    case 1500000: return B1500000;
#endif
#ifdef B2000000
    case 2000000: return B2000000;
#endif
#ifdef B2500000
    case 2500000: return B2500000;
#endif
#ifdef B3000000
    case 3000000: return B3000000;
#endif
#ifdef B3500000
    case 3500000: return B3500000;
#endif
#ifdef B4000000
    case 4000000: return B4000000;
#endif
    default: return B0;
    }
}

/* Raw mode: 8 data bits, no parity, 1 stop bit, no flow control, no echo, no line
   editing, no translation; the baud rate if baud > 0 (checked by the caller). */
static void make_raw(int fd, long baud)
{
    struct termios t;
    if (tcgetattr(fd, &t) != 0) {
        fprintf(stderr, "omms_slave_posix: not a terminal (%s); used as it is\n",
                strerror(errno));
        return;
    }
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL |
                             IXON | IXOFF);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB | CSTOPB);
#ifdef CRTSCTS
    t.c_cflag &= ~(tcflag_t)CRTSCTS;
#endif
    t.c_cflag |= (tcflag_t)(CS8 | CLOCAL | CREAD);
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    if (baud > 0) {
        speed_t code = baud_code(baud);
        cfsetispeed(&t, code);
        cfsetospeed(&t, code);
    }
    if (tcsetattr(fd, TCSANOW, &t) != 0)
        fprintf(stderr, "omms_slave_posix: tcsetattr: %s\n", strerror(errno));
}

int main(int argc, char **argv)
{
    omms_slave_config cfg;
    omms_slave slave;
    const char *device = NULL;
    double duration = 0.0, start, next, now, t_ib, last_byte = 0.0;
    long baud = 0;
    int from_stdin = 0, stdin_open, fd, i;
    int32_t count = 0;
    char line[64];
    size_t line_n = 0;
    uint8_t buf[512], out[OMMS_TX_CAPACITY];
    int out_n = 0, out_off = 0;
    unsigned long overruns = 0;
    struct sigaction sa;
    const char *why = "duration";

    memset(&cfg, 0, sizeof cfg);
    cfg.address = 0x01;
    cfg.kind = OMMS_KIND_WHEEL;
    cfg.counts_per_rad = 1000.0;
    cfg.dt = 0.001;
    cfg.gain = 1.0;
    cfg.watchdog = 0.05;
    cfg.ramp = 1;

    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        double x;
        if (strcmp(a, "--counts-from-stdin") == 0) {
            from_stdin = 1;
            continue;
        }
        if (a[0] != '-') {
            if (device != NULL)
                return usage("more than one device");
            device = a;
            continue;
        }
        if (v == NULL)
            return usage("an option without its value");
        i++;
        if (strcmp(a, "--kind") == 0) {
            if (strcmp(v, "wheel") == 0 || strcmp(v, "0") == 0)
                cfg.kind = OMMS_KIND_WHEEL;
            else if (strcmp(v, "joint") == 0 || strcmp(v, "1") == 0)
                cfg.kind = OMMS_KIND_JOINT;
            else
                return usage("--kind is wheel or joint");
            continue;
        }
        if (!parse_double(v, &x))
            return usage("an option's value is not a number");
        if (strcmp(a, "--address") == 0) {
            if (x < 1 || x > 253 || x != (double)(int)x)
                return usage("--address is an integer in 1..253");
            cfg.address = (uint8_t)x;
        } else if (strcmp(a, "--counts-per-rad") == 0) {
            cfg.counts_per_rad = x;
        } else if (strcmp(a, "--dt") == 0) {
            cfg.dt = x;
        } else if (strcmp(a, "--kp") == 0) {
            cfg.kp = x;
        } else if (strcmp(a, "--ki") == 0) {
            cfg.ki = x;
        } else if (strcmp(a, "--gain") == 0) {
            cfg.gain = x;
        } else if (strcmp(a, "--limit") == 0) {
            cfg.limit = x;
        } else if (strcmp(a, "--watchdog") == 0) {
            cfg.watchdog = x;
        } else if (strcmp(a, "--ramp") == 0) {
            cfg.ramp = x != 0.0;
        } else if (strcmp(a, "--baud") == 0) {
            if (!(x >= 9600.0 && x <= 4000000.0) || x != (double)(long)x ||
                baud_code((long)x) == B0)
                return usage("--baud is a rate this system's termios has (9600 .. 4000000)");
            baud = (long)x;
        } else if (strcmp(a, "--duration") == 0) {
            duration = x;
        } else {
            return usage("unknown option");
        }
    }
    if (device == NULL)
        return usage("no device");
    if (omms_slave_init(&slave, &cfg) != 0)
        return usage("invalid configuration (dt and counts per rad > 0, limit and "
                     "watchdog >= 0)");
    /* The inter-byte timeout: 3.5 characters of 10 bits at the baud rate, else 0.5 ms. */
    t_ib = baud > 0 ? 35.0 / (double)baud : 0.5e-3;

    fd = open(device, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd < 0) {
        fprintf(stderr, "omms_slave_posix: %s: %s\n", device, strerror(errno));
        return 2;
    }
    make_raw(fd, baud);
    if (from_stdin) {
        int fl = fcntl(STDIN_FILENO, F_GETFL);
        if (fl >= 0)
            fcntl(STDIN_FILENO, F_SETFL, fl | O_NONBLOCK);
    }
    stdin_open = from_stdin;

    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    printf("ready\n");
    fflush(stdout);

    start = now_s();
    next = start;
    while (!stop_requested) {
        fd_set rd, wr;
        struct timeval tv;
        double wait;
        int maxfd = fd, r;

        now = now_s();
        if (duration > 0.0 && now - start >= duration)
            break;
        wait = next - now;
        if (omms_slave_partial(&slave) && last_byte + t_ib - now < wait)
            wait = last_byte + t_ib - now;   /* wake for the inter-byte timeout */
        if (wait < 0.0)
            wait = 0.0;
        tv.tv_sec = (time_t)wait;
        tv.tv_usec = (suseconds_t)((wait - (double)tv.tv_sec) * 1e6);
        FD_ZERO(&rd);
        FD_ZERO(&wr);
        FD_SET(fd, &rd);
        if (out_n > out_off)
            FD_SET(fd, &wr);
        if (stdin_open) {
            FD_SET(STDIN_FILENO, &rd);
            if (STDIN_FILENO > maxfd)
                maxfd = STDIN_FILENO;
        }
        r = select(maxfd + 1, &rd, &wr, NULL, &tv);
        if (r < 0) {
            if (errno == EINTR)
                continue;
            fprintf(stderr, "omms_slave_posix: select: %s\n", strerror(errno));
            break;
        }
        if (r > 0 && FD_ISSET(fd, &rd)) {
            ssize_t n;
            int hung_up = 0, first = 1;
            for (;;) {
                n = read(fd, buf, sizeof buf);
                if (n > 0) {
                    omms_slave_rx(&slave, buf, (int)n, count);
                    last_byte = now_s();
                    first = 0;
                    continue;
                }
                /* Raw mode (VMIN = VTIME = 0): 0 once the bytes are drained; 0 at once, or
                   an error such as EIO, when the other end has hung up. */
                if ((n == 0 && first) ||
                    (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR))
                    hung_up = 1;
                break;
            }
            if (hung_up) {
                why = "hang-up";
                break;
            }
        }
        if (r > 0 && stdin_open && FD_ISSET(STDIN_FILENO, &rd)) {
            char c;
            for (;;) {
                ssize_t n = read(STDIN_FILENO, &c, 1);
                if (n == 0) {
                    stdin_open = 0;   /* keep the last count */
                    break;
                }
                if (n < 0)
                    break;
                if (c == '\n') {
                    char *end;
                    long v;
                    line[line_n] = '\0';
                    errno = 0;
                    v = strtol(line, &end, 10);
                    if (errno == 0 && end != line && v >= INT32_MIN && v <= INT32_MAX)
                        count = (int32_t)v;
                    line_n = 0;
                } else if (line_n + 1 < sizeof line) {
                    line[line_n++] = c;
                }
            }
        }
        now = now_s();
        /* The line idle for t_ib with part of a frame held: drop it (and any part that its
           bytes still hold: they are as old), and handle what frames its bytes hold. */
        if (omms_slave_partial(&slave) && now - last_byte >= t_ib)
            omms_slave_rx_timeout(&slave);
        while (now >= next) {
            omms_slave_step(&slave, count);
            next += cfg.dt;
            if (now - next > 100.0 * cfg.dt) {   /* far behind (suspended): resynchronise */
                next = now + cfg.dt;
                overruns++;
            }
        }
        if (out_n == out_off) {
            out_n = omms_slave_tx(&slave, out, (int)sizeof out);
            out_off = 0;
        }
        while (out_n > out_off) {
            ssize_t w = write(fd, out + out_off, (size_t)(out_n - out_off));
            if (w <= 0)
                break;                /* EAGAIN: the rest goes when the device is writable */
            out_off += (int)w;
        }
    }
    if (stop_requested)
        why = "signal";
    close(fd);
    printf("stopped (%s): bytes=%lu frames_ok=%lu corrupted=%lu oversize=%lu timed_out=%lu "
           "rejected=%lu not_for_me=%lu ignored=%lu duplicates=%lu tx_dropped=%lu "
           "watchdog_trips=%lu overruns=%lu\n", why,
           (unsigned long)slave.counters.bytes, (unsigned long)slave.counters.frames_ok,
           (unsigned long)slave.counters.corrupted, (unsigned long)slave.counters.oversize,
           (unsigned long)slave.counters.timed_out, (unsigned long)slave.counters.rejected,
           (unsigned long)slave.counters.not_for_me, (unsigned long)slave.counters.ignored,
           (unsigned long)slave.counters.duplicates, (unsigned long)slave.counters.tx_dropped,
           (unsigned long)slave.watchdog_trips, overruns);
    return 0;
}

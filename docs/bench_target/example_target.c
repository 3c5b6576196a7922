/*
 * Copyright 2026 edob_hydraulics maintainers
 *
 * Licensed under the Apache License, Version 2.0 (the "License");
 * you may not use this file except in compliance with the License.
 * You may obtain a copy of the License at
 *
 *     http://www.apache.org/licenses/LICENSE-2.0
 *
 * Unless required by applicable law or agreed to in writing, software
 * distributed under the License is distributed on an "AS IS" BASIS,
 * WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
 * See the License for the specific language governing permissions and
 * limitations under the License.
 */

/**
 * @file example_target.c
 * @brief A minimal rig target over POSIX UDP: the loop an integrator starts from.
 *
 *     example_target LISTEN_HOST:PORT BRIDGE_HOST:PORT [DURATION_S [WATCHDOG_SAMPLES]]
 *
 * Every 1 ms on absolute deadlines (clock_nanosleep, CLOCK_MONOTONIC) it takes the command
 * datagrams that came meanwhile (from the bridge's address only; the newest valid one
 * drives the valve), runs the safety controller of edob_bench.h (watchdog, arming) and
 * the stroke and pressure limits, steps a fake plant (the position integrates the valve
 * voltage, the pressures stand still), and sends one measurement packet to the bridge.
 * A sample taken a whole period late is not made up: its sequence number is skipped.
 * DURATION_S 0 (the default) runs until SIGINT or SIGTERM; WATCHDOG_SAMPLES defaults to
 * 10 (10 ms). It prints "example_target: listening on HOST:PORT" once bound (PORT 0: the
 * port chosen), a line when the valve is armed or disarmed and at each watchdog trip, and
 * one summary line at exit. On a real rig replace plant_step() and read_counts() by the
 * D/A and the A/D, and run the loop at a realtime priority.
 */
#define _POSIX_C_SOURCE 200809L

#include "edob_bench.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#define NAME "example_target"
#define PERIOD_NS 1000000LL        /* 1 ms sample time */
#define NS_PER_S 1000000000LL
#define DATAGRAM_BYTES 2048        /* a longer datagram arrives cut: wrong_size all the same */

/* The converters of the bench_emulator defaults (docs/BENCH_PROTOCOL.md, Channel scaling). */
#define ADC_HIGH 65535             /* 16-bit unipolar A/D */
#define POSITION_SPAN 0.7          /* [m] position A/D over 0 .. 0.7 m */
#define PRESSURE_SPAN 3.5e7        /* [Pa] pressure A/D over 0 .. 35 MPa */
#define DAC_HALF 32768             /* 16-bit bipolar D/A over +-10 V */

/* The target's own limits, inside the bridge's (bench_emulator's defaults). */
#define STROKE_LOW 0.01            /* [m] 10 mm from the retracted end stop */
#define STROKE_HIGH 0.69           /* [m] 10 mm from the extended one (0.7 m stroke) */
#define PRESSURE_MAX 2.8e7         /* [Pa] */

/* The fake plant: the rod at mid-stroke, 0.06 m/s per volt; the doc's rest pressures. */
#define INITIAL_POSITION 0.35      /* [m] */
#define ROD_SPEED_PER_VOLT 0.06    /* [m/s/V]: 0.6 m/s at full opening */
static const int32_t PRESSURE_COUNTS[3] = {5599, 10929, 46762}; /* P1, P2, Ps (25 MPa) */

static volatile sig_atomic_t stop_requested = 0;

static void on_signal(int number)
{
    (void)number;
    stop_requested = 1;
}

/** The rig: the fake plant's state and the target's own limits. */
typedef struct {
    double position;   /* [m] */
    int stroke;        /* -1 below the low stroke limit, +1 beyond the high one, else 0 */
    int over_pressure; /* a pressure reads above PRESSURE_MAX now */
    int pressure_latched;
} rig_state;

static long long monotonic_ns(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (long long)now.tv_sec * NS_PER_S + now.tv_nsec;
}

static void sleep_until(long long deadline_ns)
{
    struct timespec at;
    at.tv_sec = (time_t)(deadline_ns / NS_PER_S);
    at.tv_nsec = (long)(deadline_ns % NS_PER_S);
    while (!stop_requested &&
           clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, NULL) == EINTR) {
    }
}

static long round_half_away(double value)
{
    return value >= 0.0 ? (long)(value + 0.5) : -(long)(-value + 0.5);
}

static int32_t to_counts(double value, double span)
{
    double counts = value / span * ADC_HIGH;
    if (counts <= 0.0) {
        return 0;
    }
    if (counts >= ADC_HIGH) {
        return ADC_HIGH;
    }
    return (int32_t)round_half_away(counts);
}

/* The valve voltage through the stroke limits and the 16-bit D/A (0 counts: exactly 0 V). */
static double dac_output(float voltage, int stroke)
{
    long counts;
    if ((double)stroke * (double)voltage > 0.0) {
        return 0.0; /* outward beyond a stroke limit: only inward gets through */
    }
    counts = round_half_away((double)voltage * DAC_HALF / EDOB_MAX_VOLTAGE);
    counts = counts > DAC_HALF - 1 ? DAC_HALF - 1 : counts < -DAC_HALF ? -DAC_HALF : counts;
    return (double)counts * EDOB_MAX_VOLTAGE / DAC_HALF;
}

static void plant_step(rig_state *rig, double voltage, unsigned steps)
{
    rig->position += ROD_SPEED_PER_VOLT * voltage * (double)steps * PERIOD_NS / NS_PER_S;
    rig->position = rig->position < 0.0 ? 0.0 : rig->position > POSITION_SPAN ? POSITION_SPAN
                                                                              : rig->position;
}

/* Read the A/D; return the status flags of the target's own limits. */
static uint32_t read_counts(rig_state *rig, int32_t counts[EDOB_CHANNEL_COUNT])
{
    uint32_t status = 0;
    unsigned channel;
    counts[0] = to_counts(rig->position, POSITION_SPAN);
    rig->over_pressure = 0;
    for (channel = 1; channel < EDOB_CHANNEL_COUNT; ++channel) {
        counts[channel] = PRESSURE_COUNTS[channel - 1];
        if ((double)counts[channel] * PRESSURE_SPAN / ADC_HIGH > PRESSURE_MAX) {
            rig->over_pressure = 1;
        }
    }
    for (channel = 0; channel < EDOB_CHANNEL_COUNT; ++channel) {
        if (counts[channel] <= 0 || counts[channel] >= ADC_HIGH) {
            status |= EDOB_STATUS_SENSOR_FAULT;
        }
    }
    {
        double position = (double)counts[0] * POSITION_SPAN / ADC_HIGH;
        rig->stroke = position < STROKE_LOW ? -1 : position > STROKE_HIGH ? 1 : 0;
    }
    if (rig->stroke != 0) {
        status |= EDOB_STATUS_STROKE_LIMIT;
    }
    if (rig->over_pressure) {
        rig->pressure_latched = 1;
    }
    if (rig->pressure_latched) {
        status |= EDOB_STATUS_PRESSURE_LIMIT;
    }
    return status;
}

static int parse_address(const char *text, struct sockaddr_in *address)
{
    char host[256];
    const char *colon = strrchr(text, ':');
    struct addrinfo hints;
    struct addrinfo *found = NULL;
    size_t length;
    if (colon == NULL || colon == text || (length = (size_t)(colon - text)) >= sizeof host) {
        return -1;
    }
    memcpy(host, text, length);
    host[length] = '\0';
    memset(&hints, 0, sizeof hints);
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    hints.ai_flags = AI_NUMERICSERV;
    if (getaddrinfo(host, colon + 1, &hints, &found) != 0 || found == NULL) {
        return -1;
    }
    memcpy(address, found->ai_addr, sizeof *address);
    freeaddrinfo(found);
    return 0;
}

static int same_address(const struct sockaddr_in *a, const struct sockaddr_in *b)
{
    return a->sin_addr.s_addr == b->sin_addr.s_addr && a->sin_port == b->sin_port;
}

/* Take every datagram queued: the bridge's go to the safety controller, others are foreign. */
static void take_commands(int sock, const struct sockaddr_in *bridge, edob_target *target,
                          rig_state *rig)
{
    uint8_t datagram[DATAGRAM_BYTES];
    for (;;) {
        struct sockaddr_in sender;
        socklen_t sender_length = sizeof sender;
        ssize_t length = recvfrom(sock, datagram, sizeof datagram, 0,
                                  (struct sockaddr *)&sender, &sender_length);
        if (length < 0) {
            return; /* EAGAIN: nothing more queued (or an error: try again next sample) */
        }
        if (sender_length != sizeof sender || sender.sin_family != AF_INET ||
            !same_address(&sender, bridge)) {
            edob_target_count_foreign(target);
            continue;
        }
        if (edob_target_take_command(target, datagram, (size_t)length, rig->over_pressure) ==
                EDOB_OK &&
            !target->command.enable && !rig->over_pressure) {
            rig->pressure_latched = 0; /* acknowledged with every pressure below the limit */
        }
    }
}

static const char *flag_names(uint32_t status, char *text, size_t size)
{
    static const char *const names[] = {"valve_enabled", "watchdog_tripped", "stroke_limit",
                                        "pressure_limit", "estop", "sensor_fault"};
    unsigned bit;
    text[0] = '\0';
    for (bit = 0; bit < sizeof names / sizeof names[0]; ++bit) {
        if (status & (1u << bit)) {
            size_t used = strlen(text);
            snprintf(text + used, size - used, "%s%s", used ? ", " : "", names[bit]);
        }
    }
    return text[0] ? text : "none";
}

int main(int argc, char **argv)
{
    struct sockaddr_in listen_address, bridge;
    struct sigaction action;
    edob_target target;
    rig_state rig = {INITIAL_POSITION, 0, 0, 0};
    double duration = 0.0;
    unsigned long watchdog_samples = EDOB_WATCHDOG_SAMPLES;
    unsigned long overruns = 0, send_errors = 0;
    long long start_ns, end_ns, deadline_ns;
    uint32_t status = 0;
    int armed = 0;
    int sock;
    char flags[128], shown[INET_ADDRSTRLEN];
    socklen_t bound_length = sizeof listen_address;

    if (argc < 3 || argc > 5 || parse_address(argv[1], &listen_address) != 0 ||
        parse_address(argv[2], &bridge) != 0 ||
        (argc > 3 && ((duration = strtod(argv[3], NULL)) < 0.0 || duration > 1e9)) ||
        (argc > 4 && (watchdog_samples = strtoul(argv[4], NULL, 10)) < 1u)) {
        fprintf(stderr, "usage: " NAME " LISTEN_HOST:PORT BRIDGE_HOST:PORT [DURATION_S "
                        "[WATCHDOG_SAMPLES]]\n");
        return 2;
    }
    sock = socket(AF_INET, SOCK_DGRAM, 0);
    if (sock < 0 || bind(sock, (struct sockaddr *)&listen_address, sizeof listen_address) != 0 ||
        fcntl(sock, F_SETFL, fcntl(sock, F_GETFL) | O_NONBLOCK) != 0 ||
        getsockname(sock, (struct sockaddr *)&listen_address, &bound_length) != 0) {
        fprintf(stderr, NAME ": cannot listen on %s: %s\n", argv[1], strerror(errno));
        return 1;
    }
    memset(&action, 0, sizeof action);
    action.sa_handler = on_signal; /* no SA_RESTART: the sleep ends at once */
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, NULL);
    sigaction(SIGTERM, &action, NULL);
    printf(NAME ": listening on %s:%u\n",
           inet_ntop(AF_INET, &listen_address.sin_addr, shown, sizeof shown),
           (unsigned)ntohs(listen_address.sin_port));
    fflush(stdout);

#ifdef PR_SET_TIMERSLACK
    prctl(PR_SET_TIMERSLACK, 1000UL, 0UL, 0UL, 0UL); /* wake within 1 us, not Linux's 50 us */
#endif
    edob_target_init(&target, (uint32_t)watchdog_samples);
    start_ns = monotonic_ns();
    end_ns = duration > 0.0 ? start_ns + (long long)(duration * NS_PER_S) : 0;
    deadline_ns = start_ns;
    while (!stop_requested && (end_ns == 0 || deadline_ns < end_ns)) {
        uint8_t packet[EDOB_MEASUREMENT_SIZE];
        int32_t counts[EDOB_CHANNEL_COUNT];
        long long now_ns, skipped;
        double voltage;
        sleep_until(deadline_ns);
        if (stop_requested) {
            break;
        }
        now_ns = monotonic_ns();
        skipped = (now_ns - deadline_ns) / PERIOD_NS;
        if (skipped > 0) {
            overruns += 1u;
            deadline_ns += skipped * PERIOD_NS;
        }
        take_commands(sock, &bridge, &target, &rig);
        if (edob_target_tick(&target, (uint32_t)skipped)) {
            printf(NAME ": watchdog tripped at sample %lu: no valid command for %lu samples; "
                        "valve at 0 V, latched until enable 0, then enable 1\n",
                   (unsigned long)target.sequence, watchdog_samples);
        }
        /* Zero-order hold: the newest command's voltage over the interval ending now. */
        voltage = dac_output(edob_target_voltage(&target), rig.stroke);
        plant_step(&rig, voltage, target.samples ? 1u + (unsigned)skipped : 0u);
        status = read_counts(&rig, counts);
        if (rig.over_pressure) {
            edob_watchdog_disarm(&target.watchdog);
        }
        edob_target_measurement(&target, (uint64_t)now_ns, status, counts, packet);
        status |= edob_watchdog_status(&target.watchdog);
        if (sendto(sock, packet, sizeof packet, 0, (const struct sockaddr *)&bridge,
                   sizeof bridge) != (ssize_t)sizeof packet) {
            send_errors += 1u;
        }
        if (target.watchdog.enabled != armed) {
            armed = target.watchdog.enabled;
            printf(NAME ": valve %s at sample %lu\n", armed ? "armed" : "disarmed (0 V)",
                   (unsigned long)target.sequence);
        }
        fflush(stdout);
        deadline_ns += PERIOD_NS;
    }
    close(sock);
    printf(NAME ": stopped: %lu samples, %lu commands ok (%lu enabled), refused: "
                "wrong_size %lu, wrong_magic %lu, wrong_version %lu, bad_crc %lu, "
                "bad_voltage %lu, replayed %lu, foreign %lu, lost commands %lu, "
                "watchdog trips %lu, overruns %lu (%lu samples skipped), send errors %lu, "
                "at the end: valve %s, flags %s\n",
           (unsigned long)target.samples, (unsigned long)target.commands_ok,
           (unsigned long)target.commands_enabled,
           (unsigned long)target.refused[EDOB_WRONG_SIZE],
           (unsigned long)target.refused[EDOB_WRONG_MAGIC],
           (unsigned long)target.refused[EDOB_WRONG_VERSION],
           (unsigned long)target.refused[EDOB_BAD_CRC],
           (unsigned long)target.refused[EDOB_BAD_VOLTAGE],
           (unsigned long)target.refused[EDOB_REPLAYED],
           (unsigned long)target.refused[EDOB_FOREIGN], (unsigned long)target.commands.lost,
           (unsigned long)target.watchdog.trips, overruns, (unsigned long)target.skipped,
           send_errors, target.watchdog.enabled ? "armed" : "disarmed",
           flag_names(status, flags, sizeof flags));
    return 0;
}

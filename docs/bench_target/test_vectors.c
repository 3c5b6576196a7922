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
 * @file test_vectors.c
 * @brief A line-driven driver of edob_bench.c, for test/test_bench_target_c.py.
 *
 * Reads one request per line from stdin and answers each with one line on stdout:
 *
 *     crc TEXT                          -> the CRC-32 of TEXT's bytes, 8 hex digits
 *     encode-measurement SEQ TIME STATUS ECHO C0 C1 C2 C3  -> the packet, hex
 *     encode-command SEQ ECHO VOLTAGE ENABLE                -> the packet, hex, or the reason
 *     decode-measurement HEX|-          -> "ok SEQ TIME STATUS ECHO C0 C1 C2 C3", or the reason
 *     decode-command HEX|-              -> "ok SEQ ECHO VOLTAGE(%a) ENABLE", or the reason
 *     ahead SEQUENCE LAST               -> edob_sequence_ahead
 *     track SEQ | track-reset           -> "ok LOST" or "replayed" | "reset"
 *     target-init WATCHDOG_SAMPLES      -> "init"
 *     sample [SKIPPED]                  -> "SEQUENCE STATUS TRIPS TRIPPED_NOW VOLTAGE(%a)"
 *     command HEX|- [INHIBIT]           -> the reason ("ok" when taken)
 *
 * "-" is an empty datagram. Build: cc -std=c99 edob_bench.c test_vectors.c.
 */
#include "edob_bench.h"

#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define LINE_MAX_BYTES 20000
#define DATAGRAM_MAX_BYTES 8192

static char line[LINE_MAX_BYTES];
static uint8_t datagram[DATAGRAM_MAX_BYTES];
static edob_tracker tracker;
static edob_target target;

static int hex_digit(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* Parse HEX (or "-": empty) into datagram; return the length, or -1. */
static long parse_hex(const char *text)
{
    long length = 0;
    if (text == NULL) {
        return -1;
    }
    if (strcmp(text, "-") == 0) {
        return 0;
    }
    while (text[0] != '\0') {
        int high = hex_digit(text[0]);
        int low = high < 0 ? -1 : hex_digit(text[1]);
        if (low < 0 || length >= DATAGRAM_MAX_BYTES) {
            return -1;
        }
        datagram[length++] = (uint8_t)(high * 16 + low);
        text += 2;
    }
    return length;
}

static void print_hex(const uint8_t *bytes, size_t length)
{
    size_t i;
    for (i = 0; i < length; ++i) {
        printf("%02x", (unsigned)bytes[i]);
    }
    printf("\n");
}

static char *next_word(void)
{
    return strtok(NULL, " \t\r\n");
}

static uint64_t next_unsigned(void)
{
    const char *word = next_word();
    return word == NULL ? 0u : (uint64_t)strtoull(word, NULL, 0);
}

static int32_t next_signed(void)
{
    const char *word = next_word();
    return word == NULL ? 0 : (int32_t)strtol(word, NULL, 0);
}

static void encode_measurement(void)
{
    edob_measurement measurement;
    uint8_t packet[EDOB_MEASUREMENT_SIZE];
    unsigned channel;
    measurement.sequence = (uint32_t)next_unsigned();
    measurement.device_time_ns = next_unsigned();
    measurement.status = (uint32_t)next_unsigned();
    measurement.command_echo = (uint32_t)next_unsigned();
    for (channel = 0; channel < EDOB_CHANNEL_COUNT; ++channel) {
        measurement.counts[channel] = next_signed();
    }
    edob_encode_measurement(&measurement, packet);
    print_hex(packet, sizeof packet);
}

static void encode_command(void)
{
    edob_command command;
    uint8_t packet[EDOB_COMMAND_SIZE];
    const char *voltage;
    edob_result result;
    command.sequence = (uint32_t)next_unsigned();
    command.measurement_echo = (uint32_t)next_unsigned();
    voltage = next_word();
    command.voltage = voltage == NULL ? 0.0f : (float)strtod(voltage, NULL);
    command.enable = next_unsigned() != 0u;
    result = edob_encode_command(&command, packet);
    if (result != EDOB_OK) {
        printf("%s\n", edob_result_name(result));
        return;
    }
    print_hex(packet, sizeof packet);
}

static void decode_measurement(void)
{
    edob_measurement measurement;
    long length = parse_hex(next_word());
    edob_result result;
    if (length < 0) {
        printf("bad_request\n");
        return;
    }
    result = edob_decode_measurement(datagram, (size_t)length, &measurement);
    if (result != EDOB_OK) {
        printf("%s\n", edob_result_name(result));
        return;
    }
    printf("ok %" PRIu32 " %" PRIu64 " %" PRIu32 " %" PRIu32 " %" PRId32 " %" PRId32 " %" PRId32
           " %" PRId32 "\n",
           measurement.sequence, measurement.device_time_ns, measurement.status,
           measurement.command_echo, measurement.counts[0], measurement.counts[1],
           measurement.counts[2], measurement.counts[3]);
}

static void decode_command(void)
{
    edob_command command;
    long length = parse_hex(next_word());
    edob_result result;
    if (length < 0) {
        printf("bad_request\n");
        return;
    }
    result = edob_decode_command(datagram, (size_t)length, &command);
    if (result != EDOB_OK) {
        printf("%s\n", edob_result_name(result));
        return;
    }
    printf("ok %" PRIu32 " %" PRIu32 " %a %d\n", command.sequence, command.measurement_echo,
           (double)command.voltage, command.enable);
}

static void track(void)
{
    uint32_t lost = 0;
    if (edob_tracker_take(&tracker, (uint32_t)next_unsigned(), &lost) != EDOB_OK) {
        printf("replayed\n");
        return;
    }
    printf("ok %" PRIu32 "\n", lost);
}

static void sample(void)
{
    uint8_t packet[EDOB_MEASUREMENT_SIZE];
    static const int32_t counts[EDOB_CHANNEL_COUNT] = {4681, 5599, 10929, 46762};
    edob_measurement sent;
    int tripped = edob_target_tick(&target, (uint32_t)next_unsigned());
    float voltage = edob_target_voltage(&target);
    edob_target_measurement(&target, 0u, 0u, counts, packet);
    if (edob_decode_measurement(packet, sizeof packet, &sent) != EDOB_OK) {
        printf("bad_packet\n");
        return;
    }
    printf("%" PRIu32 " %" PRIu32 " %" PRIu32 " %d %a\n", sent.sequence, sent.status,
           target.watchdog.trips, tripped, (double)voltage);
}

static void command(void)
{
    long length = parse_hex(next_word());
    int inhibit;
    if (length < 0) {
        printf("bad_request\n");
        return;
    }
    inhibit = next_unsigned() != 0u;
    printf("%s\n", edob_result_name(
                       edob_target_take_command(&target, datagram, (size_t)length, inhibit)));
}

int main(void)
{
    edob_tracker_init(&tracker);
    edob_target_init(&target, EDOB_WATCHDOG_SAMPLES);
    while (fgets(line, sizeof line, stdin) != NULL) {
        const char *verb = strtok(line, " \t\r\n");
        if (verb == NULL) {
            continue;
        }
        if (strcmp(verb, "crc") == 0) {
            const char *text = next_word();
            text = text == NULL ? "" : text;
            printf("%08" PRIx32 "\n", edob_crc32((const uint8_t *)text, strlen(text)));
        } else if (strcmp(verb, "encode-measurement") == 0) {
            encode_measurement();
        } else if (strcmp(verb, "encode-command") == 0) {
            encode_command();
        } else if (strcmp(verb, "decode-measurement") == 0) {
            decode_measurement();
        } else if (strcmp(verb, "decode-command") == 0) {
            decode_command();
        } else if (strcmp(verb, "ahead") == 0) {
            uint32_t sequence = (uint32_t)next_unsigned();
            uint32_t last = (uint32_t)next_unsigned();
            printf("%" PRId32 "\n", edob_sequence_ahead(sequence, last));
        } else if (strcmp(verb, "track") == 0) {
            track();
        } else if (strcmp(verb, "track-reset") == 0) {
            edob_tracker_reset(&tracker);
            printf("reset\n");
        } else if (strcmp(verb, "target-init") == 0) {
            edob_target_init(&target, (uint32_t)next_unsigned());
            printf("init\n");
        } else if (strcmp(verb, "sample") == 0) {
            sample();
        } else if (strcmp(verb, "command") == 0) {
            command();
        } else {
            printf("bad_request\n");
        }
    }
    return 0;
}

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
 * @file edob_bench.c
 * @brief The bench protocol, version 1, for the target (see edob_bench.h).
 */
#include "edob_bench.h"

#include <string.h>

/* float must be 4 bytes: it travels as its IEEE 754 binary32 bit pattern. */
typedef char edob_float_is_32_bits[(sizeof(float) == 4u) ? 1 : -1];

static const uint8_t MEASUREMENT_MAGIC[4] = {0x45u, 0x44u, 0x42u, 0x4Du}; /* EDBM */
static const uint8_t COMMAND_MAGIC[4] = {0x45u, 0x44u, 0x42u, 0x43u};     /* EDBC */

static const char *const RESULT_NAMES[EDOB_RESULT_COUNT] = {
    "ok", "wrong_size", "wrong_magic", "wrong_version", "wrong_channels", "bad_crc",
    "bad_voltage", "replayed", "foreign"};

const char *edob_result_name(edob_result result)
{
    if ((unsigned)result >= (unsigned)EDOB_RESULT_COUNT) {
        return "unknown";
    }
    return RESULT_NAMES[result];
}

/* -- bytes, little-endian ---------------------------------------------------------------- */

static void put_u16(uint8_t *out, uint16_t value)
{
    out[0] = (uint8_t)(value & 0xFFu);
    out[1] = (uint8_t)(value >> 8);
}

static void put_u32(uint8_t *out, uint32_t value)
{
    out[0] = (uint8_t)(value & 0xFFu);
    out[1] = (uint8_t)((value >> 8) & 0xFFu);
    out[2] = (uint8_t)((value >> 16) & 0xFFu);
    out[3] = (uint8_t)(value >> 24);
}

static void put_u64(uint8_t *out, uint64_t value)
{
    put_u32(out, (uint32_t)(value & 0xFFFFFFFFu));
    put_u32(out + 4, (uint32_t)(value >> 32));
}

static uint16_t get_u16(const uint8_t *in)
{
    return (uint16_t)((unsigned)in[0] | ((unsigned)in[1] << 8));
}

static uint32_t get_u32(const uint8_t *in)
{
    return (uint32_t)in[0] | ((uint32_t)in[1] << 8) | ((uint32_t)in[2] << 16) |
           ((uint32_t)in[3] << 24);
}

static uint64_t get_u64(const uint8_t *in)
{
    return (uint64_t)get_u32(in) | ((uint64_t)get_u32(in + 4) << 32);
}

/* Two's complement both ways without implementation-defined conversions. */
static uint32_t from_i32(int32_t value)
{
    return (uint32_t)value; /* modulo 2^32: defined for every value */
}

static int32_t to_i32(uint32_t value)
{
    if (value <= 0x7FFFFFFFu) {
        return (int32_t)value;
    }
    return -(int32_t)(0xFFFFFFFFu - value) - 1;
}

static uint32_t float_bits(float value)
{
    uint32_t bits;
    memcpy(&bits, &value, sizeof bits);
    return bits;
}

static float bits_float(uint32_t bits)
{
    float value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

/* -- CRC-32 -------------------------------------------------------------------------------- */

/* The reflected polynomial 0xEDB88320, four bits at a time: 64 bytes of table. */
static const uint32_t CRC_NIBBLES[16] = {
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu};

uint32_t edob_crc32(const uint8_t *data, size_t length)
{
    uint32_t crc = 0xFFFFFFFFu;
    size_t i;
    for (i = 0; i < length; ++i) {
        crc ^= data[i];
        crc = CRC_NIBBLES[crc & 0x0Fu] ^ (crc >> 4);
        crc = CRC_NIBBLES[crc & 0x0Fu] ^ (crc >> 4);
    }
    return crc ^ 0xFFFFFFFFu;
}

static int crc_matches(const uint8_t *data, size_t length)
{
    return edob_crc32(data, length - 4u) == get_u32(data + length - 4u);
}

/* -- packets ------------------------------------------------------------------------------- */

static int voltage_valid(float voltage)
{
    /* Exponent all ones: infinite or NaN (no math.h, no floating-point exceptions). */
    if ((float_bits(voltage) & 0x7F800000u) == 0x7F800000u) {
        return 0;
    }
    return voltage <= EDOB_MAX_VOLTAGE && voltage >= -EDOB_MAX_VOLTAGE;
}

void edob_encode_measurement(const edob_measurement *measurement,
                             uint8_t out[EDOB_MEASUREMENT_SIZE])
{
    unsigned channel;
    memcpy(out, MEASUREMENT_MAGIC, 4u);
    put_u16(out + 4, (uint16_t)EDOB_VERSION);
    put_u16(out + 6, (uint16_t)EDOB_CHANNEL_COUNT);
    put_u32(out + 8, measurement->sequence);
    put_u64(out + 12, measurement->device_time_ns);
    put_u32(out + 20, measurement->status);
    put_u32(out + 24, measurement->command_echo);
    for (channel = 0; channel < EDOB_CHANNEL_COUNT; ++channel) {
        put_u32(out + 28u + 4u * channel, from_i32(measurement->counts[channel]));
    }
    put_u32(out + 44, edob_crc32(out, 44u));
}

edob_result edob_decode_measurement(const uint8_t *data, size_t length,
                                    edob_measurement *measurement)
{
    unsigned channel;
    if (length != EDOB_MEASUREMENT_SIZE) {
        return EDOB_WRONG_SIZE;
    }
    if (memcmp(data, MEASUREMENT_MAGIC, 4u) != 0) {
        return EDOB_WRONG_MAGIC;
    }
    if (get_u16(data + 4) != EDOB_VERSION) {
        return EDOB_WRONG_VERSION;
    }
    if (get_u16(data + 6) != EDOB_CHANNEL_COUNT) {
        return EDOB_WRONG_CHANNELS;
    }
    if (!crc_matches(data, length)) {
        return EDOB_BAD_CRC;
    }
    measurement->sequence = get_u32(data + 8);
    measurement->device_time_ns = get_u64(data + 12);
    measurement->status = get_u32(data + 20);
    measurement->command_echo = get_u32(data + 24);
    for (channel = 0; channel < EDOB_CHANNEL_COUNT; ++channel) {
        measurement->counts[channel] = to_i32(get_u32(data + 28u + 4u * channel));
    }
    return EDOB_OK;
}

edob_result edob_encode_command(const edob_command *command, uint8_t out[EDOB_COMMAND_SIZE])
{
    if (!voltage_valid(command->voltage)) {
        return EDOB_BAD_VOLTAGE;
    }
    memcpy(out, COMMAND_MAGIC, 4u);
    put_u16(out + 4, (uint16_t)EDOB_VERSION);
    put_u16(out + 6, (uint16_t)(command->enable ? EDOB_COMMAND_ENABLE : 0u));
    put_u32(out + 8, command->sequence);
    put_u32(out + 12, command->measurement_echo);
    put_u32(out + 16, float_bits(command->voltage));
    put_u32(out + 20, edob_crc32(out, 20u));
    return EDOB_OK;
}

edob_result edob_decode_command(const uint8_t *data, size_t length, edob_command *command)
{
    float voltage;
    if (length != EDOB_COMMAND_SIZE) {
        return EDOB_WRONG_SIZE;
    }
    if (memcmp(data, COMMAND_MAGIC, 4u) != 0) {
        return EDOB_WRONG_MAGIC;
    }
    if (get_u16(data + 4) != EDOB_VERSION) {
        return EDOB_WRONG_VERSION;
    }
    if (!crc_matches(data, length)) {
        return EDOB_BAD_CRC;
    }
    voltage = bits_float(get_u32(data + 16));
    if (!voltage_valid(voltage)) {
        return EDOB_BAD_VOLTAGE;
    }
    command->sequence = get_u32(data + 8);
    command->measurement_echo = get_u32(data + 12);
    command->voltage = voltage;
    command->enable = (get_u16(data + 6) & EDOB_COMMAND_ENABLE) != 0u; /* other bits ignored */
    return EDOB_OK;
}

/* -- sequences ----------------------------------------------------------------------------- */

int32_t edob_sequence_ahead(uint32_t sequence, uint32_t last)
{
    uint32_t ahead = sequence - last; /* modulo 2^32 */
    if (ahead < 0x80000000u) {
        return (int32_t)ahead;
    }
    return -(int32_t)(0xFFFFFFFFu - ahead) - 1; /* ahead - 2^32, without overflow */
}

void edob_tracker_init(edob_tracker *tracker)
{
    memset(tracker, 0, sizeof *tracker);
}

void edob_tracker_reset(edob_tracker *tracker)
{
    tracker->has_last = 0;
}

edob_result edob_tracker_take(edob_tracker *tracker, uint32_t sequence, uint32_t *lost)
{
    uint32_t skipped = 0;
    if (tracker->has_last) {
        int32_t ahead = edob_sequence_ahead(sequence, tracker->last);
        if (ahead <= 0) {
            return EDOB_REPLAYED;
        }
        skipped = (uint32_t)ahead - 1u;
        if (skipped > 0u) {
            tracker->lost += skipped;
            tracker->gaps += 1u;
        }
    }
    tracker->last = sequence;
    tracker->has_last = 1;
    if (lost != NULL) {
        *lost = skipped;
    }
    return EDOB_OK;
}

/* -- watchdog and arming ------------------------------------------------------------------- */

void edob_watchdog_init(edob_watchdog *watchdog, uint32_t limit_samples)
{
    memset(watchdog, 0, sizeof *watchdog);
    watchdog->limit = limit_samples > 0u ? limit_samples : 1u;
}

int edob_watchdog_tick(edob_watchdog *watchdog)
{
    int tripped_now = 0;
    if (watchdog->since_command >= watchdog->limit) {
        if (!watchdog->tripped) {
            watchdog->trips += 1u;
            tripped_now = 1;
        }
        watchdog->tripped = 1;
        edob_watchdog_disarm(watchdog);
    }
    if (watchdog->since_command < 0xFFFFFFFFu) {
        watchdog->since_command += 1u; /* this sample's measurement goes out */
    }
    return tripped_now;
}

void edob_watchdog_feed(edob_watchdog *watchdog, int enable, int inhibit)
{
    watchdog->since_command = 0;
    if (!enable) {
        watchdog->enabled = 0;
        watchdog->tripped = 0; /* the bridge saw the trip */
        watchdog->armable = !inhibit;
    } else if (watchdog->armable) {
        watchdog->enabled = 1;
    }
}

void edob_watchdog_disarm(edob_watchdog *watchdog)
{
    watchdog->enabled = 0;
    watchdog->armable = 0;
}

uint32_t edob_watchdog_status(const edob_watchdog *watchdog)
{
    return (watchdog->enabled ? EDOB_STATUS_VALVE_ENABLED : 0u) |
           (watchdog->tripped ? EDOB_STATUS_WATCHDOG_TRIPPED : 0u);
}

/* -- the target's side of one bridge ------------------------------------------------------- */

void edob_target_init(edob_target *target, uint32_t watchdog_samples)
{
    memset(target, 0, sizeof *target);
    edob_watchdog_init(&target->watchdog, watchdog_samples);
    edob_tracker_init(&target->commands);
}

int edob_target_tick(edob_target *target, uint32_t skipped)
{
    int tripped;
    if (target->sampled) {
        target->sequence += 1u + skipped; /* modulo 2^32 */
    }
    target->skipped += skipped;
    target->sampled = 1;
    tripped = edob_watchdog_tick(&target->watchdog);
    if (tripped) {
        edob_tracker_reset(&target->commands); /* the session is over */
    }
    return tripped;
}

float edob_target_voltage(const edob_target *target)
{
    if (!target->has_command || !target->watchdog.enabled) {
        return 0.0f;
    }
    return target->command.voltage;
}

void edob_target_measurement(edob_target *target, uint64_t device_time_ns, uint32_t status,
                             const int32_t counts[EDOB_CHANNEL_COUNT],
                             uint8_t out[EDOB_MEASUREMENT_SIZE])
{
    edob_measurement measurement;
    unsigned channel;
    measurement.sequence = target->sequence;
    measurement.device_time_ns = device_time_ns;
    measurement.status = (status & ~(EDOB_STATUS_VALVE_ENABLED | EDOB_STATUS_WATCHDOG_TRIPPED)) |
                         edob_watchdog_status(&target->watchdog);
    measurement.command_echo = target->has_command ? target->command.sequence : 0u;
    for (channel = 0; channel < EDOB_CHANNEL_COUNT; ++channel) {
        measurement.counts[channel] = counts[channel];
    }
    edob_encode_measurement(&measurement, out);
    target->samples += 1u;
}

/* Whether a session may start with a command answering measurement @p echo. */
static int answers_recent(const edob_target *target, uint32_t echo)
{
    int32_t age;
    if (!target->sampled) {
        return 0;
    }
    age = edob_sequence_ahead(target->sequence, echo);
    return age >= 0 && (uint32_t)age <= target->watchdog.limit;
}

static edob_result refuse(edob_target *target, edob_result reason)
{
    target->refused[reason] += 1u;
    return reason;
}

edob_result edob_target_take_command(edob_target *target, const uint8_t *data, size_t length,
                                     int inhibit)
{
    edob_command command;
    edob_result result = edob_decode_command(data, length, &command);
    if (result != EDOB_OK) {
        return refuse(target, result);
    }
    if (!target->commands.has_last && !answers_recent(target, command.measurement_echo)) {
        /* An old packet replayed after a trip (which ends the session) cannot start one. */
        return refuse(target, EDOB_REPLAYED);
    }
    if (edob_tracker_take(&target->commands, command.sequence, NULL) != EDOB_OK) {
        return refuse(target, EDOB_REPLAYED);
    }
    target->command = command;
    target->has_command = 1;
    target->commands_ok += 1u;
    if (command.enable) {
        target->commands_enabled += 1u;
    }
    edob_watchdog_feed(&target->watchdog, command.enable, inhibit);
    return EDOB_OK;
}

void edob_target_count_foreign(edob_target *target)
{
    target->refused[EDOB_FOREIGN] += 1u;
}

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
 * @file edob_bench.h
 * @brief The target side of the bench protocol, version 1 (docs/BENCH_PROTOCOL.md).
 *
 * C99, the C standard library only (stdint.h, stddef.h, string.h), no allocation, no
 * global state: every function works on the caller's buffers and structs, so it runs on a
 * microcontroller as on an RT-Linux target. Multi-byte fields are written and read
 * little-endian byte by byte (shifts, never a cast of a struct onto the bytes), so the
 * packets are the same on a big-endian CPU. The one assumption: float is IEEE 754
 * binary32 with the byte order of uint32_t (true of ARM, x86, RISC-V, PowerPC).
 *
 * The reference implementation is edob_hydraulics/bench/protocol.py; edob_target_*
 * plays the safety controller of edob_hydraulics/bench/emulator.py (arming, watchdog,
 * command session). The stroke and pressure limits and the e-stop are the caller's:
 * they depend on the rig's converters (see example_target.c).
 */
#ifndef EDOB_BENCH_H
#define EDOB_BENCH_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Protocol version of both packets. */
#define EDOB_VERSION 1u
/** A/D channels of a measurement: position, P1, P2, Ps. */
#define EDOB_CHANNEL_COUNT 4u
/** Bytes of a measurement packet. */
#define EDOB_MEASUREMENT_SIZE 48u
/** Bytes of a command packet. */
#define EDOB_COMMAND_SIZE 24u
/** [V] the valve's input range; a command beyond is refused. */
#define EDOB_MAX_VOLTAGE 10.0f
/** Samples without a valid command before the watchdog trips (10 ms at 1 ms). */
#define EDOB_WATCHDOG_SAMPLES 10u
/** Default UDP port the target listens on for commands. */
#define EDOB_TARGET_PORT 47210u
/** Default UDP port the bridge listens on for measurements. */
#define EDOB_BRIDGE_PORT 47211u

/** @name Status flags of a measurement
 *  @{ */
#define EDOB_STATUS_VALVE_ENABLED 0x01u    /**< the valve follows the commands */
#define EDOB_STATUS_WATCHDOG_TRIPPED 0x02u /**< no valid command for the watchdog time; latched */
#define EDOB_STATUS_STROKE_LIMIT 0x04u     /**< the position is beyond a stroke limit */
#define EDOB_STATUS_PRESSURE_LIMIT 0x08u   /**< a pressure exceeded its limit; latched */
#define EDOB_STATUS_ESTOP 0x10u            /**< the emergency stop is pressed */
#define EDOB_STATUS_SENSOR_FAULT 0x20u     /**< a channel reads at the end of its range */
/** Bits 1 to 5: the faults. */
#define EDOB_FAULTS 0x3Eu
/** @} */

/** Bit 0 of a command's flags: enable (0: hold the valve at 0 V). */
#define EDOB_COMMAND_ENABLE 0x0001u

/**
 * @brief Why a datagram was refused; each name is the Python ProtocolError reason
 *        (edob_result_name()). The checks run in this order.
 */
typedef enum {
    EDOB_OK = 0,         /**< a valid packet */
    EDOB_WRONG_SIZE,     /**< not exactly 48 (measurement) or 24 (command) bytes */
    EDOB_WRONG_MAGIC,    /**< bytes 0 .. 3 are not the packet's magic */
    EDOB_WRONG_VERSION,  /**< the version is not 1 */
    EDOB_WRONG_CHANNELS, /**< (measurement) the channel count is not 4 */
    EDOB_BAD_CRC,        /**< the CRC-32 does not match */
    EDOB_BAD_VOLTAGE,    /**< (command) NaN, infinite, or beyond +-10 V */
    EDOB_REPLAYED,       /**< not newer than the last taken, or a session start that answers
                              no recent measurement */
    EDOB_FOREIGN,        /**< from another address than the peer's (counted by the caller) */
    EDOB_RESULT_COUNT    /**< the number of results, for counter arrays */
} edob_result;

/** @brief A measurement packet (target to bridge): raw counts and the target's status. */
typedef struct {
    uint32_t sequence;                   /**< +1 per sample, wraps at 2^32 */
    uint64_t device_time_ns;             /**< [ns] the target's monotonic clock at sampling */
    uint32_t status;                     /**< EDOB_STATUS_* flags */
    uint32_t command_echo;               /**< sequence of the last command taken (0: none) */
    int32_t counts[EDOB_CHANNEL_COUNT];  /**< A/D counts: position, P1, P2, Ps */
} edob_measurement;

/** @brief A command packet (bridge to target). */
typedef struct {
    uint32_t sequence;          /**< +1 per packet, wraps at 2^32 */
    uint32_t measurement_echo;  /**< sequence of the measurement it answers */
    float voltage;              /**< [V] finite, within +-EDOB_MAX_VOLTAGE */
    int enable;                 /**< nonzero: the valve may follow (flags bit 0) */
} edob_command;

/** @brief Return the reason's name ("ok", "wrong_size", ..., "foreign"). */
const char *edob_result_name(edob_result result);

/**
 * @brief CRC-32 of IEEE 802.3 (zlib.crc32): reflected polynomial 0xEDB88320, initial value
 *        and final XOR 0xFFFFFFFF. Check value: "123456789" gives 0xCBF43926.
 */
uint32_t edob_crc32(const uint8_t *data, size_t length);

/** @brief Write the 48 bytes of @p measurement to @p out. */
void edob_encode_measurement(const edob_measurement *measurement,
                             uint8_t out[EDOB_MEASUREMENT_SIZE]);

/**
 * @brief Decode a datagram of @p length bytes into @p measurement.
 * @return EDOB_OK, or the first check that fails: size, magic, version, channels, CRC
 *         (@p measurement is then left unchanged).
 */
edob_result edob_decode_measurement(const uint8_t *data, size_t length,
                                    edob_measurement *measurement);

/**
 * @brief Write the 24 bytes of @p command to @p out.
 * @return EDOB_OK, or EDOB_BAD_VOLTAGE (nothing written) for a voltage the packet refuses.
 */
edob_result edob_encode_command(const edob_command *command, uint8_t out[EDOB_COMMAND_SIZE]);

/**
 * @brief Decode a datagram of @p length bytes into @p command.
 * @return EDOB_OK, or the first check that fails: size, magic, version, CRC, voltage
 *         (@p command is then left unchanged).
 */
edob_result edob_decode_command(const uint8_t *data, size_t length, edob_command *command);

/**
 * @brief How far @p sequence is ahead of @p last (serial arithmetic, RFC 1982): in
 *        [-2^31, 2^31 - 1]; > 0 newer, <= 0 not newer. As protocol.sequence_ahead.
 */
int32_t edob_sequence_ahead(uint32_t sequence, uint32_t last);

/** @brief The sequence numbers of one stream (protocol.SequenceTracker). */
typedef struct {
    uint32_t last;      /**< the newest sequence taken */
    int has_last;       /**< 0 before the first (a new stream, or after a reset) */
    uint32_t lost;      /**< packets skipped by the sequences taken */
    uint32_t gaps;      /**< how many times the sequence jumped */
} edob_tracker;

/** @brief Start with no stream and no losses. */
void edob_tracker_init(edob_tracker *tracker);

/** @brief Forget the stream (a new session); the lost and gap counts stay. */
void edob_tracker_reset(edob_tracker *tracker);

/**
 * @brief Take @p sequence if it is newer than the last one taken (any, at the start).
 * @param lost where the packets lost just before it go (may be NULL).
 * @return EDOB_OK, or EDOB_REPLAYED (not taken).
 */
edob_result edob_tracker_take(edob_tracker *tracker, uint32_t sequence, uint32_t *lost);

/**
 * @brief The watchdog and arming of the target's safety controller.
 *
 * Call edob_watchdog_tick() once per sample, before its measurement goes out, and
 * edob_watchdog_feed() with every valid command. After @c limit measurements without a
 * valid command the next tick trips it: the valve at 0 V, disarmed, watchdog_tripped
 * latched. A command with enable 0 acknowledges the trip (the flag clears) and makes it
 * armable; the following enable 1 arms. Enable 1 alone (a stream that resumes) does not.
 * It runs from power-up, disarmed: a target that has not heard from a bridge trips too.
 */
typedef struct {
    uint32_t limit;          /**< measurements without a valid command before a trip */
    uint32_t since_command;  /**< measurements sent since the last valid command */
    uint32_t trips;          /**< trips counted (a latched one once) */
    int tripped;             /**< watchdog_tripped, latched */
    int armable;             /**< a valid enable 0 came since the last trip or fault */
    int enabled;             /**< armed: the valve follows the commands */
} edob_watchdog;

/** @brief Power-up: disarmed, counting from now; @p limit_samples at least 1. */
void edob_watchdog_init(edob_watchdog *watchdog, uint32_t limit_samples);

/** @brief One sample; return 1 when the watchdog trips at this one (newly), else 0. */
int edob_watchdog_tick(edob_watchdog *watchdog);

/**
 * @brief A valid command was taken. @p enable 0: disarm, acknowledge a trip, armable
 *        unless @p inhibit (another latched fault or the e-stop forbids arming);
 *        @p enable 1: arm if armable.
 */
void edob_watchdog_feed(edob_watchdog *watchdog, int enable, int inhibit);

/** @brief Another fault (pressure limit, e-stop): disarm; re-arming needs enable 0, 1. */
void edob_watchdog_disarm(edob_watchdog *watchdog);

/** @brief Return EDOB_STATUS_VALVE_ENABLED and EDOB_STATUS_WATCHDOG_TRIPPED as they stand. */
uint32_t edob_watchdog_status(const edob_watchdog *watchdog);

/**
 * @brief The target's side of one bridge: its measurement stream, the command session,
 *        the watchdog and the counters, as bench_emulator keeps them.
 *
 * Per sample: edob_target_tick(), then edob_target_voltage() to the D/A, then sample the
 * A/D and edob_target_measurement(). Between samples: edob_target_take_command() with
 * every datagram from the bridge's address, edob_target_count_foreign() for the others.
 * A session starts at any command sequence, with a command that answers one of the last
 * @c limit measurements; a watchdog trip ends it (a restarted bridge starts anew, an old
 * packet replayed does not).
 */
typedef struct {
    edob_watchdog watchdog;               /**< arming and watchdog */
    edob_tracker commands;                /**< the command session's sequences */
    edob_command command;                 /**< the newest valid command (0 V before any) */
    int has_command;                      /**< a valid command was taken since power-up */
    uint32_t sequence;                    /**< of the last measurement (first: 0) */
    int sampled;                          /**< a sample was taken */
    uint32_t samples;                     /**< measurements sent */
    uint32_t skipped;                     /**< samples skipped by overruns */
    uint32_t commands_ok;                 /**< valid commands taken */
    uint32_t commands_enabled;            /**< of them, with enable 1 */
    uint32_t refused[EDOB_RESULT_COUNT];  /**< datagrams refused, by edob_result */
} edob_target;

/** @brief Power-up: disarmed, no session, counters 0; watchdog of @p watchdog_samples. */
void edob_target_init(edob_target *target, uint32_t watchdog_samples);

/**
 * @brief Start a sample; @p skipped whole samples an overrun missed (their sequence
 *        numbers are skipped, so the bridge sees the gap). Checks the watchdog.
 * @return 1 when the watchdog trips at this sample (the session ends), else 0.
 */
int edob_target_tick(edob_target *target, uint32_t skipped);

/** @brief Return the voltage [V] the valve gets now: the newest command's if armed, else 0. */
float edob_target_voltage(const edob_target *target);

/**
 * @brief Write this sample's measurement packet to @p out: its sequence, the watchdog's
 *        flags with the caller's @p status (stroke, pressure, e-stop, sensor), the echo.
 */
void edob_target_measurement(edob_target *target, uint64_t device_time_ns, uint32_t status,
                             const int32_t counts[EDOB_CHANNEL_COUNT],
                             uint8_t out[EDOB_MEASUREMENT_SIZE]);

/**
 * @brief Take a datagram from the bridge's address: decode, session, sequence, arming.
 * @param inhibit nonzero while another fault forbids arming (edob_watchdog_feed()).
 * @return EDOB_OK (it is the newest command now), or the reason it was refused (counted).
 */
edob_result edob_target_take_command(edob_target *target, const uint8_t *data, size_t length,
                                     int inhibit);

/** @brief Count a datagram from another address than the bridge's (EDOB_FOREIGN). */
void edob_target_count_foreign(edob_target *target);

#ifdef __cplusplus
}
#endif

#endif /* EDOB_BENCH_H */

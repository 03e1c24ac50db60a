/* batrig kit protocol v1: its wire constants (protocols/docs/evalkit.md), in C so that the kit
 * firmware (firmware_stub/evalkit, C11, freestanding) and the C++ codec
 * (protocols/evalkit.hpp) name each of them once. Constants only. */
#ifndef RIG_PROTOCOLS_EVALKIT_WIRE_H
#define RIG_PROTOCOLS_EVALKIT_WIRE_H

#define EVALKIT_PROTOCOL_VERSION 1
#define EVALKIT_MAX_LINE 80     /* characters of a host line, without its '\n' */
#define EVALKIT_MAX_SLOTS 16    /* slots of a !seq */
#define EVALKIT_MAX_SAMPLES 340 /* samples an ICU-x0201 records (Red Swallow's limit too) */
#define EVALKIT_DEFAULT_BAUD 921600u

/* Reply error codes ("#rig err <code> <text>"). */
#define EVALKIT_ERR_UNKNOWN_COMMAND 1
#define EVALKIT_ERR_BAD_ARGUMENT 2
#define EVALKIT_ERR_BUSY 3
#define EVALKIT_ERR_SENSOR_FAULT 4
#define EVALKIT_ERR_OVERRUN 5
#define EVALKIT_ERR_TIMING 6
#define EVALKIT_ERR_LINE_TOO_LONG 7

/* Binary frames: magic, version, type, u16 length, payload, u16 CRC-16/CCITT-FALSE. */
#define EVALKIT_FRAME_MAGIC0 0xA5
#define EVALKIT_FRAME_MAGIC1 0x5A
#define EVALKIT_FRAME_VERSION 1
#define EVALKIT_FRAME_RECORD 1
#define EVALKIT_RECORD_HEAD_BYTES 24 /* record payload before its IQ samples (4 bytes each) */

/* Timing rules: a slot needs its record window plus this overhead before the next trigger. */
#define EVALKIT_OVERHEAD_US 1000u        /* trigger set-up, interrupt, bookkeeping */
#define EVALKIT_SPI_BYTES_PER_S 1500000u /* the IQ readout at 12 MHz */
#define EVALKIT_START_LEAD_US 2000u      /* after the header has left, before the first trigger */
#define EVALKIT_UART_BUFFER_BYTES 16384u /* data that may wait for the UART; more is an overrun */

#endif

/* batrig's eval-kit firmware: kit protocol v1 (protocols/docs/evalkit.md) over the board seam
 * (kitfw/board.h). C11, freestanding, no heap: everything lives in one kit_t the board
 * allocates statically.
 *
 * What it does: parses host lines ('!' commands, at most 80 characters); keeps the
 * configuration (ODR, samples, readout window, burst, pretrigger, text or binary); refuses a
 * schedule faster than the record window plus the kit's overhead (err 6, never slows down
 * silently); runs the sequence of pitch-catch slots (A→B, B→A, interleaved, up to 16) on its
 * microsecond timer, each trigger at its exact scheduled time; reads the receiver's IQ window,
 * range and amplitude on data-ready; prints Red Swallow text (a ch_log_init header per !start,
 * chlog lines with SonicLib's float32 time) or CRC-framed binary records into a UART TX ring.
 * Data that would not fit in the ring's EVALKIT_UART_BUFFER_BYTES is dropped and counted as an
 * overrun; replies and headers use a reserve beyond it and are never dropped.
 *
 * Entry points and their contexts:
 *  kit_init          once, before anything else
 *  kit_uart_rx       bytes received (the UART RX interrupt)
 *  kit_data_ready    a sensor's data-ready interrupt after a trigger
 *  kit_poll          the main loop: at least whenever the timer wake-up asked for is due, after
 *                    kit_uart_rx and after kit_data_ready
 *  kit_uart_tx_take  bytes for the UART (its TX interrupt or DMA), oldest first
 * kit_uart_rx and kit_data_ready only append to single-producer queues that kit_poll drains, so
 * they may run in interrupt context; everything else runs in kit_poll.
 */
#ifndef KITFW_KIT_H
#define KITFW_KIT_H

#include <stddef.h>
#include <stdint.h>

#include "kitfw/board.h"
#include "protocols/evalkit_wire.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef KIT_FW_VERSION
#define KIT_FW_VERSION "0.0.0"
#endif

#define KIT_MAX_SENSORS 8
#define KIT_RX_RING 512       /* bytes between the RX interrupt and kit_poll */
#define KIT_TX_RESERVE 20480u /* beyond the data buffer: replies and the text header (2 x ~8 kB) */
#define KIT_TX_RING (EVALKIT_UART_BUFFER_BYTES + KIT_TX_RESERVE)
#define KIT_MAX_PENDING 128      /* triggered slots waiting for their data-ready (a late host: about 1 s of records) */
#define KIT_OUT_BYTES 6144       /* one formatted record (a 340-sample text line is about 4.5 kB) */
#define KIT_STOP_FLUSH_US 200000 /* !stop waits this long for triggered records, then answers */

typedef struct {
  uint8_t tx, rx;
  uint32_t gap_us; /* from the previous slot's trigger; 0: the minimum */
} kit_slot_t;

typedef struct {
  uint64_t t_us; /* trigger time on the kit's timer */
  uint32_t gen;  /* the !start it belongs to */
  uint8_t slot, tx, rx, log_id;
  uint8_t last; /* the last record of a counted run: "#rig done" follows it */
} kit_pending_t;

typedef struct kit {
  const kit_board_t* board;
  /* UART RX: the interrupt appends, kit_poll assembles lines. */
  uint8_t rx[KIT_RX_RING];
  volatile uint32_t rx_head, rx_tail;
  char line[EVALKIT_MAX_LINE + 1];
  uint16_t line_len;
  uint8_t discarding;
  /* UART TX ring: free-running indices, head written by kit_poll, tail by kit_uart_tx_take. */
  uint8_t tx[KIT_TX_RING];
  volatile uint32_t tx_head, tx_tail;
  /* Configuration. */
  uint8_t odr_div, pretrigger, binary, seq_len;
  uint16_t samples, first, count, tx_cycles;
  kit_slot_t seq[EVALKIT_MAX_SLOTS];
  /* Streaming. */
  uint8_t running, counted, next_slot, stops_due;
  uint32_t gen, log_id, cycles_total;
  uint64_t period_us, t0_us, cycle, stop_deadline_us;
  uint64_t records, overruns;
  kit_pending_t pending[KIT_MAX_PENDING];
  uint8_t pend_head, pend_count;
  volatile uint32_t ready_in, ready_out; /* data-ready interrupts seen / handled */
  /* Scratch. */
  kit_iq_sample_t iq[EVALKIT_MAX_SAMPLES];
  char out[KIT_OUT_BYTES];
} kit_t;

void kit_init(kit_t* kit, const kit_board_t* board);
void kit_uart_rx(kit_t* kit, const uint8_t* bytes, size_t n);
void kit_data_ready(kit_t* kit, uint8_t dev);
void kit_poll(kit_t* kit);
size_t kit_uart_tx_take(kit_t* kit, uint8_t* out, size_t max);
size_t kit_uart_tx_pending(const kit_t* kit);

/* The timing rules for the current configuration (also in !timing). */
uint32_t kit_min_gap_us(const kit_t* kit);
uint32_t kit_overhead_us(const kit_t* kit);

#ifdef __cplusplus
}
#endif

#endif

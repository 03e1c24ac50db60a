/* Internals shared by the firmware's files: a bounded string builder, the parsed command, the
 * output functions. Not part of the board's interface. */
#ifndef KITFW_KIT_INTERNAL_H
#define KITFW_KIT_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "kitfw/kit.h"

/* A bounded string: appends past cap are cut (and flagged), never written beyond the buffer. */
typedef struct {
  char* p;
  size_t len, cap;
  uint8_t cut;
} kit_str_t;

kit_str_t kit_str(char* buf, size_t cap);
void kit_put(kit_str_t* s, const char* text);
void kit_put_n(kit_str_t* s, const char* text, size_t n);
void kit_put_char(kit_str_t* s, char c);
void kit_put_u64(kit_str_t* s, uint64_t v);
void kit_put_i64(kit_str_t* s, int64_t v);
/* value / 10^decimals, printed with that many decimals ("56.4" for 564, 1). */
void kit_put_scaled(kit_str_t* s, uint64_t value, int decimals);
/* A float32's exact value rounded half-to-even to 6 decimals, as printf("%.6f") prints it. */
void kit_put_float6(kit_str_t* s, float v);

typedef enum {
  KIT_CMD_ERROR,
  KIT_CMD_HELLO,
  KIT_CMD_ONCE,
  KIT_CMD_STOP,
  KIT_CMD_STATUS,
  KIT_CMD_TIMING,
  KIT_CMD_MODE,
  KIT_CMD_CFG,
  KIT_CMD_SEQ,
  KIT_CMD_START
} kit_cmd_kind_t;

typedef struct {
  kit_cmd_kind_t kind;
  int err_code;
  char err[192];
  uint8_t binary;
  uint8_t has_odr, has_samples, has_first, has_count, has_txcycles, has_pretrig;
  int odr, samples, first, count, txcycles, pretrig;
  kit_slot_t seq[EVALKIT_MAX_SLOTS];
  uint8_t seq_len;
  uint8_t has_start_count, has_period;
  uint32_t start_count, period_us;
} kit_cmd_t;

/* Samples a record sends: the readout window, or from `first` to the end. */
static inline uint16_t kit_sent_samples(const kit_t* k) {
  return k->count ? k->count : (uint16_t)(k->samples - k->first);
}

/* One host line (without '\n' and '\r'). */
void kit_parse(const char* line, size_t n, kit_cmd_t* cmd);

/* Output (kit_out.c). A reply or header always goes in (the reserve); data only within
 * EVALKIT_UART_BUFFER_BYTES, else it returns 0 and nothing is written. */
int kit_tx_put(kit_t* kit, const char* bytes, size_t n, int is_data);
void kit_reply(kit_t* kit, const char* line);
void kit_reply_err(kit_t* kit, int code, const char* text);
void kit_write_header(kit_t* kit);
/* Formats one record into kit->out; returns its length. */
size_t kit_format_text(kit_t* kit, const kit_pending_t* p, uint32_t range_q5, uint16_t amplitude, uint16_t n);
size_t kit_format_binary(kit_t* kit, const kit_pending_t* p, uint32_t range_q5, uint16_t amplitude, uint16_t n);
uint16_t kit_crc16(const uint8_t* d, size_t n);

#endif

/* Output: the TX ring, replies, and records as Red Swallow text (what SonicLib's ch_log_init and
 * ch_log_append print, docs/protocols.md §3.2) or as binary frames. No printf: the numbers are
 * formatted here exactly as the C++ codec (protocols/redswallow.cpp) prints them. */
#include <string.h>

#include "kit_internal.h"

/* ---- bounded strings and numbers ---------------------------------------------------------- */

kit_str_t kit_str(char* buf, size_t cap) {
  kit_str_t s = {buf, 0, cap, 0};
  return s;
}

void kit_put_n(kit_str_t* s, const char* text, size_t n) {
  if (s->len + n > s->cap) {
    n = s->cap - s->len;
    s->cut = 1;
  }
  memcpy(s->p + s->len, text, n);
  s->len += n;
}

void kit_put(kit_str_t* s, const char* text) {
  kit_put_n(s, text, strlen(text));
}
void kit_put_char(kit_str_t* s, char c) {
  kit_put_n(s, &c, 1);
}

void kit_put_u64(kit_str_t* s, uint64_t v) {
  char d[20];
  int n = 0;
  do {
    d[n++] = (char)('0' + v % 10);
    v /= 10;
  } while (v);
  while (n) kit_put_char(s, d[--n]);
}

void kit_put_i64(kit_str_t* s, int64_t v) {
  if (v < 0) {
    kit_put_char(s, '-');
    kit_put_u64(s, (uint64_t)(-(v + 1)) + 1);
    return;
  }
  kit_put_u64(s, (uint64_t)v);
}

void kit_put_scaled(kit_str_t* s, uint64_t value, int decimals) {
  uint64_t p = 1;
  for (int i = 0; i < decimals; ++i) p *= 10;
  kit_put_u64(s, value / p);
  if (decimals == 0) return;
  kit_put_char(s, '.');
  uint64_t frac = value % p;
  for (uint64_t q = p / 10; q; q /= 10) {
    kit_put_char(s, (char)('0' + frac / q));
    frac %= q;
  }
}

void kit_put_float6(kit_str_t* s, float v) {
  uint32_t bits;
  memcpy(&bits, &v, sizeof bits);
  if (bits >> 31) {
    kit_put_char(s, '-');
    bits &= 0x7FFFFFFFu;
  }
  const int biased = (int)(bits >> 23);
  uint64_t m = bits & 0x7FFFFFu;
  int e = biased - 150; /* v = m * 2^e */
  if (biased) {
    m |= 0x800000u;
  } else {
    e = -149;
  }
  if (e >= 0) { /* an integer: at most 2^24 * 2^104, but a kit's µs timer keeps e below 40 */
    kit_put_u64(s, e < 40 ? m << e : UINT64_MAX);
    kit_put(s, ".000000");
    return;
  }
  const uint64_t scaled = m * 1000000u; /* < 2^44 */
  const int shift = -e;
  uint64_t q = shift >= 64 ? 0 : scaled >> shift;
  if (shift < 64) {
    const uint64_t rem = scaled - (q << shift), half = (uint64_t)1 << (shift - 1);
    if (rem > half || (rem == half && (q & 1))) ++q;
  }
  kit_put_scaled(s, q, 6);
}

/* ---- the TX ring ---------------------------------------------------------------------------- */

static uint32_t used(const kit_t* k) {
  return k->tx_head - k->tx_tail;
}

int kit_tx_put(kit_t* kit, const char* bytes, size_t n, int is_data) {
  const uint32_t limit = is_data ? EVALKIT_UART_BUFFER_BYTES : KIT_TX_RING;
  if (used(kit) + n > limit) return 0;
  for (size_t i = 0; i < n; ++i) kit->tx[(kit->tx_head + i) % KIT_TX_RING] = (uint8_t)bytes[i];
  kit->tx_head += (uint32_t)n;
  if (kit->board->uart_tx_kick) kit->board->uart_tx_kick(kit->board->ctx);
  return 1;
}

size_t kit_uart_tx_take(kit_t* kit, uint8_t* out, size_t max) {
  size_t n = used(kit);
  if (n > max) n = max;
  for (size_t i = 0; i < n; ++i) out[i] = kit->tx[(kit->tx_tail + i) % KIT_TX_RING];
  kit->tx_tail += (uint32_t)n;
  return n;
}

size_t kit_uart_tx_pending(const kit_t* kit) {
  return used(kit);
}

void kit_reply(kit_t* kit, const char* line) {
  kit_tx_put(kit, line, strlen(line), 0);
  kit_tx_put(kit, "\r\n", 2, 0);
}

void kit_reply_err(kit_t* kit, int code, const char* text) {
  char buf[256];
  kit_str_t s = kit_str(buf, sizeof buf - 1);
  kit_put(&s, "#rig err ");
  kit_put_u64(&s, (uint64_t)code);
  kit_put_char(&s, ' ');
  kit_put(&s, text);
  buf[s.len] = 0;
  kit_reply(kit, buf);
}

/* ---- Red Swallow text ----------------------------------------------------------------------- */

/* The header goes out in pieces through the record scratch: ch_log_init prints synchronously,
 * so it is never dropped (the ring's reserve holds it). */
static void header_flush(kit_t* kit, kit_str_t* s) {
  kit_tx_put(kit, s->p, s->len, 0);
  s->len = 0;
}

/* One sensor's header block. The column labels: ch_log_init's arithmetic (a float numerator over
 * a double denominator), rounded to 0.1 cm. */
static void header_sensor(kit_t* kit, kit_str_t* s, uint8_t dev) {
  const kit_board_t* b = kit->board;
  const uint32_t fop = b->ch_get_frequency(b->ctx, dev);
  const int n = kit->first + kit_sent_samples(kit);
  const double max_mm = n * 343.0 / ((double)fop / kit->odr_div) / 2.0 * 1000.0;
  kit_put(s, "# Sensors ID: ");
  kit_put_u64(s, dev);
  kit_put(s, "\r\n# Sensors FOP: ");
  kit_put_u64(s, fop);
  kit_put(s, " Hz\r\n# Sensors NB Samples: ");
  kit_put_u64(s, (uint64_t)n);
  kit_put(s, "\r\n# Sensors NB First samples skipped: ");
  kit_put_u64(s, kit->first);
  kit_put(s,
          "\r\n# header, log ID, time [s], tx_id, rx_id, range [cm], intensity [a.u.], target_detected, "
          "insertionAnnotation");
  for (int col = 0; col < 2; ++col) {
    for (int k = kit->first; k < n; ++k) {
      const float cm = (float)((float)max_mm * (float)(k + 1) / (n * 10.0));
      kit_put(s, col ? ", qdata_" : ", idata_");
      kit_put_scaled(s, (uint64_t)((double)cm * 10.0 + 0.5), 1);
      if (s->len + 32 > s->cap) header_flush(kit, s);
    }
  }
  kit_put(s, "\r\n");
}

void kit_write_header(kit_t* kit) {
  kit_str_t s = kit_str(kit->out, sizeof kit->out);
  kit_put(&s, "# TDK InvenSense Embedded Redswallow Log\r\n# sample rate: ");
  /* records per second: the slots of one period */
  kit_put_scaled(&s, ((uint64_t)kit->seq_len * 100000000u + kit->period_us / 2) / kit->period_us, 2);
  kit_put(&s, " S/s\r\n# Decimation factor: 1\r\n# Content: iq\r\n");
  for (uint8_t d = 0; d < kit->board->num_sensors; ++d) header_sensor(kit, &s, d);
  header_flush(kit, &s);
}

size_t kit_format_text(kit_t* kit, const kit_pending_t* p, uint32_t range_q5, uint16_t amplitude, uint16_t n) {
  kit_str_t s = kit_str(kit->out, sizeof kit->out);
  /* SonicLib's time: the µs timer through float32, then seconds. */
  float t = (float)(uint32_t)(p->t_us >> 32) * 4294967296.0f + (float)(uint32_t)(p->t_us & 0xFFFFFFFFu);
  t /= 1000000.0f;
  kit_put(&s, "chlog, ");
  kit_put_u64(&s, p->log_id);
  kit_put(&s, ", ");
  kit_put_float6(&s, t);
  kit_put(&s, ", ");
  kit_put_u64(&s, p->tx);
  kit_put(&s, ", ");
  kit_put_u64(&s, p->rx);
  kit_put(&s, ", ");
  const int detected = range_q5 != KIT_CH_NO_TARGET;
  if (detected) {
    kit_put_scaled(&s, ((uint64_t)range_q5 + 16) / 32, 1); /* 1/32 mm → mm, printed as cm */
  } else {
    kit_put(&s, "13421772.8"); /* 0xFFFFFFFF / 320, as SonicLib prints no target */
  }
  kit_put(&s, ", ");
  kit_put_u64(&s, amplitude);
  kit_put(&s, detected ? ", 1, " : ", 0, ");
  kit_put_u64(&s, p->slot);
  for (uint16_t k = 0; k < n; ++k) {
    kit_put(&s, ", ");
    kit_put_i64(&s, kit->iq[k].i);
  }
  for (uint16_t k = 0; k < n; ++k) {
    kit_put(&s, ", ");
    kit_put_i64(&s, kit->iq[k].q);
  }
  kit_put(&s, "\r\n");
  return s.len;
}

/* ---- binary frames -------------------------------------------------------------------------- */

uint16_t kit_crc16(const uint8_t* d, size_t n) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < n; ++i) {
    crc = (uint16_t)(crc ^ (uint16_t)(d[i] << 8));
    for (int b = 0; b < 8; ++b) crc = (uint16_t)((crc & 0x8000) ? (crc << 1) ^ 0x1021 : crc << 1);
  }
  return crc;
}

static void le(uint8_t* at, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) at[i] = (uint8_t)(v >> (8 * i));
}

size_t kit_format_binary(kit_t* kit, const kit_pending_t* p, uint32_t range_q5, uint16_t amplitude, uint16_t n) {
  uint8_t* f = (uint8_t*)kit->out;
  const uint16_t len = (uint16_t)(EVALKIT_RECORD_HEAD_BYTES + 4 * n);
  f[0] = EVALKIT_FRAME_MAGIC0;
  f[1] = EVALKIT_FRAME_MAGIC1;
  f[2] = EVALKIT_FRAME_VERSION;
  f[3] = EVALKIT_FRAME_RECORD;
  le(f + 4, len, 2);
  uint8_t* r = f + 6;
  r[0] = p->log_id;
  r[1] = p->slot;
  r[2] = p->tx;
  r[3] = p->rx;
  le(r + 4, p->t_us, 8);
  le(r + 12, range_q5, 4);
  le(r + 16, amplitude, 2);
  le(r + 18, kit->first, 2);
  le(r + 20, n, 2);
  le(r + 22, 0, 2);
  for (uint16_t k = 0; k < n; ++k) {
    le(r + 24 + 4 * k, (uint16_t)kit->iq[k].q, 2);
    le(r + 26 + 4 * k, (uint16_t)kit->iq[k].i, 2);
  }
  le(f + 6 + len, kit_crc16(f + 2, 4u + len), 2);
  return 8u + len;
}

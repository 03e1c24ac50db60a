/* The kit firmware's core: host lines, the command handlers, the timing rules, the sequencer
 * and the readout (kitfw/kit.h says what each entry point may be called from). */
#include "kitfw/kit.h"

#include <string.h>

#include "kit_internal.h"

/* ---- timing rules ----------------------------------------------------------------------------- */

static uint32_t fop0(const kit_t* k) {
  const uint32_t f = k->board->ch_get_frequency(k->board->ctx, 0);
  return f ? f : 1;
}
/* ns, so that the rules round once, at the end, as the C++ reference does in double. */
static uint64_t record_ns(const kit_t* k) {
  return (uint64_t)k->samples * k->odr_div * 1000000000u / fop0(k);
}
static uint64_t overhead_ns(const kit_t* k) {
  return (uint64_t)EVALKIT_OVERHEAD_US * 1000u +
         (uint64_t)4 * kit_sent_samples(k) * 1000000000u / EVALKIT_SPI_BYTES_PER_S;
}
uint32_t kit_overhead_us(const kit_t* k) {
  return (uint32_t)((overhead_ns(k) + 999) / 1000);
}
uint32_t kit_min_gap_us(const kit_t* k) {
  return (uint32_t)((record_ns(k) + overhead_ns(k) + 999) / 1000);
}

static uint64_t slot_gap(const kit_t* k, const kit_slot_t* s) {
  return s->gap_us ? s->gap_us : kit_min_gap_us(k);
}

/* 0 when the sequence (and period) keep the rules; else 1 with the reason in `why`. */
static int check_timing(const kit_t* k, const kit_slot_t* seq, uint8_t n, int has_period, uint32_t period,
                        kit_str_t* why) {
  const uint32_t min_gap = kit_min_gap_us(k);
  uint64_t sum = 0;
  for (uint8_t i = 0; i < n; ++i) {
    if (seq[i].gap_us && seq[i].gap_us < min_gap) {
      kit_put(why, "slot ");
      kit_put_u64(why, i);
      kit_put(why, " gap ");
      kit_put_u64(why, seq[i].gap_us);
      kit_put(why, " us < minimum ");
      kit_put_u64(why, min_gap);
      kit_put(why, " us (record ");
      kit_put_u64(why, record_ns(k) / 1000);
      kit_put(why, " us + kit overhead ");
      kit_put_u64(why, overhead_ns(k) / 1000);
      kit_put(why, " us)");
      return 1;
    }
    sum += slot_gap(k, &seq[i]);
  }
  if (has_period && period < sum) {
    kit_put(why, "period ");
    kit_put_u64(why, period);
    kit_put(why, " us < sequence length ");
    kit_put_u64(why, sum);
    kit_put(why, " us");
    return 1;
  }
  return 0;
}

static uint64_t now_us(const kit_t* k) {
  return k->board->timer_now_us(k->board->ctx);
}

static void configure_sensors(kit_t* k) {
  const kit_board_t* b = k->board;
  for (uint8_t d = 0; d < b->num_sensors; ++d) {
    b->ch_meas_config(b->ctx, d, k->odr_div, k->samples, k->tx_cycles, k->pretrigger);
  }
}

/* ---- init and the interrupt-side entry points ------------------------------------------------- */

void kit_init(kit_t* kit, const kit_board_t* board) {
  memset(kit, 0, sizeof *kit);
  kit->board = board;
  kit->odr_div = 2;
  kit->samples = EVALKIT_MAX_SAMPLES;
  kit->tx_cycles = board->default_tx_cycles;
  kit->seq_len = 2;
  kit->seq[0].tx = 0;
  kit->seq[0].rx = 1;
  kit->seq[1].tx = 1;
  kit->seq[1].rx = 0;
  configure_sensors(kit);
}

void kit_uart_rx(kit_t* kit, const uint8_t* bytes, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    if (kit->rx_head - kit->rx_tail == KIT_RX_RING) return; /* full: the line is lost, as on a UART */
    kit->rx[kit->rx_head % KIT_RX_RING] = bytes[i];
    ++kit->rx_head;
  }
}

void kit_data_ready(kit_t* kit, uint8_t dev) {
  (void)dev; /* data-ready comes in trigger order: the oldest pending slot's receiver */
  ++kit->ready_in;
}

/* ---- streaming -------------------------------------------------------------------------------- */

static void finish_stop(kit_t* k) {
  for (; k->stops_due; --k->stops_due) kit_reply(k, "#rig ok stop");
}

static uint64_t seq_length(const kit_t* k) {
  uint64_t sum = 0;
  for (uint8_t i = 0; i < k->seq_len; ++i) sum += slot_gap(k, &k->seq[i]);
  return sum;
}

static void start(kit_t* k, int counted, uint32_t count, int has_period, uint32_t period, int once) {
  finish_stop(k); /* a !start right behind a !stop: the stop's reply comes first */
  ++k->gen;
  k->running = 1;
  ++k->log_id;
  k->counted = (uint8_t)counted;
  k->cycles_total = count;
  const uint64_t sum = seq_length(k);
  k->period_us = has_period && period > sum ? period : sum;
  k->cycle = 0;
  k->next_slot = 0;
  if (!once) kit_reply(k, "#rig ok start");
  if (!k->binary) kit_write_header(k);
  /* The header is printed before the first measurement, which waits for it to leave. */
  const uint64_t drain_us = (uint64_t)kit_uart_tx_pending(k) * 10u * 1000000u / k->board->uart_baud;
  k->t0_us = now_us(k) + drain_us + EVALKIT_START_LEAD_US;
}

static void stop(kit_t* k) {
  k->running = 0;
  ++k->gen;
}

static uint64_t trigger_time(const kit_t* k) {
  uint64_t offset = 0;
  for (uint8_t i = 1; i <= k->next_slot; ++i) offset += slot_gap(k, &k->seq[i]);
  return k->t0_us + k->cycle * k->period_us + offset;
}

static void trigger(kit_t* k, uint64_t t) {
  const kit_board_t* b = k->board;
  const kit_slot_t* s = &k->seq[k->next_slot];
  if (k->pend_count == KIT_MAX_PENDING) {
    ++k->overruns; /* readouts fell this far behind: the slot is skipped */
  } else {
    for (uint8_t d = 0; d < b->num_sensors; ++d) {
      const kit_ch_mode_t m = d == s->tx   ? KIT_CH_MODE_TRIGGERED_TX_RX
                              : d == s->rx ? KIT_CH_MODE_TRIGGERED_RX_ONLY
                                           : KIT_CH_MODE_IDLE;
      b->ch_set_mode(b->ctx, d, m);
    }
    b->ch_group_trigger(b->ctx);
    kit_pending_t* p = &k->pending[(k->pend_head + k->pend_count) % KIT_MAX_PENDING];
    ++k->pend_count;
    p->t_us = t;
    p->gen = k->gen;
    p->slot = k->next_slot;
    p->tx = s->tx;
    p->rx = s->rx;
    p->log_id = (uint8_t)k->log_id;
    p->last = 0;
  }
  if (++k->next_slot == k->seq_len) {
    k->next_slot = 0;
    ++k->cycle;
  }
  if (k->pend_count && k->counted && k->next_slot == 0 && k->cycle >= k->cycles_total) {
    k->pending[(k->pend_head + k->pend_count - 1) % KIT_MAX_PENDING].last = 1;
  }
}

static void run_sequencer(kit_t* k) {
  const uint64_t now = now_us(k);
  while (k->running) {
    if (k->next_slot == 0 && k->counted && k->cycle >= k->cycles_total) {
      k->running = 0; /* "#rig done" follows the last record */
      return;
    }
    const uint64_t t = trigger_time(k);
    if (t > now) return;
    trigger(k, t);
  }
}

/* One record: read the receiver's window, range and amplitude, print it. */
static void emit(kit_t* k, const kit_pending_t* p) {
  const kit_board_t* b = k->board;
  const uint16_t n = kit_sent_samples(k);
  const int ok = b->ch_get_iq_data(b->ctx, p->rx, k->iq, k->first, n) == KIT_RET_OK;
  uint32_t range;
  if (p->tx == p->rx) {
    range = b->ch_get_range(b->ctx, p->rx, KIT_CH_RANGE_ECHO_ONE_WAY);
  } else {
    /* Pitch-catch: half the direct path, the pair's one-way range to the surface. */
    range = b->ch_get_range(b->ctx, p->rx, KIT_CH_RANGE_DIRECT);
    if (range != KIT_CH_NO_TARGET) range /= 2;
  }
  const uint16_t amplitude = b->ch_get_amplitude(b->ctx, p->rx);
  if (!ok) {
    ++k->overruns; /* the readout failed: the record is lost */
    return;
  }
  const size_t len =
      k->binary ? kit_format_binary(k, p, range, amplitude, n) : kit_format_text(k, p, range, amplitude, n);
  if (kit_tx_put(k, k->out, len, 1)) {
    ++k->records;
  } else {
    ++k->overruns;
  }
}

static void run_readouts(kit_t* k) {
  while (k->ready_out != k->ready_in && k->pend_count) {
    const kit_pending_t p = k->pending[k->pend_head];
    k->pend_head = (uint8_t)((k->pend_head + 1) % KIT_MAX_PENDING);
    --k->pend_count;
    ++k->ready_out;
    const int live = p.gen == k->gen || k->stops_due; /* else superseded by a newer !start */
    if (!live) continue;                              /* not read out: the next measurement overwrites it */
    emit(k, &p);
    if (p.last) {
      char buf[48];
      kit_str_t s = kit_str(buf, sizeof buf - 1);
      kit_put(&s, "#rig done records=");
      kit_put_u64(&s, k->records);
      buf[s.len] = 0;
      kit_reply(k, buf);
    }
    if (k->pend_count == 0 && k->stops_due) finish_stop(k);
  }
  if (k->ready_out != k->ready_in && !k->pend_count) k->ready_out = k->ready_in; /* nothing to match */
}

/* ---- commands --------------------------------------------------------------------------------- */

static void busy(kit_t* k, const char* what) {
  char buf[96];
  kit_str_t s = kit_str(buf, sizeof buf - 1);
  kit_put(&s, what);
  kit_put(&s, " not allowed while streaming: !stop first");
  buf[s.len] = 0;
  kit_reply_err(k, EVALKIT_ERR_BUSY, buf);
}

static void cmd_hello(kit_t* k) {
  char buf[160];
  kit_str_t s = kit_str(buf, sizeof buf - 1);
  kit_put(&s, "#rig hello proto=");
  kit_put_u64(&s, EVALKIT_PROTOCOL_VERSION);
  kit_put(&s, " fw=batrig-kit-" KIT_FW_VERSION " sensors=");
  kit_put_u64(&s, k->board->num_sensors);
  kit_put(&s, " fop=");
  for (uint8_t d = 0; d < k->board->num_sensors; ++d) {
    if (d) kit_put_char(&s, ',');
    kit_put_char(&s, (char)('A' + d));
    kit_put_char(&s, ':');
    kit_put_u64(&s, k->board->ch_get_frequency(k->board->ctx, d));
  }
  buf[s.len] = 0;
  kit_reply(k, buf);
}

static void cmd_status(kit_t* k) {
  char buf[256];
  kit_str_t s = kit_str(buf, sizeof buf - 1);
  kit_put(&s, k->running ? "#rig status state=run log_id=" : "#rig status state=idle log_id=");
  kit_put_u64(&s, k->log_id);
  kit_put(&s, " records=");
  kit_put_u64(&s, k->records);
  kit_put(&s, " overruns=");
  kit_put_u64(&s, k->overruns);
  kit_put(&s, " odr=");
  kit_put_u64(&s, k->odr_div);
  kit_put(&s, " samples=");
  kit_put_u64(&s, k->samples);
  kit_put(&s, " first=");
  kit_put_u64(&s, k->first);
  kit_put(&s, " count=");
  kit_put_u64(&s, k->count);
  kit_put(&s, k->binary ? " mode=binary fault=" : " mode=text fault=");
  const size_t at = s.len;
  for (uint8_t d = 0; d < k->board->num_sensors; ++d) {
    const char* f = k->board->sensor_fault ? k->board->sensor_fault(k->board->ctx, d) : NULL;
    if (!f) continue;
    if (s.len > at) kit_put_char(&s, ',');
    kit_put(&s, f);
    kit_put_char(&s, ':');
    kit_put_u64(&s, d);
  }
  if (s.len == at) kit_put(&s, "none");
  buf[s.len] = 0;
  kit_reply(k, buf);
}

static void cmd_timing(kit_t* k) {
  char buf[160];
  kit_str_t s = kit_str(buf, sizeof buf - 1);
  kit_put(&s, "#rig timing min_gap_us=");
  kit_put_u64(&s, kit_min_gap_us(k));
  kit_put(&s, " overhead_us=");
  kit_put_u64(&s, kit_overhead_us(k));
  kit_put(&s, " link_Bps=");
  kit_put_u64(&s, k->board->uart_baud / 10);
  kit_put(&s, " record_bytes=");
  kit_put_u64(&s,
              k->binary ? 8u + EVALKIT_RECORD_HEAD_BYTES + 4u * kit_sent_samples(k) : 60u + 13u * kit_sent_samples(k));
  buf[s.len] = 0;
  kit_reply(k, buf);
}

static void reply_timing_err(kit_t* k, const char* prefix, kit_str_t* why) {
  char buf[224];
  kit_str_t s = kit_str(buf, sizeof buf - 1);
  kit_put(&s, prefix);
  kit_put_n(&s, why->p, why->len);
  buf[s.len] = 0;
  kit_reply_err(k, EVALKIT_ERR_TIMING, buf);
}

static void cmd_cfg(kit_t* k, const kit_cmd_t* c) {
  if (k->running) {
    busy(k, "!cfg");
    return;
  }
  const int odr = c->has_odr ? c->odr : k->odr_div, samples = c->has_samples ? c->samples : k->samples;
  const int first = c->has_first ? c->first : k->first, count = c->has_count ? c->count : k->count;
  if (first >= samples || first + count > samples) {
    char buf[128];
    kit_str_t s = kit_str(buf, sizeof buf - 1);
    kit_put(&s, "readout window first=");
    kit_put_u64(&s, (uint64_t)first);
    kit_put(&s, " count=");
    kit_put_u64(&s, (uint64_t)count);
    kit_put(&s, " exceeds samples=");
    kit_put_u64(&s, (uint64_t)samples);
    buf[s.len] = 0;
    {
      kit_reply_err(k, EVALKIT_ERR_BAD_ARGUMENT, buf);
      return;
    }
  }
  const uint8_t saved_odr = k->odr_div;
  const uint16_t saved_samples = k->samples, saved_first = k->first, saved_count = k->count;
  k->odr_div = (uint8_t)odr;
  k->samples = (uint16_t)samples;
  k->first = (uint16_t)first;
  k->count = (uint16_t)count;
  char why_buf[160];
  kit_str_t why = kit_str(why_buf, sizeof why_buf);
  if (check_timing(k, k->seq, k->seq_len, 0, 0, &why)) {
    k->odr_div = saved_odr;
    k->samples = saved_samples;
    k->first = saved_first;
    k->count = saved_count;
    {
      reply_timing_err(k, "with this configuration the sequence breaks timing: ", &why);
      return;
    }
  }
  if (c->has_txcycles) k->tx_cycles = (uint16_t)c->txcycles;
  if (c->has_pretrig) k->pretrigger = (uint8_t)c->pretrig;
  configure_sensors(k);
  kit_reply(k, "#rig ok cfg");
}

static void cmd_seq(kit_t* k, const kit_cmd_t* c) {
  if (k->running) {
    busy(k, "!seq");
    return;
  }
  for (uint8_t i = 0; i < c->seq_len; ++i) {
    if (c->seq[i].tx >= k->board->num_sensors || c->seq[i].rx >= k->board->num_sensors) {
      char buf[64];
      kit_str_t s = kit_str(buf, sizeof buf - 1);
      kit_put(&s, "this kit has sensors A");
      kit_put(&s, k->board->num_sensors == 2 ? " and " : " to ");
      kit_put_char(&s, (char)('A' + k->board->num_sensors - 1));
      kit_put(&s, " only");
      buf[s.len] = 0;
      {
        kit_reply_err(k, EVALKIT_ERR_BAD_ARGUMENT, buf);
        return;
      }
    }
  }
  char why_buf[160];
  kit_str_t why = kit_str(why_buf, sizeof why_buf);
  if (check_timing(k, c->seq, c->seq_len, 0, 0, &why)) {
    reply_timing_err(k, "", &why);
    return;
  }
  memcpy(k->seq, c->seq, sizeof c->seq);
  k->seq_len = c->seq_len;
  kit_reply(k, "#rig ok seq");
}

static void cmd_start(kit_t* k, const kit_cmd_t* c) {
  if (k->running) {
    busy(k, "!start");
    return;
  }
  char why_buf[160];
  kit_str_t why = kit_str(why_buf, sizeof why_buf);
  if (check_timing(k, k->seq, k->seq_len, c->has_period, c->period_us, &why)) {
    reply_timing_err(k, "", &why);
    return;
  }
  start(k, c->has_start_count, c->start_count, c->has_period, c->period_us, 0);
}

static void cmd_stop(kit_t* k) {
  stop(k);
  /* Records already triggered leave before the reply, as from the record queue; at most
   * KIT_STOP_FLUSH_US later the reply goes out anyway. */
  if (k->pend_count == 0 && k->stops_due == 0) {
    kit_reply(k, "#rig ok stop");
    return;
  }
  if (k->stops_due++ > 0) return; /* already flushing: answered with the first */
  k->stop_deadline_us = now_us(k) + KIT_STOP_FLUSH_US;
}

static void dispatch(kit_t* k, const kit_cmd_t* c) {
  switch (c->kind) {
    case KIT_CMD_ERROR: {
      kit_reply_err(k, c->err_code, c->err);
      return;
    }
    case KIT_CMD_HELLO: {
      cmd_hello(k);
      return;
    }
    case KIT_CMD_CFG: {
      cmd_cfg(k, c);
      return;
    }
    case KIT_CMD_SEQ: {
      cmd_seq(k, c);
      return;
    }
    case KIT_CMD_START: {
      cmd_start(k, c);
      return;
    }
    case KIT_CMD_ONCE:
      if (k->running) {
        busy(k, "!once");
        return;
      }
      {
        start(k, 1, 1, 0, 0, 1);
        return;
      }
    case KIT_CMD_STOP: {
      cmd_stop(k);
      return;
    }
    case KIT_CMD_STATUS: {
      cmd_status(k);
      return;
    }
    case KIT_CMD_TIMING: {
      cmd_timing(k);
      return;
    }
    case KIT_CMD_MODE:
      if (k->running) {
        busy(k, "!mode");
        return;
      }
      k->binary = c->binary;
      {
        kit_reply(k, "#rig ok mode");
        return;
      }
  }
}

/* Bytes from the RX ring into lines: '\r' ignored; a line over 80 characters is refused once and
 * discarded up to its '\n'. */
static void run_rx(kit_t* k) {
  static kit_cmd_t cmd; /* large: not on a small MCU stack */
  while (k->rx_tail != k->rx_head) {
    const char c = (char)k->rx[k->rx_tail % KIT_RX_RING];
    ++k->rx_tail;
    if (c == '\n') {
      if (!k->discarding && k->line_len) {
        kit_parse(k->line, k->line_len, &cmd);
        dispatch(k, &cmd);
      }
      k->discarding = 0;
      k->line_len = 0;
    } else if (c != '\r' && !k->discarding) {
      if (k->line_len == EVALKIT_MAX_LINE) {
        kit_reply_err(k, EVALKIT_ERR_LINE_TOO_LONG, "line longer than 80 characters");
        k->discarding = 1;
        k->line_len = 0;
      } else {
        k->line[k->line_len++] = c;
      }
    }
  }
}

static void schedule_wake(kit_t* k) {
  uint64_t next = UINT64_MAX;
  if (k->running && !(k->next_slot == 0 && k->counted && k->cycle >= k->cycles_total)) next = trigger_time(k);
  if (k->stops_due && k->stop_deadline_us < next) next = k->stop_deadline_us;
  k->board->timer_wake_at(k->board->ctx, next);
}

void kit_poll(kit_t* kit) {
  run_rx(kit);
  run_readouts(kit);
  run_sequencer(kit);
  if (kit->stops_due && now_us(kit) >= kit->stop_deadline_us) finish_stop(kit);
  schedule_wake(kit);
}

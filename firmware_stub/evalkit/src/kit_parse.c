/* The command parser: protocols/docs/evalkit.md's grammar, with the C++ codec's error texts
 * (protocols/evalkit.cpp parse_command), so a host sees the same reply from either. */
#include <string.h>

#include "kit_internal.h"

typedef struct {
  const char* p;
  size_t n;
} word_t;

#define KIT_MAX_WORDS 41 /* an 80-character line holds at most 40 words */

static int is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r';
}

static size_t split_words(const char* s, size_t n, word_t* w) {
  size_t count = 0, i = 0;
  while (i < n && count < KIT_MAX_WORDS) {
    while (i < n && is_space(s[i])) ++i;
    if (i == n) break;
    const size_t b = i;
    while (i < n && !is_space(s[i])) ++i;
    w[count].p = s + b;
    w[count].n = i - b;
    ++count;
  }
  return count;
}

static int word_is(word_t w, const char* lit) {
  return w.n == strlen(lit) && memcmp(w.p, lit, w.n) == 0;
}

/* A whole decimal number (an optional '-' for signed fields), like std::from_chars. */
static int parse_u64(const char* p, size_t n, uint64_t* out) {
  if (n == 0) return 0;
  uint64_t v = 0;
  for (size_t i = 0; i < n; ++i) {
    if (p[i] < '0' || p[i] > '9') return 0;
    const uint64_t d = (uint64_t)(p[i] - '0');
    if (v > (UINT64_MAX - d) / 10) return 0;
    v = v * 10 + d;
  }
  *out = v;
  return 1;
}

static kit_str_t err_text(kit_cmd_t* c, int code) {
  c->kind = KIT_CMD_ERROR;
  c->err_code = code;
  return kit_str(c->err, sizeof c->err - 1);
}

static void done(kit_cmd_t* c, kit_str_t* s) {
  c->err[s->len] = 0;
}

static void bad(kit_cmd_t* c, const char* a, word_t w, const char* b) {
  kit_str_t s = err_text(c, EVALKIT_ERR_BAD_ARGUMENT);
  kit_put(&s, a);
  kit_put_n(&s, w.p, w.n);
  kit_put(&s, b);
  done(c, &s);
}

static void bad_text(kit_cmd_t* c, const char* text) {
  kit_str_t s = err_text(c, EVALKIT_ERR_BAD_ARGUMENT);
  kit_put(&s, text);
  done(c, &s);
}

/* key=value in [lo, hi]; on failure the C++ codec's "k=v is not an integer in [lo, hi]". */
static int int_arg(kit_cmd_t* c, word_t k, word_t v, int64_t lo, int64_t hi, int64_t* out) {
  uint64_t u = 0;
  const int neg = v.n > 0 && v.p[0] == '-' && lo < 0;
  const int ok = neg ? parse_u64(v.p + 1, v.n - 1, &u) : parse_u64(v.p, v.n, &u);
  const int64_t x = neg ? -(int64_t)u : (int64_t)u;
  if (ok && u <= (uint64_t)INT64_MAX && x >= lo && x <= hi) {
    *out = x;
    return 1;
  }
  kit_str_t s = err_text(c, EVALKIT_ERR_BAD_ARGUMENT);
  kit_put_n(&s, k.p, k.n);
  kit_put_char(&s, '=');
  kit_put_n(&s, v.p, v.n);
  kit_put(&s, " is not an integer in [");
  kit_put_i64(&s, lo);
  kit_put(&s, ", ");
  kit_put_i64(&s, hi);
  kit_put_char(&s, ']');
  done(c, &s);
  return 0;
}

/* Splits "key=value"; 0 (and the error) when there is no '=' or no key. */
static int key_value(kit_cmd_t* c, word_t w, word_t* k, word_t* v) {
  const char* eq = memchr(w.p, '=', w.n);
  if (!eq || eq == w.p) {
    bad(c, "expected key=value, got '", w, "'");
    return 0;
  }
  k->p = w.p;
  k->n = (size_t)(eq - w.p);
  v->p = eq + 1;
  v->n = w.n - k->n - 1;
  return 1;
}

static int cfg_arg(kit_cmd_t* c, word_t k, word_t v) {
  int64_t x = 0;
  if (word_is(k, "odr")) {
    if (!int_arg(c, k, v, 2, 8, &x)) return 0;
    if (x != 2 && x != 4 && x != 8) {
      bad_text(c, "odr must be 2, 4 or 8 (f_op/2, /4, /8)");
      return 0;
    }
    c->has_odr = 1;
    c->odr = (int)x;
  } else if (word_is(k, "samples")) {
    if (!int_arg(c, k, v, 1, EVALKIT_MAX_SAMPLES, &x)) return 0;
    c->has_samples = 1;
    c->samples = (int)x;
  } else if (word_is(k, "first")) {
    if (!int_arg(c, k, v, 0, EVALKIT_MAX_SAMPLES - 1, &x)) return 0;
    c->has_first = 1;
    c->first = (int)x;
  } else if (word_is(k, "count")) {
    if (!int_arg(c, k, v, 0, EVALKIT_MAX_SAMPLES, &x)) return 0;
    c->has_count = 1;
    c->count = (int)x;
  } else if (word_is(k, "txcycles")) {
    if (!int_arg(c, k, v, 1, 200, &x)) return 0;
    c->has_txcycles = 1;
    c->txcycles = (int)x;
  } else if (word_is(k, "pretrig")) {
    if (!int_arg(c, k, v, 0, 1, &x)) return 0;
    c->has_pretrig = 1;
    c->pretrig = (int)x;
  } else {
    bad(c, "unknown key '", k, "' (odr, samples, first, count, txcycles, pretrig)");
    return 0;
  }
  return 1;
}

static int start_arg(kit_cmd_t* c, word_t k, word_t v) {
  int64_t x = 0;
  if (word_is(k, "count")) {
    if (!int_arg(c, k, v, 1, 4000000000, &x)) return 0;
    c->has_start_count = 1;
    c->start_count = (uint32_t)x;
  } else if (word_is(k, "period")) {
    if (!int_arg(c, k, v, 1, 4000000000, &x)) return 0;
    c->has_period = 1;
    c->period_us = (uint32_t)x;
  } else {
    bad(c, "unknown key '", k, "' (count, period)");
    return 0;
  }
  return 1;
}

static int sensor_id(char ch) {
  return ch >= 'A' && ch <= 'H' ? ch - 'A' : -1;
}

static int seq_slot(kit_cmd_t* c, word_t item) {
  const char* at = memchr(item.p, '@', item.n);
  const size_t pair = at ? (size_t)(at - item.p) : item.n;
  if (pair != 2 || sensor_id(item.p[0]) < 0 || sensor_id(item.p[1]) < 0) {
    bad(c, "slot '", item, "': expected two sensor letters A-H, e.g. AB");
    return 0;
  }
  if (c->seq_len == EVALKIT_MAX_SLOTS) {
    bad_text(c, "a sequence has 1 to 16 slots");
    return 0;
  }
  kit_slot_t* s = &c->seq[c->seq_len++];
  s->tx = (uint8_t)sensor_id(item.p[0]);
  s->rx = (uint8_t)sensor_id(item.p[1]);
  s->gap_us = 0;
  if (at) {
    uint64_t g = 0;
    if (!parse_u64(at + 1, item.n - pair - 1, &g) || g == 0 || g > UINT32_MAX) {
      bad(c, "slot '", item, "': gap must be a positive number of microseconds");
      return 0;
    }
    s->gap_us = (uint32_t)g;
  }
  return 1;
}

static void parse_seq(kit_cmd_t* c, const word_t* w, size_t nw) {
  if (nw != 2) {
    bad_text(c, "usage: !seq AB,BA[@gap_us],...");
    return;
  }
  c->kind = KIT_CMD_SEQ;
  size_t b = 0;
  while (b <= w[1].n) {
    size_t e = b;
    while (e < w[1].n && w[1].p[e] != ',') ++e;
    if (e > b) {
      const word_t item = {w[1].p + b, e - b};
      if (!seq_slot(c, item)) return;
    }
    b = e + 1;
  }
  if (c->seq_len == 0) bad_text(c, "a sequence has 1 to 16 slots");
}

static void parse_args(kit_cmd_t* c, const word_t* w, size_t nw, int (*arg)(kit_cmd_t*, word_t, word_t)) {
  for (size_t i = 1; i < nw; ++i) {
    word_t k, v;
    if (!key_value(c, w[i], &k, &v) || !arg(c, k, v)) return;
  }
}

static int no_args(kit_cmd_t* c, word_t cmd, size_t nw, kit_cmd_kind_t kind) {
  if (nw > 1) {
    bad(c, "!", cmd, " takes no arguments");
    return 1;
  }
  c->kind = kind;
  return 1;
}

static int simple(kit_cmd_t* c, word_t cmd, size_t nw) {
  if (word_is(cmd, "hello")) return no_args(c, cmd, nw, KIT_CMD_HELLO);
  if (word_is(cmd, "once")) return no_args(c, cmd, nw, KIT_CMD_ONCE);
  if (word_is(cmd, "stop")) return no_args(c, cmd, nw, KIT_CMD_STOP);
  if (word_is(cmd, "status")) return no_args(c, cmd, nw, KIT_CMD_STATUS);
  if (word_is(cmd, "timing")) return no_args(c, cmd, nw, KIT_CMD_TIMING);
  return 0;
}

void kit_parse(const char* line, size_t n, kit_cmd_t* c) {
  memset(c, 0, sizeof *c);
  if (n > EVALKIT_MAX_LINE) {
    kit_str_t s = err_text(c, EVALKIT_ERR_LINE_TOO_LONG);
    kit_put(&s, "line longer than 80 characters");
    {
      done(c, &s);
      return;
    }
  }
  word_t w[KIT_MAX_WORDS];
  const size_t nw = n && line[0] == '!' ? split_words(line, n, w) : 0;
  if (nw == 0) {
    kit_str_t s = err_text(c, EVALKIT_ERR_UNKNOWN_COMMAND);
    kit_put(&s, n && line[0] == '!' ? "empty command" : "commands start with '!'");
    {
      done(c, &s);
      return;
    }
  }
  const word_t cmd = {w[0].p + 1, w[0].n - 1};
  if (simple(c, cmd, nw)) return;
  if (word_is(cmd, "mode")) {
    if (nw != 2 || !(word_is(w[1], "text") || word_is(w[1], "binary"))) {
      bad_text(c, "usage: !mode text|binary");
      return;
    }
    c->kind = KIT_CMD_MODE;
    c->binary = (uint8_t)word_is(w[1], "binary");
    return;
  }
  if (word_is(cmd, "cfg")) {
    if (nw < 2) {
      bad_text(c, "!cfg needs at least one key=value");
      return;
    }
    c->kind = KIT_CMD_CFG;
    {
      parse_args(c, w, nw, cfg_arg);
      return;
    }
  }
  if (word_is(cmd, "seq")) {
    parse_seq(c, w, nw);
    return;
  }
  if (word_is(cmd, "start")) {
    c->kind = KIT_CMD_START;
    {
      parse_args(c, w, nw, start_arg);
      return;
    }
  }
  kit_str_t s = err_text(c, EVALKIT_ERR_UNKNOWN_COMMAND);
  kit_put(&s, "unknown command '");
  kit_put_n(&s, w[0].p, w[0].n);
  kit_put_char(&s, '\'');
  done(c, &s);
}

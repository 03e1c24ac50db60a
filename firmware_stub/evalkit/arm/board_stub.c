/* A stand-in board for the Cortex-M4 build check (scripts/firmware-m4): the seam's functions
 * with no hardware behind them, enough to link the firmware into a complete image and measure
 * it. A lab's board glue (README "Flashing the kit") replaces this file: SonicLib calls, the
 * UART and timer drivers of its MCU. */
#include "kitfw/kit.h"

static kit_t kit;
static volatile uint64_t ticks;

static uint32_t freq(void* c, uint8_t d) {
  (void)c;
  (void)d;
  return 175000;
}
static uint16_t part(void* c, uint8_t d) {
  (void)c;
  (void)d;
  return 10201;
}
static uint8_t meas(void* c, uint8_t d, uint8_t o, uint16_t n, uint16_t t, uint8_t p) {
  (void)c, (void)d, (void)o, (void)n, (void)t, (void)p;
  return KIT_RET_OK;
}
static uint8_t mode(void* c, uint8_t d, kit_ch_mode_t m) {
  (void)c, (void)d, (void)m;
  return KIT_RET_OK;
}
static void trig(void* c) {
  (void)c;
}
static uint8_t iq(void* c, uint8_t d, kit_iq_sample_t* b, uint16_t s, uint16_t n) {
  (void)c, (void)d, (void)s;
  for (uint16_t k = 0; k < n; ++k) b[k].i = b[k].q = 0;
  return KIT_RET_OK;
}
static uint32_t range(void* c, uint8_t d, kit_ch_range_t t) {
  (void)c, (void)d, (void)t;
  return KIT_CH_NO_TARGET;
}
static uint16_t amp(void* c, uint8_t d) {
  (void)c, (void)d;
  return 0;
}
static const char* fault(void* c, uint8_t d) {
  (void)c, (void)d;
  return 0;
}
static uint64_t now(void* c) {
  (void)c;
  return ticks;
}
static void wake(void* c, uint64_t t) {
  (void)c, (void)t;
}
static void kick(void* c) {
  (void)c;
}

static const kit_board_t board = {
    0, 2, EVALKIT_DEFAULT_BAUD, 40, freq, part, meas, mode, trig, iq, range, amp, fault, now, wake, kick};

int main(void) {
  kit_init(&kit, &board);
  for (;;) {
    ++ticks;
    kit_poll(&kit);
  }
}

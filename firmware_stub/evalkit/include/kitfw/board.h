/* The kit firmware's hardware seam: what the board glue provides (firmware_stub/evalkit/README.md).
 *
 * Sensors: a narrow slice of TDK SonicLib 4's application API, under SonicLib's own names and
 * meanings (soniclib.h), so that on the evaluation board each function is a one-line call into
 * SonicLib and in rig-sim it is the simulated ICU-10201 pair. Every function takes the board's
 * context and a device number (SonicLib's dev_num); those returning uint8_t return 0 (RET_OK)
 * on success and 1 (RET_ERR) on error, as SonicLib's do.
 *
 *  ch_get_frequency    measured operating frequency [Hz]                 ch_get_frequency()
 *  ch_get_part_number  10201, 20201, 30201; 0 when unknown                ch_get_part_number()
 *  ch_meas_config      one measurement: ODR f_op/odr_div (2, 4 or 8), num_samples, a transmit
 *                      of tx_cycles, pretrigger for receivers. Stands for the ch_meas_init,
 *                      ch_meas_add_segment_tx/_count/_rx, ch_meas_write_config sequence TDK's
 *                      examples use (a receiver's measurement gets a count segment instead of
 *                      the transmit, as ICU sensors need for pitch-catch)
 *  ch_set_mode         KIT_CH_MODE_TRIGGERED_TX_RX (this sensor transmits and listens),
 *                      KIT_CH_MODE_TRIGGERED_RX_ONLY (listens), KIT_CH_MODE_IDLE  ch_set_mode()
 *  ch_group_trigger    pulse every sensor's INT line: one synchronised measurement  ch_group_trigger()
 *  ch_get_iq_data      the last measurement's IQ, samples [start, start+n), blocking
 *                      (CH_IO_MODE_BLOCK); an error means the readout failed        ch_get_iq_data()
 *  ch_get_range        CH_RANGE_ECHO_ONE_WAY / _ROUND_TRIP / _DIRECT in 1/32 mm, KIT_CH_NO_TARGET
 *                      when nothing was detected                                   ch_get_range()
 *  ch_get_amplitude    the detected echo's amplitude [LSB]                           ch_get_amplitude()
 *
 * After a trigger, the receiving sensor's data-ready interrupt (SonicLib's io-int callback with
 * DATA_RDY) is passed to the firmware with kit_data_ready(); data-ready comes in trigger order.
 *
 * sensor_fault: the board's diagnosis of a sensor (a self-test, a stuck front end): NULL when
 * healthy, else one word ("no-echo", "saturated") that !status reports. Not SonicLib.
 *
 * Timer: a free-running microsecond counter, and one wake-up (a compare interrupt): the board
 * calls kit_poll() at or after the time asked for; a new request replaces the previous one.
 * UART: the firmware keeps its own TX ring (kit.h); uart_tx_kick tells the board that bytes wait
 * (start the TX interrupt or DMA), and the board takes them with kit_uart_tx_take().
 */
#ifndef KITFW_BOARD_H
#define KITFW_BOARD_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
  int16_t q; /* SonicLib's ch_iq_sample_t order: Q first */
  int16_t i;
} kit_iq_sample_t;

typedef enum {
  KIT_CH_MODE_IDLE = 0x00,
  KIT_CH_MODE_TRIGGERED_TX_RX = 0x10,
  KIT_CH_MODE_TRIGGERED_RX_ONLY = 0x20
} kit_ch_mode_t;

typedef enum {
  KIT_CH_RANGE_ECHO_ONE_WAY = 0,
  KIT_CH_RANGE_ECHO_ROUND_TRIP = 1,
  KIT_CH_RANGE_DIRECT = 2
} kit_ch_range_t;

#define KIT_CH_NO_TARGET 0xFFFFFFFFu
#define KIT_RET_OK 0
#define KIT_RET_ERR 1

typedef struct kit_board {
  void* ctx;
  uint8_t num_sensors; /* 1..8: A, B, ... */
  uint32_t uart_baud;  /* 8N1: baud / 10 bytes per second */
  uint16_t default_tx_cycles;

  uint32_t (*ch_get_frequency)(void* ctx, uint8_t dev);
  uint16_t (*ch_get_part_number)(void* ctx, uint8_t dev);
  uint8_t (*ch_meas_config)(void* ctx, uint8_t dev, uint8_t odr_div, uint16_t num_samples, uint16_t tx_cycles,
                            uint8_t pretrigger);
  uint8_t (*ch_set_mode)(void* ctx, uint8_t dev, kit_ch_mode_t mode);
  void (*ch_group_trigger)(void* ctx);
  uint8_t (*ch_get_iq_data)(void* ctx, uint8_t dev, kit_iq_sample_t* buf, uint16_t start, uint16_t n);
  uint32_t (*ch_get_range)(void* ctx, uint8_t dev, kit_ch_range_t type);
  uint16_t (*ch_get_amplitude)(void* ctx, uint8_t dev);
  const char* (*sensor_fault)(void* ctx, uint8_t dev);

  uint64_t (*timer_now_us)(void* ctx);
  void (*timer_wake_at)(void* ctx, uint64_t t_us);
  void (*uart_tx_kick)(void* ctx);
} kit_board_t;

#ifdef __cplusplus
}
#endif

#endif

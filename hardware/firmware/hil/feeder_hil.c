// feeder_hil: the feeder board firmware (build/firmware/feeder_board.elf, real Arduino core, avr-gcc)
// on simavr's ATmega328P at 16 MHz, paced to the wall clock, with its board around it (issue 13).
//
//   feeder_hil ELF [SERIAL_ADDR]
//
// * UART0 <-> a pseudo-terminal of its own (openpty; the slave path is the first stdout line,
//   "pty /dev/pts/N"). Host -> board bytes enter the UART at the firmware's own baud rate (from
//   UBRR0/U2X0: 117647 baud for Serial.begin(115200) at 16 MHz), one per 10 bit times, with no
//   flow control, as the Uno's USB-serial chip sends them.
// * Control channel on stdin, one command a line:
//     adc CH MV        analog input CH (0 = A0 motor current, 1 = A1 supply) in millivolts
//     estop 0|1        e-stop pin 7: 0 = closed to GND (run), 1 = open (stop)
//     enc TICKS        encoder count the wheel has reached (the plant's); the harness walks the
//                      quadrature pins 2/3 there, spreading the edges over the time since the last
//                      update; "enc" with a jump > 1 step at once is what a lost edge looks like
//     glitch           one illegal quadrature transition (both channels flip at once)
//     reset CAUSE      the MCU resets (simavr's avr_reset) with MCUSR = CAUSE (1 power-on,
//                      2 external, 4 brown-out, 8 watchdog) and starts the firmware again; the
//                      EEPROM keeps its contents, as on the chip
//     quit
// * State on stdout every 4 ms of MCU time, one line:
//     S t_us duty dir brake enable pwm_mode enc rx_bytes rx_peak rx_drop cmd_frames last_cmd_us
//       brake_rise_us brake_fall_us lag_us
//   t_us: the MCU's clock (cycles / 16 MHz); duty 0..255 on pin 9 from Timer1 (OCR1A when
//   COM1A1 drives it, else the pin level); dir/brake/enable: pins 8/10/11 (PORTB);
//   rx_peak: highest fill of the firmware's 64-byte Serial RX ring seen when a byte arrived,
//   rx_drop: bytes lost: arrived with the ring full (HardwareSerial drops them) or with UDR0's
//   2-byte FIFO still unread (a data overrun); cmd_frames:
//   CRC-valid $TCCMD lines delivered to the UART, last_cmd_us: when the last one's final byte
//   arrived; brake_rise_us/fall_us: last edges of the BRAKE pin; lag_us: how far the simulation
//   is behind the wall clock (it never runs ahead).
//   and an event line "P t_us value" whenever the firmware writes a new OCR1A (PWM duty) value.
//
// SERIAL_ADDR (data-space address of the core's `Serial` object, from avr-nm) enables the RX ring
// monitor; its layout is checked against the UART registers it must point at.
//
// SPDX-License-Identifier: MIT
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_cycle_timers.h"
#include "sim_elf.h"
#include "sim_io.h"
#include "sim_irq.h"
#include "sim_time.h"

#define F_CPU_HZ 16000000UL
// ATmega328P data-space addresses
#define R_PORTB 0x25
#define R_MCUSR 0x54
#define R_TCCR1A 0x80
#define R_OCR1AL 0x88
#define R_UCSR0A 0xC0
#define R_UBRR0L 0xC4
#define R_UBRR0H 0xC5
#define R_UDR0 0xC6
// HardwareSerial (Debian arduino-core-avr 1.8): vptr, Print::write_error, Stream::_timeout,
// _startMillis, six register pointers, _written, then the ring indices and the 64-byte ring
#define HS_UBRRH 12
#define HS_UDR 22
#define HS_RX_HEAD 25
#define HS_RX_TAIL 26
#define RX_RING 64

static avr_t *avr;
static int pty_master = -1;
static avr_irq_t *uart_in, *enc_a, *enc_b, *estop, *adc0, *adc1;

static uint8_t rxq[1 << 16];  // host -> board bytes waiting for the line
static size_t rxq_head, rxq_len;
static uint64_t rx_bytes, rx_drop, cmd_frames;
static unsigned rx_peak;
static uint16_t serial_addr;
static avr_cycle_count_t last_cmd_cycle, brake_rise_cycle, brake_fall_cycle;
static int64_t lag_us;

// host -> board frame watcher (for last_cmd_us): CRC-16/CCITT-FALSE like the firmware
static char frame[128];
static size_t frame_len;
static int in_frame;

static uint16_t crc16(const char *d, size_t n) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < n; i++) {
    crc ^= (uint16_t)(uint8_t)d[i] << 8;
    for (int b = 0; b < 8; b++) crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
  }
  return crc;
}

static void watch_byte(uint8_t c) {
  if (c == '$') {
    in_frame = 1;
    frame_len = 0;
    return;
  }
  if (!in_frame) return;
  if (c == '\r' || c == '\n') {
    in_frame = 0;
    frame[frame_len] = '\0';
    char *star = strrchr(frame, '*');
    if (star == NULL || strlen(star) != 5 || strncmp(frame, "TCCMD,", 6) != 0) return;
    if ((uint16_t)strtoul(star + 1, NULL, 16) != crc16(frame, (size_t)(star - frame))) return;
    cmd_frames++;
    last_cmd_cycle = avr->cycle;
    return;
  }
  if (frame_len < sizeof(frame) - 1) frame[frame_len++] = (char)c;
  else in_frame = 0;
}

// simavr 1.6 times every UART byte as 11 bits (it always counts a parity bit); 8N1 is 10. Its
// receive FIFO then falls behind a line that sends at the true rate and, 64 bytes later,
// drops bytes no real UART would. The harness sets the UART's byte time to the true one.
static avr_uart_t *uart0;

static avr_cycle_count_t byte_cycles(void) {
  unsigned ubrr = (unsigned)avr->data[R_UBRR0L] | ((unsigned)(avr->data[R_UBRR0H] & 0x0F) << 8);
  unsigned div = (avr->data[R_UCSR0A] & 0x02) ? 8 : 16;  // U2X0
  return (avr_cycle_count_t)10 * div * (ubrr + 1);      // 8N1: 10 bit times
}

static unsigned ring_fill(void) {
  if (!serial_addr) return 0;
  uint8_t head = avr->data[serial_addr + HS_RX_HEAD], tail = avr->data[serial_addr + HS_RX_TAIL];
  return (unsigned)(head - tail) % RX_RING;
}

static avr_cycle_count_t rx_pump(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a;
  (void)param;
  avr_cycle_count_t bc = byte_cycles();
  if (uart0->cycles_per_byte != bc) uart0->cycles_per_byte = bc;
  if (rxq_len > 0) {
    uint8_t c = rxq[rxq_head];
    rxq_head = (rxq_head + 1) % sizeof(rxq);
    rxq_len--;
    unsigned fill = ring_fill();
    if (fill > rx_peak) rx_peak = fill;
    rx_bytes++;
    watch_byte(c);
    unsigned pending = (unsigned)(uart0->input.write - uart0->input.read) % uart_fifo_fifo_size;
    if (pending >= 2) {
      rx_drop++;  // UDR's 2-byte FIFO still full: a data overrun, the byte is lost (DOR0)
    } else {
      if (fill >= RX_RING - 1) rx_drop++;  // the ISR will find the ring full and drop it
      avr_raise_irq(uart_in, c);
    }
  }
  return when + bc;
}

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  uint8_t c = (uint8_t)value;
  if (write(pty_master, &c, 1) < 0) { /* nobody reading: the byte is lost, as on a real line */ }
}

// every new OCR1A value the firmware writes (a write watcher next to the timer's own, which
// simavr multiplexes): one event line, so a test can count the commands the firmware acted on
static int ocr1a_last = -1;

static void ocr1a_written(struct avr_t *a, avr_io_addr_t addr, uint8_t v, void *param) {
  (void)a;
  (void)addr;
  (void)param;
  if (v == ocr1a_last) return;
  ocr1a_last = v;
  printf("P %lld %u\n", (long long)(avr->cycle / (F_CPU_HZ / 1000000UL)), v);
}

static void brake_pin(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  if (value) brake_rise_cycle = avr->cycle;
  else brake_fall_cycle = avr->cycle;
}

// ---- encoder --------------------------------------------------------------------------------
static int64_t enc_pos, enc_target;
static avr_cycle_count_t enc_step_cycles = 2000, enc_last_update;
static const uint8_t GRAY[4] = {0, 1, 3, 2};  // AB states in payout order (firmware's table)

// The board drives pins 2, 3 and 7 (PORTD) from outside: simavr's "external" levels, which a
// PORTD write (the firmware's INPUT_PULLUP) re-asserts instead of the pull-up
static uint8_t portd_ext;

static void drive_pin(avr_irq_t *irq, int bit, int level) {
  portd_ext = (uint8_t)(level ? portd_ext | (1u << bit) : portd_ext & ~(1u << bit));
  avr_ioport_external_t ext = {.name = 'D', .mask = (1u << 2) | (1u << 3) | (1u << 7),
                               .value = portd_ext};
  avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('D'), &ext);
  avr_raise_irq(irq, (uint32_t)level);
}

static void set_encoder_pins(int64_t pos) {
  uint8_t s = GRAY[((pos % 4) + 4) % 4];
  drive_pin(enc_a, 2, (s >> 1) & 1);
  drive_pin(enc_b, 3, s & 1);
}

static avr_cycle_count_t enc_pump(avr_t *a, avr_cycle_count_t when, void *param) {
  (void)a;
  (void)param;
  if (enc_pos != enc_target) {
    enc_pos += enc_target > enc_pos ? 1 : -1;
    set_encoder_pins(enc_pos);
  }
  return when + enc_step_cycles;
}

static void encoder_update(int64_t target) {
  int64_t d = target > enc_pos ? target - enc_pos : enc_pos - target;
  avr_cycle_count_t since = avr->cycle - enc_last_update;
  enc_last_update = avr->cycle;
  if (since > F_CPU_HZ / 10) since = F_CPU_HZ / 100;  // first update or a pause: 10 ms
  avr_cycle_count_t step = d > 0 ? since / (avr_cycle_count_t)d : 2000;
  if (step < 800) step = 800;  // at most 20 000 edges/s: twice the feeder's top speed (1.2 m/s
                               // on R = 0.04 m with 2048 ticks/rev: 9 800 edges/s)
  if (step > 16000) step = 16000;
  enc_step_cycles = step;
  enc_target = target;
}

// What the board around the MCU sets up, at power-up and again after a reset (avr_reset resets
// the UART's flags and drops every cycle timer): UART0 without stdio echo or poll-sleep (it
// would sleep the simulation), the INT0/INT1 level emulation off, the RX and encoder pumps, and
// the pins and ADC levels the board holds (the e-stop loop, the encoder, the analog inputs).
static uint8_t estop_level;
static uint32_t adc0_mv, adc1_mv;

static void attach_board(void) {
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  // INT0/INT1 power up in "low level" mode, for which simavr polls the pin every cycle while it
  // is low (until it goes high): with the encoder parked at 00 that would cost 5x the run time.
  // The firmware uses CHANGE (attachInterrupt), never level mode: turn that emulation off.
  avr_extint_set_strict_lvl_trig(avr, 0, 0);
  avr_extint_set_strict_lvl_trig(avr, 1, 0);
  set_encoder_pins(enc_pos);
  drive_pin(estop, 7, estop_level);
  avr_raise_irq(adc0, adc0_mv);
  avr_raise_irq(adc1, adc1_mv);
  avr_cycle_timer_register(avr, 16000, rx_pump, NULL);
  avr_cycle_timer_register(avr, 16000, enc_pump, NULL);
}

// ---- control channel --------------------------------------------------------------------------
static char ctl[4096];
static size_t ctl_len;

static int control_line(char *s) {
  long a, b;
  long long t;
  if (sscanf(s, "adc %ld %ld", &a, &b) == 2 && (a == 0 || a == 1) && b >= 0 && b <= 5000) {
    *(a == 0 ? &adc0_mv : &adc1_mv) = (uint32_t)b;
    avr_raise_irq(a == 0 ? adc0 : adc1, (uint32_t)b);
  } else if (sscanf(s, "estop %ld", &a) == 1 && (a == 0 || a == 1)) {
    estop_level = (uint8_t)a;
    drive_pin(estop, 7, (int)a);
  } else if (sscanf(s, "enc %lld", &t) == 1) {
    encoder_update((int64_t)t);
  } else if (strncmp(s, "glitch", 6) == 0) {
    enc_target = enc_pos = enc_pos + 2;  // skip a state: both channels change together
    set_encoder_pins(enc_pos);
  } else if (sscanf(s, "reset %ld", &a) == 1 && a >= 0 && a <= 15) {
    avr_reset(avr);  // the peripherals and simavr's cycle timers too: the board is re-attached
    attach_board();
    avr->data[R_MCUSR] = (uint8_t)a;  // what the chip's reset logic leaves for the firmware

  } else if (strncmp(s, "quit", 4) == 0) {
    return 1;
  } else if (s[0] != '\0') {
    fprintf(stderr, "feeder_hil: bad control line: %s\n", s);
  }
  return 0;
}

static int poll_inputs(void) {
  struct pollfd p[2] = {{.fd = 0, .events = POLLIN}, {.fd = pty_master, .events = POLLIN}};
  if (poll(p, 2, 0) <= 0) return 0;
  if (p[1].revents & POLLIN) {
    uint8_t buf[4096];
    ssize_t n = read(pty_master, buf, sizeof(buf));
    for (ssize_t i = 0; i < n && rxq_len < sizeof(rxq); i++) {
      rxq[(rxq_head + rxq_len) % sizeof(rxq)] = buf[i];
      rxq_len++;
    }
  }
  if (p[0].revents & (POLLIN | POLLHUP)) {
    ssize_t n = read(0, ctl + ctl_len, sizeof(ctl) - 1 - ctl_len);
    if (n <= 0) return 1;  // the controller went away
    ctl_len += (size_t)n;
    char *nl;
    while ((nl = memchr(ctl, '\n', ctl_len)) != NULL) {
      *nl = '\0';
      if (control_line(ctl)) return 1;
      size_t used = (size_t)(nl - ctl) + 1;
      memmove(ctl, ctl + used, ctl_len - used);
      ctl_len -= used;
    }
    if (ctl_len == sizeof(ctl) - 1) ctl_len = 0;
  }
  return 0;
}

static long long us(avr_cycle_count_t c) { return (long long)(c / (F_CPU_HZ / 1000000UL)); }

static void print_state(void) {
  uint8_t portb = avr->data[R_PORTB], tccr1a = avr->data[R_TCCR1A];
  int pwm_mode = (tccr1a & 0x80) != 0;  // COM1A1: Timer1 drives OC1A (pin 9)
  unsigned duty = pwm_mode ? avr->data[R_OCR1AL] : ((portb & 0x02) ? 255u : 0u);
  printf("S %lld %u %d %d %d %d %lld %llu %u %llu %llu %lld %lld %lld %lld\n", us(avr->cycle), duty,
         portb & 1, (portb >> 2) & 1, (portb >> 3) & 1, pwm_mode, (long long)enc_pos,
         (unsigned long long)rx_bytes, rx_peak, (unsigned long long)rx_drop,
         (unsigned long long)cmd_frames, last_cmd_cycle ? us(last_cmd_cycle) : -1LL,
         brake_rise_cycle ? us(brake_rise_cycle) : -1LL,
         brake_fall_cycle ? us(brake_fall_cycle) : -1LL, (long long)lag_us);
  fflush(stdout);
}

static int64_t now_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: feeder_hil FIRMWARE.elf [SERIAL_ADDR]\n");
    return 2;
  }
  int saved_stdout = dup(1);  // simavr's loader talks on stdout: keep stdout for the protocol
  int devnull = open("/dev/null", O_WRONLY);
  dup2(devnull, 1);
  close(devnull);
  elf_firmware_t fw;
  memset(&fw, 0, sizeof(fw));
  if (elf_read_firmware(argv[1], &fw) != 0) {
    fprintf(stderr, "feeder_hil: cannot read %s\n", argv[1]);
    return 1;
  }
  strcpy(fw.mmcu, "atmega328p");
  fw.frequency = F_CPU_HZ;
  avr = avr_make_mcu_by_name(fw.mmcu);
  if (avr == NULL) return 1;
  avr_init(avr);
  avr_load_firmware(avr, &fw);
  avr->frequency = F_CPU_HZ;
  fflush(stdout);
  dup2(saved_stdout, 1);
  close(saved_stdout);
  avr->vcc = avr->avcc = avr->aref = 5000;  // Uno: AVCC = 5 V, the analogRead reference
  if (argc > 2) serial_addr = (uint16_t)(strtoul(argv[2], NULL, 0) & 0xFFFF);

  uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  for (avr_io_t *io = avr->io_port; io != NULL; io = io->next) {
    if (strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == '0') uart0 = (avr_uart_t *)io;
  }
  if (uart0 == NULL) {
    fprintf(stderr, "feeder_hil: no UART0 in this simavr\n");
    return 1;
  }
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                          uart_out, NULL);
  int slave;
  char name[128];
  if (openpty(&pty_master, &slave, name, NULL, NULL) != 0) {
    perror("feeder_hil: openpty");
    return 1;
  }
  struct termios t;
  tcgetattr(slave, &t);
  cfmakeraw(&t);
  tcsetattr(slave, TCSANOW, &t);  // the slave stays open: host reopens never hang up the master
  fcntl(pty_master, F_SETFL, O_NONBLOCK);

  enc_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
  enc_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 3);
  estop = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 7);
  adc0 = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
  adc1 = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC1);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 2), brake_pin, NULL);
  avr_register_io_write(avr, R_OCR1AL, ocr1a_written, NULL);
  set_encoder_pins(0);
  drive_pin(estop, 7, 0);  // e-stop loop closed
  avr_raise_irq(adc0, 0);
  avr_raise_irq(adc1, 0);
  attach_board();

  printf("pty %s\n", name);
  fflush(stdout);

  const avr_cycle_count_t state_every = F_CPU_HZ / 250;  // 4 ms
  avr_cycle_count_t next_state = 0, next_poll = 0;
  int64_t t0 = now_ns();
  for (;;) {
    int st = avr_run(avr);
    if (st == cpu_Done || st == cpu_Crashed) {
      fprintf(stderr, "feeder_hil: the MCU stopped (state %d) at %lld us\n", st, us(avr->cycle));
      return 3;
    }
    if (avr->cycle < next_poll) continue;
    next_poll = avr->cycle + F_CPU_HZ / 1000;  // every 1 ms of MCU time
    int64_t sim_ns = (int64_t)avr_cycles_to_nsec(avr, avr->cycle);
    int64_t ahead = sim_ns - (now_ns() - t0);
    if (ahead > 200000) {
      struct timespec ts = {.tv_sec = 0, .tv_nsec = (long)ahead};
      nanosleep(&ts, NULL);
      lag_us = 0;
    } else if (ahead < 0) {
      lag_us = -ahead / 1000;
    }
    if (poll_inputs()) break;
    if (avr->cycle >= next_state) {
      next_state = avr->cycle + state_every;
      if (serial_addr && next_state == avr->cycle + state_every && avr->cycle > F_CPU_HZ / 10) {
        // layout check once Serial.begin() has run: the object must point at UBRR0H and UDR0
        uint16_t ubrrh = (uint16_t)(avr->data[serial_addr + HS_UBRRH] | avr->data[serial_addr + HS_UBRRH + 1] << 8);
        uint16_t udr = (uint16_t)(avr->data[serial_addr + HS_UDR] | avr->data[serial_addr + HS_UDR + 1] << 8);
        if (ubrrh != R_UBRR0H || udr != R_UDR0) {
          fprintf(stderr, "feeder_hil: Serial at 0x%x does not look like HardwareSerial "
                  "(ubrrh 0x%x udr 0x%x)\n", serial_addr, ubrrh, udr);
          return 4;
        }
      }
      print_state();
    }
  }
  return 0;
}

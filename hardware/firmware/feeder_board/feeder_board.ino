// tetherctl feeder board firmware: docs/feeder-protocol.md version 1 (reference sketch).
//
// Target: Arduino Uno/Nano (ATmega328P) or any board with attachInterrupt on two pins, driving
// an H-bridge with PWM + DIR + BRAKE inputs (e.g. Pololu VNH5019 / Cytron MD10C style), a
// quadrature encoder on pins 2 and 3, motor current on A0, supply voltage on A1 through a
// divider, an emergency stop (normally closed to GND) on pin 7.
//
// Protocol: ASCII lines  $TC<TYPE>,<version>,<seq>,...*<CRC16 hex>\r\n
//   host -> board: CMD (pwm/enable/brake), CFG (ticks_per_rev, watchdog_ms, rate_hz), PING
//   board -> host: FB (feedback at rate_hz), CFA, PONG, NAK, BOOT (once, at every boot)
// Watchdog: no valid CMD for watchdog_ms (default 250) -> duty 0, brake on, WATCHDOG bit set,
// until the next valid CMD. Power-up starts tripped. Only CMD feeds the watchdog.
//
// SPDX-License-Identifier: MIT

#include <Arduino.h>
#include <avr/eeprom.h>
#include <stdlib.h>
#include <string.h>

// ---- pins and electrical constants (adapt to your board) --------------------------------------
const uint8_t PIN_ENC_A = 2;
const uint8_t PIN_ENC_B = 3;
const uint8_t PIN_PWM = 9;     // H-bridge PWM input
const uint8_t PIN_DIR = 8;     // H-bridge direction (HIGH = payout)
const uint8_t PIN_BRAKE = 10;  // H-bridge brake (HIGH = both low-side on)
const uint8_t PIN_ENABLE = 11; // H-bridge enable (LOW = free-wheel)
const uint8_t PIN_ESTOP = 7;   // normally closed to GND; open = emergency stop
const uint8_t PIN_CURRENT = A0;
const uint8_t PIN_SUPPLY = A1;
const float CURRENT_MA_PER_COUNT = 34.0;   // e.g. VNH5019 CS: 140 mV/A into a 10-bit 5 V ADC
const float SUPPLY_MV_PER_COUNT = 14.66;   // 15k/4.7k divider into a 10-bit 5 V ADC
const long OVERCURRENT_MA = 8000;
const long UNDERVOLTAGE_MV = 10500;

// ---- protocol constants -------------------------------------------------------------------------
const uint8_t PROTOCOL_VERSION = 1;
const char FIRMWARE_ID[] = "tc-fb-1.1";
const uint8_t MAX_LINE = 96;
const uint8_t FAULT_WATCHDOG = 1, FAULT_OVERCURRENT = 2, FAULT_UNDERVOLTAGE = 4,
              FAULT_ENCODER = 8, FAULT_ESTOP = 16, FAULT_DRIVER = 32;
const uint8_t NAK_BAD_VERSION = 1, NAK_BAD_VALUE = 2, NAK_UNKNOWN_TYPE = 3;

// ---- state ----------------------------------------------------------------------------------------
volatile long encoderTicks = 0;  // payout positive
long ticksPerRev = 2048;
unsigned int watchdogMs = 250;
unsigned int rateHz = 50;

int pwmPermille = 0;  // commanded
bool enableCmd = false;
bool brakeCmd = true;
bool watchdogTripped = true;  // power-up: held until the first valid CMD
unsigned long lastCmdMs = 0;
unsigned long lastReportMs = 0;
unsigned long nextReportUs = 0;  // report schedule in µs: 1000 / rate_hz ms is rarely whole
long lastReportTicks = 0;
unsigned int txSeq = 0;

char line[MAX_LINE + 1];
uint8_t lineLen = 0;
bool inFrame = false;

// ---- the board's life (issue 20) ------------------------------------------------------------------
// The host must know when the board restarted: its count starts again at 0 and its
// configuration at the defaults above. A boot counter in EEPROM (one more at every boot,
// wrapping at 65536) and the reset cause (MCUSR: 1 power-on, 2 external/reset pin, 4 brown-out,
// 8 watchdog) go out in TCBOOT at every boot and in every TCPONG. MCUSR is read before main()
// and cleared (.init3), as the AVR keeps its bits across resets; a bootloader that clears it
// first leaves 0 here.
uint16_t *const EEPROM_BOOT_COUNT = (uint16_t *)0;
uint16_t bootCount = 0;
uint8_t resetCause __attribute__((section(".noinit")));
void readResetCause(void) __attribute__((naked, used, section(".init3")));
void readResetCause(void) {
  resetCause = MCUSR & 0x0F;
  MCUSR = 0;
}

// ---- CRC-16/CCITT-FALSE ---------------------------------------------------------------------------
uint16_t crc16(const char *data, size_t len) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < len; i++) {
    crc ^= (uint16_t)(uint8_t)data[i] << 8;
    for (uint8_t b = 0; b < 8; b++) {
      crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
  }
  return crc;
}

// ---- encoder (x4 quadrature) ----------------------------------------------------------------------
// Both channels changing between two interrupts is an illegal transition: an edge was lost
// (noise, a broken channel, edges faster than the interrupt), so the count is no longer true.
// It latches the ENCODER fault bit until the next valid CFG (the host sends one on every
// (re)connection): the host must not trust a length from this count.
volatile bool encoderFault = false;
// Over-current latches: braking takes the current away at once, so an unlatched trip would
// release the brake on the next pass of loop() and drive a jammed motor in bursts (and report
// the bit only in the samples that happen to fall in a burst). Cleared by a CMD that holds
// (brake=1) or switches the driver off (enable=0): the host's reaction to the fault bit.
bool overcurrentLatched = false;
// The e-stop latches the same way: closing the e-stop loop again must not restart the motor by
// itself (IEC 60204-1, 9.2.5.4); a holding/disabling CMD with the loop closed re-arms it.
bool estopLatched = false;

void onEncoder() {
  static uint8_t prev = 0;
  uint8_t now = (digitalRead(PIN_ENC_A) << 1) | digitalRead(PIN_ENC_B);
  static const int8_t table[16] = {0, 1, -1, 0, -1, 0, 0, 1, 1, 0, 0, -1, 0, -1, 1, 0};
  encoderTicks += table[(prev << 2) | now];
  if ((prev ^ now) == 3) encoderFault = true;
  prev = now;
}

// ---- output -------------------------------------------------------------------------------------
void sendBody(const char *body) {
  char out[MAX_LINE + 8];
  uint16_t crc = crc16(body, strlen(body));
  snprintf(out, sizeof(out), "$%s*%04X\r\n", body, crc);
  Serial.write(out);
}

void sendNak(unsigned int seq, uint8_t code) {
  char body[40];
  snprintf(body, sizeof(body), "TCNAK,%u,%u,%u", PROTOCOL_VERSION, seq, code);
  sendBody(body);
}

void applyMotor(int permille, bool enable, bool brake) {
  if (brake) {
    analogWrite(PIN_PWM, 0);
    digitalWrite(PIN_ENABLE, HIGH);
    digitalWrite(PIN_BRAKE, HIGH);
    return;
  }
  digitalWrite(PIN_BRAKE, LOW);
  digitalWrite(PIN_ENABLE, enable ? HIGH : LOW);
  digitalWrite(PIN_DIR, permille >= 0 ? HIGH : LOW);
  long duty = (long)abs(permille) * 255L / 1000L;
  analogWrite(PIN_PWM, enable ? (int)duty : 0);
}

void holdMotor() { applyMotor(0, true, true); }

// ---- input parsing ----------------------------------------------------------------------------------
// Strict integer: -?[0-9]{1,11}, within [lo, hi]. Returns false otherwise (no NaN/inf/hex/space).
bool parseInt(const char *s, long lo, long hi, long *out) {
  const char *p = s;
  if (*p == '-') p++;
  size_t digits = 0;
  while (p[digits] >= '0' && p[digits] <= '9') digits++;
  if (digits == 0 || digits > 11 || p[digits] != '\0') return false;
  char *end;
  long v = strtol(s, &end, 10);
  if (*end != '\0' || v < lo || v > hi) return false;
  *out = v;
  return true;
}

// Splits body in place at ','; returns the field count (at most maxFields).
uint8_t splitFields(char *body, char **fields, uint8_t maxFields) {
  uint8_t n = 0;
  fields[n++] = body;
  for (char *p = body; *p && n < maxFields; p++) {
    if (*p == ',') {
      *p = '\0';
      fields[n++] = p + 1;
    }
  }
  return n;
}

void handleLine(char *text, uint8_t len) {
  // text = "$....*CCCC" without the line end
  if (len < 7 || text[0] != '$') return;
  char *star = strrchr(text, '*');
  if (star == NULL || (text + len) - star - 1 != 4) return;
  for (uint8_t i = 1; i <= 4; i++) {
    char c = star[i];
    if (!((c >= '0' && c <= '9') || (c >= 'A' && c <= 'F'))) return;
  }
  uint16_t want = (uint16_t)strtoul(star + 1, NULL, 16);
  *star = '\0';
  char *body = text + 1;
  if (crc16(body, strlen(body)) != want) return;  // wrong CRC: dropped silently

  char *f[12];
  uint8_t n = splitFields(body, f, 12);
  long seq = 0;
  bool seqOk = n > 2 && parseInt(f[2], 0, 65535, &seq);
  long version;
  if (n < 3 || !parseInt(f[1], 0, 255, &version)) { sendNak(seqOk ? seq : 0, NAK_BAD_VALUE); return; }
  if (version != PROTOCOL_VERSION) { sendNak(seqOk ? seq : 0, NAK_BAD_VERSION); return; }
  if (!seqOk) { sendNak(0, NAK_BAD_VALUE); return; }

  if (strcmp(f[0], "TCCMD") == 0) {
    long pwm, en, br;
    if (n != 6 || !parseInt(f[3], -1000, 1000, &pwm) || !parseInt(f[4], 0, 1, &en) ||
        !parseInt(f[5], 0, 1, &br)) {
      sendNak(seq, NAK_BAD_VALUE);
      return;
    }
    pwmPermille = (int)pwm;
    enableCmd = en == 1;
    brakeCmd = br == 1;
    if (brakeCmd || !enableCmd) {  // the host holds: re-armed (if the cause has gone)
      overcurrentLatched = false;
      estopLatched = digitalRead(PIN_ESTOP) == HIGH;
    }
    lastCmdMs = millis();
    watchdogTripped = false;
  } else if (strcmp(f[0], "TCCFG") == 0) {
    long tpr, wd, hz;
    if (n != 6 || !parseInt(f[3], 1, 1000000L, &tpr) || !parseInt(f[4], 50, 5000, &wd) ||
        !parseInt(f[5], 1, 200, &hz)) {
      sendNak(seq, NAK_BAD_VALUE);
      return;
    }
    ticksPerRev = tpr;
    encoderFault = false;  // a new connection judges the count afresh
    watchdogMs = (unsigned int)wd;
    rateHz = (unsigned int)hz;
    nextReportUs = micros();
    char out[64];
    snprintf(out, sizeof(out), "TCCFA,%u,%ld,%ld,%u,%u", PROTOCOL_VERSION, seq, ticksPerRev,
             watchdogMs, rateHz);
    sendBody(out);
  } else if (strcmp(f[0], "TCPING") == 0) {
    if (n != 3) { sendNak(seq, NAK_BAD_VALUE); return; }
    char out[56];
    snprintf(out, sizeof(out), "TCPONG,%u,%ld,%u,%u,%s", PROTOCOL_VERSION, seq, bootCount,
             resetCause, FIRMWARE_ID);
    sendBody(out);
  } else if (strncmp(f[0], "TC", 2) == 0) {
    sendNak(seq, NAK_UNKNOWN_TYPE);
  }
}

void pollSerial() {
  while (Serial.available() > 0) {
    char c = (char)Serial.read();
    if (c == '$') {  // always restarts a frame
      inFrame = true;
      lineLen = 0;
      line[lineLen++] = c;
    } else if (!inFrame) {
      continue;
    } else if (c == '\r' || c == '\n') {
      line[lineLen] = '\0';
      handleLine(line, lineLen);
      inFrame = false;
      lineLen = 0;
    } else if (lineLen >= MAX_LINE - 2) {
      inFrame = false;  // overlong: drop, wait for the next '$'
      lineLen = 0;
    } else {
      line[lineLen++] = c;
    }
  }
}

// ---- faults, watchdog, report ------------------------------------------------------------------------
uint8_t readFaults(long currentMa, long supplyMv) {
  uint8_t faults = 0;
  if (watchdogTripped) faults |= FAULT_WATCHDOG;
  if (encoderFault) faults |= FAULT_ENCODER;
  if (labs(currentMa) > OVERCURRENT_MA) overcurrentLatched = true;
  if (overcurrentLatched) faults |= FAULT_OVERCURRENT;
  if (supplyMv < UNDERVOLTAGE_MV) faults |= FAULT_UNDERVOLTAGE;
  if (digitalRead(PIN_ESTOP) == HIGH) estopLatched = true;
  if (estopLatched) faults |= FAULT_ESTOP;
  return faults;
}

void report(unsigned long nowMs) {
  noInterrupts();
  long ticks = encoderTicks;
  interrupts();
  unsigned long dtMs = nowMs - lastReportMs;
  long speedMrad = 0;
  if (dtMs > 0) {
    // wheel speed = d(ticks)/dt * 2 pi / N, in mrad/s
    float radPerS = (float)(ticks - lastReportTicks) * 6283.1853f / (float)ticksPerRev / (float)dtMs;
    speedMrad = (long)(radPerS * 1000.0f);
  }
  lastReportMs = nowMs;
  lastReportTicks = ticks;
  long currentMa = (long)(analogRead(PIN_CURRENT) * CURRENT_MA_PER_COUNT);
  long supplyMv = (long)(analogRead(PIN_SUPPLY) * SUPPLY_MV_PER_COUNT);
  uint8_t faults = readFaults(currentMa, supplyMv);
  bool held = watchdogTripped || (faults & (FAULT_ESTOP | FAULT_OVERCURRENT)) || brakeCmd;
  int applied = (held || !enableCmd) ? 0 : pwmPermille;
  char body[MAX_LINE];
  snprintf(body, sizeof(body), "TCFB,%u,%u,%lu,%ld,%ld,%d,%ld,%ld,%u,%u,%u", PROTOCOL_VERSION,
           txSeq, nowMs, ticks, speedMrad, applied, currentMa, supplyMv, faults,
           held ? 1 : 0, enableCmd ? 1 : 0);
  sendBody(body);
  txSeq = (txSeq + 1) & 0xFFFF;
}

void setup() {
  pinMode(PIN_PWM, OUTPUT);
  pinMode(PIN_DIR, OUTPUT);
  pinMode(PIN_BRAKE, OUTPUT);
  pinMode(PIN_ENABLE, OUTPUT);
  pinMode(PIN_ESTOP, INPUT_PULLUP);
  pinMode(PIN_ENC_A, INPUT_PULLUP);
  pinMode(PIN_ENC_B, INPUT_PULLUP);
  holdMotor();
  attachInterrupt(digitalPinToInterrupt(PIN_ENC_A), onEncoder, CHANGE);
  attachInterrupt(digitalPinToInterrupt(PIN_ENC_B), onEncoder, CHANGE);
  Serial.begin(115200);
  bootCount = eeprom_read_word(EEPROM_BOOT_COUNT) + 1;  // 0xFFFF (erased) + 1 = 0
  eeprom_update_word(EEPROM_BOOT_COUNT, bootCount);
  char boot[56];
  snprintf(boot, sizeof(boot), "TCBOOT,%u,%u,%u,%u,%s", PROTOCOL_VERSION, txSeq, bootCount,
           resetCause, FIRMWARE_ID);
  sendBody(boot);
  txSeq = (txSeq + 1) & 0xFFFF;
  lastReportMs = millis();
  nextReportUs = micros();
}

void loop() {
  pollSerial();
  unsigned long now = millis();
  if (!watchdogTripped && now - lastCmdMs > watchdogMs) {
    watchdogTripped = true;  // no valid CMD in time: stop the motor
  }
  long currentMa = (long)(analogRead(PIN_CURRENT) * CURRENT_MA_PER_COUNT);
  uint8_t faults = readFaults(currentMa, UNDERVOLTAGE_MV);  // supply checked in report()
  if (watchdogTripped || (faults & (FAULT_ESTOP | FAULT_OVERCURRENT))) {
    holdMotor();
  } else {
    applyMotor(pwmPermille, enableCmd, brakeCmd);
  }
  unsigned long nowUs = micros();
  if ((long)(nowUs - nextReportUs) >= 0) {
    unsigned long periodUs = 1000000UL / rateHz;
    nextReportUs += periodUs;
    if ((long)(nowUs - nextReportUs) >= 0) nextReportUs = nowUs + periodUs;  // fell behind: no burst
    report(now);
  }
}

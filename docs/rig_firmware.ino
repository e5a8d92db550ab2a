// hystctl rig protocol, reference firmware (docs/rig_protocol.md) -- documentation, not built.
//
// Board: Teensy 4.x (USB serial, 480 Mbit/s; any Arduino-class board with float hardware works
// the same way). One input (a DAC driving the amplifier, e.g. an MCP4922 on SPI or the Teensy
// 3.6's DAC0) and one output (a sensor on an ADC). Adapt N_IN, N_OUT, writeDac(), readAdc()
// and the limits to the rig; keep the checks, the clip and the watchdog.

#include <Arduino.h>

const uint8_t N_IN = 1, N_OUT = 1;
const float U_MIN[N_IN] = {0.5f}, U_MAX[N_IN] = {3.5f};   // the device's own hard limits (kV)
const float U_SAFE[N_IN] = {0.5f};                        // where it goes on any fault
const uint32_t WATCHDOG_US = 50000;                       // no command for 50 ms -> safe

enum : uint8_t { ST_SAFE = 0x01, ST_WATCHDOG = 0x02, ST_CLIPPED = 0x04, ST_FAULT = 0x80 };

static uint8_t rx[12 + 4 * 255 * 8], tx[12 + 4 * 255 * 8];
static size_t have = 0;
static uint32_t nextSeq = 0, dtNs = 0;
static bool configured = false, latched = false, tripped = false;
static elapsedMicros sinceCommand;

uint16_t crc16(const uint8_t *p, size_t n) {          // CRC-16/CCITT-FALSE
  uint16_t c = 0xFFFF;
  while (n--) {
    c ^= (uint16_t)(*p++) << 8;
    for (int i = 0; i < 8; i++) c = (c & 0x8000) ? (c << 1) ^ 0x1021 : (c << 1);
  }
  return c;
}

void writeDac(const float *u) { /* scale u[i] (kV) to DAC counts and write them */ }
void readAdc(float *y) { /* read the sensor(s), scale to mm */ y[0] = 0.0f; }

void applySafe() { writeDac(U_SAFE); latched = true; }

void sendFrame(char type, uint32_t seq, uint8_t status, const float *v, uint8_t n, uint8_t w) {
  tx[0] = 0xA5; tx[1] = 0x5A; tx[2] = type; tx[3] = n; tx[4] = w; tx[5] = status;
  memcpy(tx + 6, &seq, 4);                         // little-endian on ARM
  memcpy(tx + 10, v, 4u * n * w);
  size_t len = 10 + 4u * n * w;
  uint16_t c = crc16(tx + 2, len - 2);
  tx[len] = c & 0xFF; tx[len + 1] = c >> 8;
  Serial.write(tx, len + 2);
  Serial.send_now();                               // do not wait for the USB frame to fill
}

void sendError(uint32_t seq, float code) {
  sendFrame('E', seq, latched ? ST_SAFE : 0, &code, 1, 1);
}

void handle(size_t len) {
  uint8_t type = rx[2], n = rx[3], w = rx[4];
  uint32_t seq; memcpy(&seq, rx + 6, 4);
  const float *v = (const float *)(rx + 10);       // Teensy 4: unaligned float reads are fine
  if (type == 'H') {
    float ver = v[0], ns = v[1];
    if ((int)ver != 1) return sendError(seq, 9);
    if ((int)v[2] != N_IN || (int)v[3] != N_OUT) return sendError(seq, 6);
    dtNs = (uint32_t)ns;                           // check it against what the rig can keep
    nextSeq = 0; configured = true; latched = false; tripped = false;
    float hello[3 + N_OUT] = {1, N_IN, N_OUT};
    readAdc(hello + 3);
    sinceCommand = 0;
    return sendFrame('H', 0, 0, hello, 1, 3 + N_OUT);
  }
  if (type == 'S') {                               // the host's safe values: at once, latched
    float y[N_OUT];
    writeDac(v); latched = true; readAdc(y);
    return sendFrame('M', seq, ST_SAFE, y, 1, N_OUT);
  }
  if (type != 'C' || w != N_IN || n != 1) { applySafe(); return sendError(seq, 2); }
  if (!configured) return sendError(seq, 4);
  if (tripped) return sendError(seq, 8);
  if (latched) return sendError(seq, 10);
  if (seq != nextSeq) { applySafe(); return sendError(seq, 3); }
  uint8_t status = 0;
  float u[N_IN], y[N_OUT];
  for (int i = 0; i < N_IN; i++) {                 // the device's own clip, last line of defence
    u[i] = v[i];
    if (!(u[i] >= U_MIN[i])) { u[i] = U_MIN[i]; status |= ST_CLIPPED; }  // NaN too
    if (u[i] > U_MAX[i]) { u[i] = U_MAX[i]; status |= ST_CLIPPED; }
  }
  writeDac(u);
  sinceCommand = 0;
  nextSeq = seq + 1;
  readAdc(y);                                      // sample as late as possible before answering
  sendFrame('M', seq, status, y, 1, N_OUT);
}

void setup() {
  writeDac(U_SAFE);                                // power-up: safe before anything else
  Serial.begin(2000000);                           // USB CDC ignores the rate; a UART does not
}

void loop() {
  if (configured && !tripped && !latched && sinceCommand > WATCHDOG_US) {
    applySafe(); tripped = true;                   // the host stopped: go safe on our own
  }
  if (!Serial.dtr() && configured) { applySafe(); configured = false; }  // port closed
  while (Serial.available() && have < sizeof(rx)) rx[have++] = Serial.read();
  // resynchronize on A5 5A
  size_t start = 0;
  while (start + 1 < have && !(rx[start] == 0xA5 && rx[start + 1] == 0x5A)) start++;
  if (start) { memmove(rx, rx + start, have - start); have -= start; }
  if (have < 12) return;
  size_t total = 12 + 4u * rx[3] * rx[4];
  if (total > sizeof(rx)) { have = 0; applySafe(); return; }
  if (have < total) return;
  uint16_t c = crc16(rx + 2, total - 4);
  if (rx[total - 2] != (c & 0xFF) || rx[total - 1] != (c >> 8)) {
    uint32_t seq; memcpy(&seq, rx + 6, 4);
    applySafe(); sendError(seq, 1);
  } else {
    handle(total);
  }
  memmove(rx, rx + total, have - total);
  have -= total;
}

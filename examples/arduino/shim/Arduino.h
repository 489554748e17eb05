// A minimal host stand-in for the Arduino core, enough for the Pixy2 Arduino library and a
// line-following sketch to build on a PC and run against pixytrack (`kind = "pixy2"`).
//
// Time is the simulator's: millis() and micros() read the simulated clock, delay() waits in
// simulated time (the wheels keep their last command). delayMicroseconds() returns at once:
// the Pixy2 library only uses it to pace its retries, and a retry after a busy reply is
// answered with the next frame anyway.
#ifndef PIXYTRACK_ARDUINO_H
#define PIXYTRACK_ARDUINO_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint8_t byte;
typedef bool boolean;

unsigned long millis();
unsigned long micros();
void delay(unsigned long ms);
void delayMicroseconds(unsigned int us);

// Serial: prints go to standard output (the run's controller.log).
class HostSerial
{
public:
  void begin(unsigned long) {}
  size_t print(const char *s) { return fputs(s, stdout) >= 0 ? strlen(s) : 0; }
  size_t print(char c) { return fputc(c, stdout) != EOF; }
  size_t print(int x) { return printf("%d", x); }
  size_t print(unsigned int x) { return printf("%u", x); }
  size_t print(long x) { return printf("%ld", x); }
  size_t print(unsigned long x) { return printf("%lu", x); }
  size_t print(double x, int digits = 2) { return printf("%.*f", digits, x); }
  template <class T> size_t println(T x) { size_t n = print(x); n += println(); return n; }
  size_t println() { fputc('\n', stdout); fflush(stdout); return 1; }
  operator bool() const { return true; }
};
extern HostSerial Serial;

// The sketch's entry points.
void setup();
void loop();

#endif

// A host stand-in for the Arduino SPI library, so that a sketch using the Pixy2 library's
// default SPI link (`#include <Pixy2.h>`, `Pixy2 pixy;`) builds unchanged and talks to a
// simulated camera: the bytes the library clocks out are gathered into request packets and
// sent to the camera endpoint ($PIXY2_CAMERA, default 1); the bytes it clocks in are the
// camera's reply.
#ifndef PIXYTRACK_SPI_H
#define PIXYTRACK_SPI_H

#include <stdint.h>

#define MSBFIRST 1
#define LSBFIRST 0
#define SPI_MODE0 0
#define SPI_MODE1 1
#define SPI_MODE2 2
#define SPI_MODE3 3

struct SPISettings
{
  SPISettings() {}
  SPISettings(uint32_t, uint8_t, uint8_t) {}
};

class SPIClass
{
public:
  void begin();
  void end() {}
  void beginTransaction(SPISettings) {}
  void endTransaction() {}
  uint8_t transfer(uint8_t out);
};

extern SPIClass SPI;

#endif

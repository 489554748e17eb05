// Link2Sim: a link class for the Pixy2 Arduino library's TPixy2<LinkType> template that
// talks the Pixy2 packet protocol to a simulated camera of a pixytrack `kind = "pixy2"` run.
//
//   #include "Pixy2Sim.h"      // instead of <Pixy2.h>, <Pixy2I2C.h> or <Pixy2UART.h>
//   Pixy2Sim pixy;             // instead of Pixy2 pixy;
//   pixy.init();               // camera endpoint 1 ($PIXY2_CAMERA overrides); init(2): endpoint 2
//
// The endpoint's path comes from PIXYTRACK_PIXY2_<n>, set by the simulator: a Unix-domain
// socket, or a pseudo-terminal with `controller.pixy2_link = "pty"`.
#ifndef PIXYTRACK_SIMLINK_H
#define PIXYTRACK_SIMLINK_H

#include <stdint.h>

class Link2Sim
{
public:
  Link2Sim() : m_fd(-1) {}
  // arg: the camera endpoint (1..3), or the library's default argument for endpoint 1.
  int8_t open(uint32_t arg);
  void close();
  // Reads exactly len bytes (adding them into *cs when given); -1 when the link is closed.
  int16_t recv(uint8_t *buf, uint8_t len, uint16_t *cs = NULL);
  int16_t send(uint8_t *buf, uint8_t len);

private:
  int m_fd;
};

#endif

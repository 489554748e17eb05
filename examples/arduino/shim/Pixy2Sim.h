// The Pixy2 library's main template on the simulator link: `Pixy2Sim pixy;`.
#ifndef PIXYTRACK_PIXY2SIM_H
#define PIXYTRACK_PIXY2SIM_H

#include "Arduino.h"
#include "SimLink.h"
#include "TPixy2.h"

typedef TPixy2<Link2Sim> Pixy2Sim;

#endif

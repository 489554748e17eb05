// Line following with one Pixy2 and the Pixy2 Arduino library, in the manner of the Pixy2
// line-following demos: read the main vector, steer its head toward the frame centre with a
// PID, slow down at intersections, stop without a vector. The Pixy2 part is the library's,
// as on the robot (the default SPI link; build.sh's SPI stand-in reaches the simulator); the
// motor class is pixytrack's SimMotors. Built with -DUSE_LINK2SIM it uses the simulator's own
// link class through the library's template instead: `Pixy2Sim pixy;`.
#ifdef USE_LINK2SIM
#include "Pixy2Sim.h"
Pixy2Sim pixy;
#else
#include <Pixy2.h>
Pixy2 pixy;
#endif
#include "SimMotors.h"

SimMotors motors;

const double KP = 0.2, KI = 0.01, KD = 0.002;   // rad/s per cell, per cell s, per cell/s
const double SPEED = 1.0, SLOW = 0.5;           // m/s

double integral = 0, lastError = 0;
bool haveLast = false;
double r, b, dt;
int xCenter;

void setup()
{
  Serial.begin(115200);
  Serial.println("line_follow: starting");
  if (pixy.init() < 0)
  {
    Serial.println("line_follow: no Pixy2");
    exit(1);
  }
  pixy.changeProg("line");
  xCenter = pixy.frameWidth / 2;
  r = SimMotors::wheelRadius();
  b = SimMotors::halfTrack();
  dt = 1.0 / SimMotors::rate();
  char buf[64];
  sprintf(buf, "line_follow: frame %d x %d", pixy.frameWidth, pixy.frameHeight);
  Serial.println(buf);
}

void loop()
{
  int8_t res = pixy.line.getMainFeatures();
  if (res <= 0 || !(res & LINE_VECTOR))
  {
    motors.setSpeeds(0, 0);
    return;
  }
  Vector v = pixy.line.vectors[0];
  int x0 = v.m_x0, y0 = v.m_y0, x1 = v.m_x1, y1 = v.m_y1;
  if (y0 < y1)
  {
    // Pointing down the image: follow it the other way.
    x1 = x0;
  }
  double e = (double)(x1 - xCenter);
  integral += e * dt;
  double d = haveLast ? (e - lastError) / dt : 0.0;
  lastError = e;
  haveLast = true;
  double w = -(KP * e + KI * integral + KD * d);
  double speed = (v.m_flags & LINE_FLAG_INTERSECTION_PRESENT) ? SLOW : SPEED;
  motors.setSpeeds(speed / r - b * w / r, speed / r + b * w / r);
}

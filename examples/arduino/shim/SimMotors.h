// The robot's wheels in a pixytrack run: a stand-in for a motor driver class.
#ifndef PIXYTRACK_SIMMOTORS_H
#define PIXYTRACK_SIMMOTORS_H

class SimMotors
{
public:
  // Wheel speeds, rad/s (positive = forward), from now on. Ends this control tick: the
  // simulator advances to the next one.
  void setSpeeds(double left, double right);
  // The robot, from the simulator: control rate (Hz), wheel radius (m), half track (m).
  static double rate();
  static double wheelRadius();
  static double halfTrack();
};

#endif

//! Offscreen wgpu rendering: GPU context, floor, Pixy2 cameras, overview, readback.

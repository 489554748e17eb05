//! The exact unicycle arc: where a robot moving at a constant body velocity (v, w) is after
//! a time, in closed form. The kinematic plant integrates eq (10) with it and the pose
//! histories replay a hold with it.

use crate::geometry::{wrap_angle, Pose};

/// Exact unicycle step: the pose after moving at (v, w) for `dt` from `p`.
pub fn unicycle_arc(p: Pose, v: f64, w: f64, dt: f64) -> Pose {
    let th1 = p.theta + w * dt;
    let (x, y) = if (w * dt).abs() < 1e-9 {
        // Second-order series of the arc for a (nearly) straight step.
        let mid = p.theta + 0.5 * w * dt;
        (p.x + v * dt * mid.cos(), p.y + v * dt * mid.sin())
    } else {
        (
            p.x + v / w * (th1.sin() - p.theta.sin()),
            p.y - v / w * (th1.cos() - p.theta.cos()),
        )
    };
    Pose::new(x, y, wrap_angle(th1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_is_exact_for_a_full_circle() {
        // v = 1 m/s, w = 1 rad/s: a circle of radius 1; after 2 pi s the pose is back.
        let mut p = Pose::new(0.0, 0.0, 0.0);
        let n = 1000;
        let dt = std::f64::consts::TAU / n as f64;
        for _ in 0..n {
            p = unicycle_arc(p, 1.0, 1.0, dt);
        }
        assert!(p.x.abs() < 1e-9 && p.y.abs() < 1e-9 && p.theta.abs() < 1e-9);
        // One big step equals many small ones (closed form, no integration error).
        let q = unicycle_arc(Pose::new(0.0, 0.0, 0.0), 1.0, 1.0, 1.0);
        assert!((q.x - 1f64.sin()).abs() < 1e-12 && (q.y - (1.0 - 1f64.cos())).abs() < 1e-12);
    }
}

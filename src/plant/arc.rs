//! The exact unicycle arc: where a robot moving at a constant body velocity (v, w) is after
//! a time, in closed form. The kinematic plant integrates eq (10) with it and the pose
//! histories replay a hold with it.

use crate::geometry::{wrap_angle, Pose};

/// Exact unicycle step: the pose after moving at (v, w) (m/s, rad/s) for `dt` (s) from `p`.
pub fn unicycle_arc(p: Pose, v: f64, w: f64, dt: f64) -> Pose {
    unicycle_arc_from(p, None, v, w, dt).0
}

/// [`unicycle_arc`] for a caller that steps one pose after another: `trig` is the sine and
/// cosine of `p.theta` where the caller has them (from the step that reached `p`), and the
/// sine and cosine of the returned heading come back where this step computed them (an arc
/// whose end heading needed no wrapping). The same operations as [`unicycle_arc`] in the
/// same order, so the same pose to the bit, with one sine and cosine fewer a step.
pub fn unicycle_arc_from(
    p: Pose,
    trig: Option<(f64, f64)>,
    v: f64,
    w: f64,
    dt: f64,
) -> (Pose, Option<(f64, f64)>) {
    let th1 = p.theta + w * dt;
    if (w * dt).abs() < 1e-9 {
        // Second-order series of the arc for a (nearly) straight step.
        let mid = p.theta + 0.5 * w * dt;
        let (x, y) = (p.x + v * dt * mid.cos(), p.y + v * dt * mid.sin());
        return (Pose::new(x, y, wrap_angle(th1)), None);
    }
    let (s1, c1) = th1.sin_cos();
    let (s0, c0) = trig.unwrap_or_else(|| p.theta.sin_cos());
    let x = p.x + v / w * (s1 - s0);
    let y = p.y - v / w * (c1 - c0);
    let theta = wrap_angle(th1);
    let end_trig = (theta.to_bits() == th1.to_bits()).then_some((s1, c1));
    (Pose::new(x, y, theta), end_trig)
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

    #[test]
    fn handing_on_the_heading_trig_changes_no_bit() {
        // Steps across the +-pi wrap, straight steps and turns both ways.
        let (mut a, mut b) = (Pose::new(0.3, -0.2, 2.9), Pose::new(0.3, -0.2, 2.9));
        let mut trig = None;
        for k in 0..4000 {
            let w = match k % 7 {
                0 => 0.0,
                1 | 2 => -3.0,
                _ => 2.5,
            };
            a = unicycle_arc(a, 0.8, w, 0.017);
            (b, trig) = unicycle_arc_from(b, trig, 0.8, w, 0.017);
            assert_eq!(
                [a.x.to_bits(), a.y.to_bits(), a.theta.to_bits()],
                [b.x.to_bits(), b.y.to_bits(), b.theta.to_bits()],
                "{k}"
            );
            if let Some((s, c)) = trig {
                assert_eq!(
                    (s.to_bits(), c.to_bits()),
                    (b.theta.sin().to_bits(), b.theta.cos().to_bits())
                );
            }
        }
    }
}

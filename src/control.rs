//! The sliding-mode controller of eqs (14)-(19) and the wheel speeds of eq (11).
//!
//! A pure function of (errors, parameters): `smc` returns the sliding variables s, the
//! control u = (v, w) and, through `wheel_command`, the wheel speeds and whether they were
//! clamped.
//!
//! The loop talks to any controller through the [`Controller`] trait ([`controller`]): the
//! SMC ([`SmcController`], `kind = "smc"`), the one-Pixy2 PID baseline ([`pid`]), a user
//! program over the JSON-lines protocol ([`external`]) and existing Pixy2 robot code over the
//! Pixy2 packet protocol ([`pixy2`]).

pub mod controller;
pub mod external;
pub mod pid;
pub mod pixy2;
pub mod program;

pub use controller::{
    Command, ControlInput, ControlOutput, Controller, ControllerEnv, ControllerError,
    ControllerFailure, PixyCall, SmcController,
};

use nalgebra::{Matrix3x2, Vector3};
use serde::Serialize;

use crate::config::{ControllerKind, Scenario, Switching};

/// The controller a scenario selects. It sits here, above the controllers, so that the
/// interface (`controller.rs`) imports none of them.
pub fn create_controller(
    sc: &Scenario,
    env: &ControllerEnv,
) -> Result<Box<dyn Controller>, ControllerError> {
    Ok(match sc.controller.kind {
        ControllerKind::Smc => Box::new(SmcController::new(sc)),
        ControllerKind::Pid => Box::new(pid::PidController::new(sc)),
        ControllerKind::External => Box::new(external::ExternalController::spawn(sc, env)?),
        ControllerKind::Pixy2 => Box::new(pixy2::Pixy2Controller::spawn(sc, env)?),
    })
}

/// Parameters of the SMC.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SmcParams {
    /// K = diag(k1, k2, k3).
    pub k: [f64; 3],
    /// w_ref, rad/s.
    pub w_ref: f64,
    /// R, the circle radius in the model, m.
    pub radius: f64,
    /// Sign (eq 18) or saturation (eq 19).
    pub switching: Switching,
}

impl SmcParams {
    /// The SMC parameters of a scenario.
    pub fn of(sc: &Scenario) -> Self {
        Self {
            k: sc.controller.gains,
            w_ref: sc.controller.w_ref,
            radius: sc.track.radius,
            switching: sc.controller.switching,
        }
    }
}

/// The SMC's output for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SmcOutput {
    /// Sliding variables s of eq (14).
    pub s: [f64; 3],
    /// u_v = (v m/s, w rad/s) of eq (18).
    pub u: [f64; 2],
}

/// Eq (14): s = (e1 + e2, e1 - e2, -e1 + e2 + e3).
pub fn sliding_surface(e: [f64; 3]) -> [f64; 3] {
    [e[0] + e[1], e[0] - e[1], -e[0] + e[1] + e[2]]
}

/// Eq (15): g(e), the 3x2 input matrix of s' = f(e) + g(e) u_v.
pub fn g_matrix(e: [f64; 3], r: f64) -> Matrix3x2<f64> {
    let (e1, e2) = (e[0], e[1]);
    Matrix3x2::new(
        -1.0,
        e2 + r - e1,
        -1.0,
        e2 + r + e1,
        1.0,
        -(e2 + r + e1 + 1.0),
    )
}

/// Eq (15): f(e) = (0, 0, w_ref).
pub fn f_vector(w_ref: f64) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, w_ref)
}

/// Eq (19): sat(s) = s for |s| <= 1, sign(s) otherwise.
pub fn sat(s: f64) -> f64 {
    s.clamp(-1.0, 1.0)
}

/// The sign function of eq (18), with sign(0) = 0.
pub fn sign(s: f64) -> f64 {
    if s > 0.0 {
        1.0
    } else if s < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Moore-Penrose pseudo-inverse of g(e) (2x3). g(e) has rank 2 for every e (its columns
/// are never parallel: that would need e1 = 0 and -(a + 1) = -a), so it is the left inverse
/// (g^T g)^-1 g^T: the least-squares reading of the paper's g(e)^-1. It is computed in
/// closed form: with the columns c1, c2 of g, (g^T g)^-1 = [[c2.c2, -c1.c2], [-c1.c2,
/// c1.c1]] / |c1 x c2|^2 (the determinant by Lagrange's identity, which has no
/// cancellation). It agrees with an SVD to about 1e-15 relative
/// (`closed_form_pseudo_inverse_matches_the_svd`). A non-finite g (from a non-finite
/// estimate) goes to the SVD as before, and so would a g of lower rank, which no input makes.
pub fn g_pinv(g: &Matrix3x2<f64>) -> nalgebra::Matrix2x3<f64> {
    let (c1, c2) = (g.column(0).into_owned(), g.column(1).into_owned());
    let (o, p, q) = (c1.dot(&c1), c1.dot(&c2), c2.dot(&c2));
    let det = c1.cross(&c2).norm_squared();
    let full_rank = det.is_finite() && det > 1e-24 * o * q;
    if !full_rank {
        return pinv_by_svd(g);
    }
    let r0 = (c1 * q - c2 * p) / det;
    let r1 = (c2 * o - c1 * p) / det;
    nalgebra::Matrix2x3::from_rows(&[r0.transpose(), r1.transpose()])
}

/// The pseudo-inverse by SVD (singular values under 1e-12 taken as zero).
fn pinv_by_svd(g: &Matrix3x2<f64>) -> nalgebra::Matrix2x3<f64> {
    g.pseudo_inverse(1e-12)
        .unwrap_or_else(|_| nalgebra::Matrix2x3::zeros())
}

/// Eqs (14)-(19): u_v = -g(e)^+ (f(e) + K sw(s)), with sw = sign or sat.
///
/// With the pseudo-inverse, s' = (I - g g^+) f - g g^+ K sw(s): the component of f outside
/// the range of g is not cancelled, so V' = -k|s| of the paper holds only on range(g).
pub fn smc(e: [f64; 3], p: &SmcParams) -> SmcOutput {
    let s = sliding_surface(e);
    let sw = |x: f64| match p.switching {
        Switching::Sat => sat(x),
        Switching::Sign => sign(x),
    };
    let ks = Vector3::new(p.k[0] * sw(s[0]), p.k[1] * sw(s[1]), p.k[2] * sw(s[2]));
    let g = g_matrix(e, p.radius);
    let u = -(g_pinv(&g) * (f_vector(p.w_ref) + ks));
    SmcOutput { s, u: [u[0], u[1]] }
}

/// Wheel command of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WheelCommand {
    /// Right and left wheel speed targets after the limit, rad/s.
    pub wheels: [f64; 2],
    /// Whether eq (11)'s speeds exceeded the limit and were scaled down.
    pub clamped: bool,
}

/// Eq (11): (w_rw, w_lw) = [[1/r, b/r], [1/r, -b/r]] (v, w), rad/s.
pub fn wheel_speeds(v: f64, w: f64, r: f64, b: f64) -> [f64; 2] {
    [v / r + b * w / r, v / r - b * w / r]
}

/// Eq (11) then the wheel-speed limit: when either wheel exceeds `max` (rad/s), both are
/// scaled by the same factor so that the commanded curvature w/v is kept. A non-finite
/// command (NaN from a degenerate estimate) gives stopped wheels and counts as clamped.
pub fn wheel_command(v: f64, w: f64, r: f64, b: f64, max: f64) -> WheelCommand {
    limit_wheels(wheel_speeds(v, w, r, b), max)
}

/// The wheel-speed limit alone, on wheel speeds (right, left) in rad/s: both scaled by the
/// same factor when either exceeds `max`; a non-finite speed gives stopped wheels (clamped).
pub fn limit_wheels(ws: [f64; 2], max: f64) -> WheelCommand {
    if !(ws[0].is_finite() && ws[1].is_finite()) {
        return WheelCommand {
            wheels: [0.0, 0.0],
            clamped: true,
        };
    }
    let peak = ws[0].abs().max(ws[1].abs());
    if peak > max {
        let k = max / peak;
        WheelCommand {
            wheels: [ws[0] * k, ws[1] * k],
            clamped: true,
        }
    } else {
        WheelCommand {
            wheels: ws,
            clamped: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> SmcParams {
        SmcParams {
            k: [0.01, 0.5, 1.0],
            w_ref: 1.0,
            radius: 1.0,
            switching: Switching::Sat,
        }
    }

    #[test]
    fn eq_14_hand_worked() {
        assert_eq!(
            sliding_surface([0.1, 0.2, 0.3]),
            [0.30000000000000004, -0.1, 0.4]
        );
    }

    #[test]
    fn eq_15_g_matches_error_dynamics() {
        // s' = d/dt (T e) with T the eq (14) matrix and e' from eq (13) equals f + g u.
        let e = [0.12, -0.3, 0.05];
        let (r, w_ref, v, w) = (1.0, 1.0, 0.4, 0.7);
        let de = [-v + (e[1] + r) * w, -e[0] * w, w_ref - w];
        let ds = sliding_surface(de);
        let g = g_matrix(e, r);
        let got = f_vector(w_ref) + g * nalgebra::Vector2::new(v, w);
        for k in 0..3 {
            assert!(
                (got[k] - ds[k]).abs() < 1e-12,
                "{k}: {} vs {}",
                got[k],
                ds[k]
            );
        }
    }

    #[test]
    fn eq_16_17_lyapunov_decreases_on_range_of_g() {
        // V = s^T s / 2; with f in range(g) (here: w_ref = 0) eq (18) gives
        // V' = s^T g g^+ (-K sw(s)) = -s^T K sw(s) < 0.
        let e = [0.05, -0.1, 0.2];
        let p = SmcParams {
            w_ref: 0.0,
            ..params()
        };
        let out = smc(e, &p);
        let g = g_matrix(e, p.radius);
        let sdot = f_vector(0.0) + g * nalgebra::Vector2::new(out.u[0], out.u[1]);
        let s = Vector3::from(out.s);
        let vdot = s.dot(&sdot);
        assert!(vdot < 0.0, "V' = {vdot}");
    }

    #[test]
    fn eq_18_pseudo_inverse_is_left_inverse() {
        let g = g_matrix([0.3, -0.2, 0.1], 1.0);
        let pi = g_pinv(&g);
        let id = pi * g;
        assert!((id - nalgebra::Matrix2::identity()).norm() < 1e-12);
        // And equals (g^T g)^-1 g^T.
        let li = (g.transpose() * g).try_inverse().unwrap() * g.transpose();
        assert!((li - pi).norm() < 1e-12);
    }

    proptest::proptest! {
        /// The closed form agrees with the SVD's pseudo-inverse over errors far beyond any
        /// a run reaches.
        #[test]
        fn closed_form_pseudo_inverse_matches_the_svd(
            e1 in -3.0f64..3.0, e2 in -3.0f64..3.0, r in 0.05f64..20.0,
        ) {
            let g = g_matrix([e1, e2, 0.0], r);
            let (a, b) = (g_pinv(&g), pinv_by_svd(&g));
            let err = (a - b).norm() / b.norm();
            proptest::prop_assert!(err < 1e-13, "e1 {} e2 {} r {}: {}", e1, e2, r, err);
            let id = |m: nalgebra::Matrix2x3<f64>| (m * g - nalgebra::Matrix2::identity()).norm();
            proptest::prop_assert!(id(a) <= 1e-14 * g.norm() * b.norm() + 4.0 * id(b));
        }
    }

    #[test]
    fn non_finite_g_goes_to_the_svd() {
        let nan = g_matrix([f64::NAN, 0.0, 0.0], 1.0);
        assert_eq!(
            g_pinv(&nan).map(f64::to_bits),
            pinv_by_svd(&nan).map(f64::to_bits)
        );
    }

    #[test]
    fn eq_18_hand_worked_at_zero_error() {
        // e = 0: s = 0, sat(0) = 0, u = -g^+ f. g = [[-1, 1], [-1, 1], [1, -2]], f = (0, 0, 1).
        // g^T g = [[3, -4], [-4, 6]], det 2, inverse [[3, 2], [2, 1.5]];
        // g^T f = (1, -2): u = -((3 - 4), (2 - 3)) = (1, 1): v = 1 m/s, w = 1 rad/s,
        // exactly the motion along the unit circle at w_ref.
        let out = smc([0.0; 3], &params());
        assert!(
            (out.u[0] - 1.0).abs() < 1e-12 && (out.u[1] - 1.0).abs() < 1e-12,
            "{:?}",
            out.u
        );
    }

    #[test]
    fn eq_19_sat_and_sign() {
        assert_eq!(sat(0.5), 0.5);
        assert_eq!(sat(3.0), 1.0);
        assert_eq!(sat(-3.0), -1.0);
        assert_eq!(sign(0.2), 1.0);
        assert_eq!(sign(-0.2), -1.0);
        let p = SmcParams {
            switching: Switching::Sign,
            ..params()
        };
        // With sign the switching term is full gain even for tiny s.
        let a = smc([1e-6, 0.0, 0.0], &p);
        let b = smc([1e-6, 0.0, 0.0], &params());
        assert!((a.u[0] - b.u[0]).abs() > 1e-3);
    }

    #[test]
    fn eq_11_hand_worked_and_clamp() {
        let ws = wheel_speeds(1.0, 1.0, 0.047, 0.365);
        assert!((ws[0] - 1.365 / 0.047).abs() < 1e-9 && (ws[1] - 0.635 / 0.047).abs() < 1e-9);
        let c = wheel_command(1.0, 1.0, 0.047, 0.365, 40.0);
        assert!(!c.clamped && c.wheels == ws);
        let c = wheel_command(3.0, 1.0, 0.047, 0.365, 40.0);
        assert!(c.clamped);
        assert!((c.wheels[0].abs().max(c.wheels[1].abs()) - 40.0).abs() < 1e-9);
        // Curvature kept: the ratio of the wheels is unchanged.
        let raw = wheel_speeds(3.0, 1.0, 0.047, 0.365);
        assert!((c.wheels[0] / c.wheels[1] - raw[0] / raw[1]).abs() < 1e-12);
        let n = wheel_command(f64::NAN, 1.0, 0.047, 0.365, 40.0);
        assert!(n.clamped && n.wheels == [0.0, 0.0]);
    }
}

//! `[controller]`: which controller drives the wheels (`kind`), and its keys: the
//! sliding-mode controller of eqs (14)-(19) (`smc`, the default), the one-Pixy2 PID baseline
//! of the Pixy2 line-following demos (`pid`), a user program speaking the JSON-lines
//! protocol (`external`), or existing Pixy2 robot code speaking the Pixy2 packet protocol to
//! each simulated camera (`pixy2`).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Which controller drives the wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// The paper's estimator + SMC, eqs (14)-(19) (keys `gains`, `w_ref`, `switching`).
    Smc,
    /// PID on one Pixy2's main vector (keys `kp`, `ki`, `kd`, `speed`,
    /// `intersection_speed`, `sensor`).
    Pid,
    /// A user program in lockstep over stdin/stdout (keys `command`, `timeout_ms`).
    External,
    /// Existing Pixy2 robot code talking the Pixy2 packet protocol to each camera
    /// (keys `command`, `timeout_ms`, `pixy2_link`, `pixy2_cameras`).
    Pixy2,
}

/// How a `pixy2` program reaches each camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pixy2Link {
    /// A Unix-domain stream socket per camera (as the I2C or SPI link of the Arduino
    /// library: one endpoint per camera).
    Socket,
    /// A pseudo-terminal per camera, for code that opens a serial port (the UART link).
    Pty,
}

/// Switching function of the SMC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Switching {
    /// Eq (19): saturation with a unit boundary layer.
    Sat,
    /// Eq (18): the discontinuous sign function.
    Sign,
}

/// `[controller]`: the controller and its keys (each kind reads its own; the others are
/// ignored).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Controller {
    /// `smc` (default), `pid` or `external`.
    pub kind: ControllerKind,
    /// k1, k2, k3 of K = diag(k1, k2, k3).
    pub gains: [f64; 3],
    /// Reference angular velocity w_ref, rad/s (positive = counter-clockwise).
    pub w_ref: f64,
    /// `sat` (eq 19) or `sign` (eq 18).
    pub switching: Switching,
    /// Control update rate, Hz; commands are held (zero-order hold) between updates.
    pub rate: f64,
    /// PID: proportional gain, rad/s of turn rate per cell of main-vector head offset.
    pub kp: f64,
    /// PID: integral gain, rad/s per cell second.
    pub ki: f64,
    /// PID: derivative gain, rad/s per cell per second.
    pub kd: f64,
    /// PID: forward speed while the main vector points ahead, m/s.
    pub speed: f64,
    /// PID: forward speed while the main vector's intersection flag is set, m/s.
    pub intersection_speed: f64,
    /// PID: which Pixy2 the PID follows (1 ahead, 2 at the robot centre, 3 behind).
    pub sensor: u8,
    /// External and pixy2: the program and its arguments, run in the scenario file's folder.
    pub command: Vec<String>,
    /// External: how long to wait for each reply, ms; pixy2: how long one control tick may
    /// take (wall clock) before the program has synchronised, ms.
    pub timeout_ms: f64,
    /// External and pixy2: the most bytes of the program's output written to
    /// `controller.log`; the rest is discarded (the program is never blocked), counted, and
    /// the count said at the end of the log and in `summary.json`
    /// (`controller_log_dropped_bytes`). Bytes, 0 to 1 TiB; default 16 MiB.
    pub log_limit: u64,
    /// Pixy2: the transport of the camera endpoints, `socket` (default) or `pty`.
    pub pixy2_link: Pixy2Link,
    /// Pixy2: which sensor (1 ahead, 2 centre, 3 behind) each endpoint serves, endpoint 1
    /// first: 1 to 3 distinct sensors. The default `[2, 1, 3]` puts the centre camera,
    /// the one the PID baseline follows, on endpoint 1, where single-camera code looks.
    pub pixy2_cameras: Vec<u8>,
    /// Folder the external program runs in: the scenario file's folder (set when a file
    /// is loaded; the current folder otherwise). Not a key.
    #[serde(skip)]
    pub workdir: WorkDir,
}

/// Where a scenario was loaded from, for the external program's working folder. Not part
/// of the scenario's content: two scenarios that differ only in it are equal.
#[derive(Debug, Clone, Default)]
pub struct WorkDir(pub Option<PathBuf>);

impl PartialEq for WorkDir {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            gains: [0.01, 0.5, 1.0],
            w_ref: 1.0,
            switching: Switching::Sat,
            rate: 60.0,
            kind: ControllerKind::Smc,
            kp: PID_DEFAULT_GAINS[0],
            ki: PID_DEFAULT_GAINS[1],
            kd: PID_DEFAULT_GAINS[2],
            speed: 1.0,
            intersection_speed: 0.5,
            sensor: 2,
            command: Vec::new(),
            timeout_ms: 1000.0,
            log_limit: DEFAULT_LOG_LIMIT,
            pixy2_link: Pixy2Link::Socket,
            pixy2_cameras: vec![2, 1, 3],
            workdir: WorkDir(None),
        }
    }
}

/// Default `controller.log_limit`: 16 MiB.
pub const DEFAULT_LOG_LIMIT: u64 = 16 << 20;

/// Largest `controller.log_limit`: 1 TiB.
pub const MAX_LOG_LIMIT: u64 = 1 << 40;

/// Least `controller.timeout_ms`, ms: a wait is measured in whole milliseconds or more.
pub const MIN_TIMEOUT_MS: f64 = 1.0;

/// The PID baseline's default gains (kp, ki, kd), tuned once on the paper's robot and then
/// frozen (the procedure and its sweep are in the book, docs/src/controllers.md).
pub const PID_DEFAULT_GAINS: [f64; 3] = [0.2, 0.01, 0.002];

#[cfg(test)]
mod tests {
    use super::super::Scenario;

    /// The scenario's error text, if paper-fig5 with these `--set`s is refused.
    fn check(sets: &[&str]) -> Result<(), String> {
        let s: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::builtin("paper-fig5", &s)
            .map(|_| ())
            .map_err(|e| e.to_string())
    }

    #[test]
    fn pixy2_keys_are_checked() {
        let ok = [
            "controller.kind=pixy2",
            "sensors.model=geometric",
            "controller.command=[\"python3\", \"x.py\"]",
        ];
        assert_eq!(check(&ok), Ok(()));
        for (bad, key) in [
            ("controller.pixy2_cameras=[]", "controller.pixy2_cameras"),
            (
                "controller.pixy2_cameras=[1, 1]",
                "controller.pixy2_cameras",
            ),
            ("controller.pixy2_cameras=[4]", "controller.pixy2_cameras"),
            (
                "controller.pixy2_cameras=[1, 2, 3, 1]",
                "controller.pixy2_cameras",
            ),
            ("controller.command=[]", "controller.command"),
            ("sensors.model=truth", "controller.kind"),
            ("controller.pixy2_link=usb", "pixy2_link"),
        ] {
            let mut s = ok.to_vec();
            s.push(bad);
            let err = check(&s).unwrap_err();
            assert!(err.contains(key), "{bad}: {err}");
        }
        // Other kinds need no command; the mapping is still range-checked.
        assert_eq!(check(&["controller.pixy2_cameras=[3]"]), Ok(()));
        assert!(check(&["controller.pixy2_cameras=[0]"]).is_err());
        assert!(check(&["controller.pixy2_link=pty"]).is_ok());
    }
}

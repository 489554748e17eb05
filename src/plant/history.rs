//! Fixed-size histories of the chassis pose, for [`super::Plant::chassis_at`]: allocated once
//! when the plant is built, overwritten in place (no allocation per step).

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use super::arc::unicycle_arc;
use crate::geometry::Pose;

/// A ring of the last `capacity` entries pushed, oldest first, with their times increasing.
#[derive(Debug, Clone)]
pub(crate) struct Ring<T> {
    items: Vec<T>,
    /// Index of the oldest entry once the ring is full.
    head: usize,
    capacity: usize,
}

impl<T: Clone> Ring<T> {
    pub(crate) fn new(capacity: usize) -> Self {
        Self {
            items: Vec::with_capacity(capacity.max(1)),
            head: 0,
            capacity: capacity.max(1),
        }
    }

    pub(crate) fn push(&mut self, x: T) {
        if self.items.len() < self.capacity {
            self.items.push(x);
        } else {
            self.items[self.head] = x;
            self.head = (self.head + 1) % self.capacity;
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.items.len()
    }

    /// The `i`-th entry, oldest first.
    pub(crate) fn get(&self, i: usize) -> &T {
        &self.items[(self.head + i) % self.items.len()]
    }

    /// Index (oldest first) of the last entry whose key is at most `t`, or `None` when `t` is
    /// before every entry. Keys must increase from oldest to newest.
    pub(crate) fn last_at_or_before(&self, t: f64, key: impl Fn(&T) -> f64) -> Option<usize> {
        let (mut lo, mut hi) = (0usize, self.items.len());
        // Invariant: entries before lo have key <= t, entries from hi on have key > t.
        while lo < hi {
            let mid = (lo + hi) / 2;
            if key(self.get(mid)) <= t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo.checked_sub(1)
    }
}

/// Per-step chassis poses of a plant stepped by a solver, interpolated between steps: the
/// translation linearly, the rotation by slerp.
#[derive(Debug, Clone)]
pub(crate) struct StepPoses {
    ring: Ring<(f64, Isometry3<f64>)>,
}

impl StepPoses {
    pub(crate) fn new(capacity: usize) -> Self {
        Self {
            ring: Ring::new(capacity),
        }
    }

    /// Records the pose at time `t`, s (times must increase).
    pub(crate) fn push(&mut self, t: f64, pose: Isometry3<f64>) {
        self.ring.push((t, pose));
    }

    /// The pose at `t`, s, clamped to the oldest and newest recorded.
    pub(crate) fn at(&self, t: f64) -> Isometry3<f64> {
        let n = self.ring.len();
        if n == 0 {
            return Isometry3::identity();
        }
        let Some(i) = self.ring.last_at_or_before(t, |e| e.0) else {
            return self.ring.get(0).1;
        };
        if i + 1 >= n {
            return self.ring.get(n - 1).1;
        }
        let (t0, a) = self.ring.get(i);
        let (t1, b) = self.ring.get(i + 1);
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        if s <= 0.0 {
            return *a;
        }
        let p = a.translation.vector.lerp(&b.translation.vector, s);
        let q = a
            .rotation
            .try_slerp(&b.rotation, s, 1e-12)
            .unwrap_or(if s < 0.5 { a.rotation } else { b.rotation });
        Isometry3::from_parts(Translation3::from(p), q)
    }
}

/// One hold of the kinematic plant: the unicycle moved at (v, w) from `start` over
/// [t0, t1].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Hold {
    pub(crate) t0: f64,
    pub(crate) t1: f64,
    pub(crate) start: Pose,
    pub(crate) end: Pose,
    pub(crate) v: f64,
    pub(crate) w: f64,
}

/// The kinematic plant's recent holds, each reproduced exactly as the arc it integrated.
#[derive(Debug, Clone)]
pub(crate) struct Arcs {
    ring: Ring<Hold>,
    /// Pose before the first hold.
    initial: Pose,
}

impl Arcs {
    pub(crate) fn new(capacity: usize, initial: Pose) -> Self {
        Self {
            ring: Ring::new(capacity),
            initial,
        }
    }

    pub(crate) fn push(&mut self, h: Hold) {
        self.ring.push(h);
    }

    /// The flat pose at `t`, s: the arc of the hold containing t; clamped outside.
    pub(crate) fn at(&self, t: f64) -> Pose {
        let n = self.ring.len();
        if n == 0 {
            return self.initial;
        }
        match self.ring.last_at_or_before(t, |h| h.t0) {
            None => self.ring.get(0).start,
            Some(i) => {
                let h = self.ring.get(i);
                if t >= h.t1 {
                    h.end
                } else {
                    unicycle_arc(h.start, h.v, h.w, t - h.t0)
                }
            }
        }
    }
}

/// The flat pose as a 3D frame at floor level: (x, y, 0), heading about z.
pub(crate) fn flat(p: Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.x, p.y, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, p.theta),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn ring_keeps_the_newest_in_order() {
        let mut r = Ring::new(3);
        for i in 0..5 {
            r.push(i as f64);
        }
        assert_eq!(r.len(), 3);
        assert_eq!([*r.get(0), *r.get(1), *r.get(2)], [2.0, 3.0, 4.0]);
        assert_eq!(r.last_at_or_before(1.0, |x| *x), None);
        assert_eq!(r.last_at_or_before(3.5, |x| *x), Some(1));
        assert_eq!(r.last_at_or_before(9.0, |x| *x), Some(2));
    }

    #[test]
    fn step_poses_interpolate_and_clamp() {
        let mut h = StepPoses::new(4);
        let a = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.0),
        );
        let b = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.2, 0.0, 0.0),
        );
        h.push(1.0, a);
        h.push(2.0, b);
        let m = h.at(1.5);
        assert!((m.translation.vector - Vector3::new(0.5, 1.0, 0.25)).norm() < 1e-12);
        assert!((m.rotation.euler_angles().0 - 0.1).abs() < 1e-12);
        assert_eq!(h.at(0.0), a);
        assert_eq!(h.at(5.0), b);
    }
}

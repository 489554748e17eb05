//! `[[floor.obstacles]]`: solid things on the floor (boxes, posts, cables, ramps) that the
//! rapier plant's wheels, casters and chassis meet and the renderer draws.

use serde::{Deserialize, Serialize};

/// Shape of an obstacle.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::IntoStaticStr,
    strum::VariantArray,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum ObstacleShape {
    /// A box of `size` = [length along its x, width along its y] and `height`.
    Box,
    /// An upright cylinder of `size` = `[diameter]` and `height`.
    Cylinder,
    /// A cable lying on the floor: a capsule of `size` = `[length]` along its x and diameter
    /// `height`.
    Cable,
    /// A wedge of `size` = [length along x, width along y], rising along +x from the floor
    /// to `height` at its far end (a threshold or a dock ramp).
    Ramp,
}

impl ObstacleShape {
    /// The name used in files.
    pub fn as_str(self) -> &'static str {
        self.into()
    }
}

/// `[[floor.obstacles]]`: one solid obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Shape.
    pub shape: ObstacleShape,
    /// Centre of its footprint in {G}, m.
    pub center: [f64; 2],
    /// Footprint: see [`ObstacleShape`], m.
    pub size: Vec<f64>,
    /// Height above the floor, m (a cable's diameter).
    pub height: f64,
    /// Rotation about the vertical, degrees counter-clockwise from +x of {G}.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Colour, 8-bit RGB.
    #[serde(default = "obstacle_color")]
    pub color: [u8; 3],
    /// Fixed to the floor (true, the default) or free to be pushed (false, then `mass`).
    #[serde(default = "yes")]
    pub fixed: bool,
    /// Mass of a movable obstacle, kg (required with `fixed = false`).
    #[serde(default)]
    pub mass: Option<f64>,
    /// Friction coefficient of its surface (against wheels, casters and the floor).
    #[serde(default = "obstacle_mu")]
    pub mu: f64,
}

fn obstacle_color() -> [u8; 3] {
    [70, 70, 80]
}

fn yes() -> bool {
    true
}

fn obstacle_mu() -> f64 {
    0.6
}

impl Obstacle {
    /// A fixed box: the shape a `floor_object` fault with a height becomes.
    pub fn fixed_box(center: [f64; 2], size: [f64; 2], height: f64, color: [u8; 3]) -> Self {
        Self {
            shape: ObstacleShape::Box,
            center,
            size: size.to_vec(),
            height,
            yaw_deg: 0.0,
            color,
            fixed: true,
            mass: None,
            mu: obstacle_mu(),
        }
    }

    /// Footprint length along the obstacle's x, m (a cylinder's diameter).
    pub fn length(&self) -> f64 {
        self.size.first().copied().unwrap_or(0.0)
    }

    /// Footprint width along the obstacle's y, m (a cylinder's diameter, a cable's height).
    pub fn width(&self) -> f64 {
        match self.shape {
            ObstacleShape::Cylinder => self.length(),
            ObstacleShape::Cable => self.height,
            _ => self.size.get(1).copied().unwrap_or(0.0),
        }
    }
}

/// Largest obstacle dimension, m (a wall across a 1 km hall; beyond it f32 physics loses
/// the robot's millimetres).
pub const MAX_OBSTACLE_SIZE: f64 = 1000.0;

/// Most solid obstacles a scenario may hold: `[[floor.obstacles]]` and the `floor_object`
/// faults with a height together. Each is a collider of the rapier plant and a lit mesh the
/// overview draws every frame (up to 288 vertices, a cable's); 20,000 cables took 1.6 GB and
/// 45 s for a 0.2 s run with its video.
pub const MAX_OBSTACLES: usize = 1000;

/// Lightest movable obstacle, as a fraction of `chassis.mass`. The physics engine's contact
/// solver is iterative, and a large mass ratio between two bodies in contact is its known
/// weakness: the light body takes the heavy one's impulses and the plant diverges (a
/// `mass = 1e-20` obstacle did at 1 ms steps). 1/1000 of the default 20 kg chassis is 20 g.
pub const MIN_OBSTACLE_MASS_RATIO: f64 = 1.0e-3;

/// Range checks of `floor.rolling_resistance`, the zones' and `[[floor.obstacles]]`, and
/// their number with the `floor_object` faults that have a height ([`MAX_OBSTACLES`]).
pub(super) fn check(v: &mut super::Validator, sc: &super::Scenario) {
    let (f, chassis_mass) = (&sc.floor, sc.chassis.mass);
    let from_faults = sc
        .faults
        .iter()
        .filter(|x| matches!(x.kind, super::FaultKind::FloorObject { height, .. } if height > 0.0))
        .count();
    if f.obstacles.len() + from_faults > MAX_OBSTACLES {
        v.fail(
            "floor.obstacles",
            &format!(
                "at most {MAX_OBSTACLES} solid obstacles, [[floor.obstacles]] and floor_object \
                 faults with a height together (got {} and {from_faults}): each is a physics \
                 body and a mesh drawn every frame",
                f.obstacles.len()
            ),
        );
        return;
    }
    let rr = |v: &mut super::Validator, key: &str, x: f64| {
        if !(x.is_finite() && (0.0..=1.0).contains(&x)) {
            v.fail(
                key,
                &format!(
                    "must be a rolling-resistance coefficient within 0..1 (got {})",
                    super::num(x)
                ),
            );
        }
    };
    rr(v, "floor.rolling_resistance", f.rolling_resistance);
    for (i, z) in f.zones.iter().enumerate() {
        if let Some(c) = z.rolling_resistance {
            rr(v, &format!("floor.zones[{i}].rolling_resistance"), c);
        }
    }
    for (i, o) in f.obstacles.iter().enumerate() {
        let k = format!("floor.obstacles[{i}]");
        v.finite(&format!("{k}.center"), o.center[0]);
        v.finite(&format!("{k}.center"), o.center[1]);
        let want = match o.shape {
            ObstacleShape::Box | ObstacleShape::Ramp => 2,
            ObstacleShape::Cylinder | ObstacleShape::Cable => 1,
        };
        if o.size.len() != want {
            v.fail(
                &format!("{k}.size"),
                match o.shape {
                    ObstacleShape::Box => "a box needs [length, width] in metres",
                    ObstacleShape::Ramp => "a ramp needs [length, width] in metres",
                    ObstacleShape::Cylinder => "a cylinder needs [diameter] in metres",
                    ObstacleShape::Cable => "a cable needs [length] in metres",
                },
            );
        }
        for s in &o.size {
            v.positive(&format!("{k}.size"), *s);
            v.max_unit(&format!("{k}.size"), *s, MAX_OBSTACLE_SIZE, "m");
        }
        v.positive(&format!("{k}.height"), o.height);
        v.max_unit(&format!("{k}.height"), o.height, MAX_OBSTACLE_SIZE, "m");
        v.within(&format!("{k}.yaw_deg"), o.yaw_deg, 360.0, "degrees");
        v.non_negative(&format!("{k}.mu"), o.mu);
        v.max(&format!("{k}.mu"), o.mu, 10.0);
        match (o.fixed, o.mass) {
            (true, Some(_)) => v.fail(
                &format!("{k}.mass"),
                "is for a movable obstacle: set fixed = false, or drop mass",
            ),
            (false, None) => v.fail(
                &format!("{k}.mass"),
                "is required with fixed = false (the movable obstacle's mass in kg)",
            ),
            (false, Some(m)) => {
                v.positive(&format!("{k}.mass"), m);
                v.max_unit(&format!("{k}.mass"), m, 1.0e6, "kg");
                let min = MIN_OBSTACLE_MASS_RATIO * chassis_mass;
                if m.is_finite() && m > 0.0 && chassis_mass.is_finite() && m < min {
                    v.fail(
                        &format!("{k}.mass"),
                        &format!(
                            "must be at least {} kg, 1/{} of chassis.mass (got {} kg): the \
                             contact solver cannot push a body much lighter than the robot",
                            super::error::num(min),
                            super::error::num(1.0 / MIN_OBSTACLE_MASS_RATIO),
                            super::error::num(m)
                        ),
                    );
                }
            }
            (true, None) => {}
        }
    }
}

impl super::Scenario {
    /// Every solid obstacle: `[[floor.obstacles]]`, then each `floor_object` fault with a
    /// height (a fixed box for the whole run, whatever the fault's time window).
    pub fn solid_obstacles(&self) -> Vec<Obstacle> {
        let mut v = self.floor.obstacles.clone();
        for f in &self.faults {
            if let super::FaultKind::FloorObject {
                center,
                size,
                color,
                height,
            } = f.kind
            {
                if height > 0.0 {
                    v.push(Obstacle::fixed_box(center, size, height, color));
                }
            }
        }
        v
    }
}

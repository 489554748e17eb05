//! Range checks that serde cannot express: each key's allowed range and the consistency of
//! keys with each other. The first failure is reported, as [`InvalidKey`].
//!
//! These checks need nothing but the scenario itself. What a stage can build (the rapier
//! plant's chassis, textures the renderer can hold, the video encoder's frame sizes) is
//! checked by that stage, at `check` time too (see `crate::check`).

use std::path::Path;

use super::error::num;
use super::error::InvalidKey;
use super::{
    Chassis, Controller, Fault, FaultKind, Floor, Motors, PlantConfig, RenderConfig, Robot,
    Scenario, Sensors, Track, ZoneShape,
};

/// Longest simulated duration, s. Rows stream to the log, so memory does not limit it; the
/// camera extractor's millisecond timestamps are `u32` (they would stop at 4.29e6 s), and
/// 1e6 s (11.6 days) leaves a margin.
pub const MAX_DURATION: f64 = 1.0e6;

/// Largest start heading either way, degrees: one full turn (the plant works in f32, so a
/// heading of many turns would lose precision, and 1e308 degrees is not a heading).
pub const MAX_START_THETA_DEG: f64 = 360.0;

/// Largest track radius, m. Far beyond any floor that can be drawn; it keeps R^2 and R w_ref
/// finite in every stage.
pub const MAX_TRACK_RADIUS: f64 = 1.0e6;

/// Largest controller gain k_i and reference rate |w_ref|. Beyond this eq (18)'s command is
/// saturated by the wheel-speed limit for any error above a micrometre, and near 1e308 it
/// overflows (the wheels then stop and the robot never moves).
pub const MAX_GAIN: f64 = 1.0e6;

/// Largest glare radius, as a fraction of the image width (ten image widths: the whole image
/// is lit long before).
pub const MAX_GLARE_RADIUS: f64 = 10.0;

/// Longest scenario name, bytes (it names the default output folder, and most file systems
/// allow 255 bytes per path component).
pub const MAX_NAME_BYTES: usize = 255;

impl Scenario {
    /// Range checks that serde cannot express; the first failure, naming its key.
    pub fn validate(&self) -> Result<(), InvalidKey> {
        let mut v = Validator::default();
        if let Some(n) = &self.name {
            if let Err(e) = name(n) {
                v.fail(&e.key, &e.msg);
            }
        }
        v.positive("duration", self.duration);
        v.max("duration", self.duration, MAX_DURATION);
        robot(&mut v, &self.robot);
        track(&mut v, &self.track);
        controller(&mut v, &self.controller);
        check_pixy2(&mut v, self);
        if self.controller.kind == super::ControllerKind::Pid
            && self.sensors.model == super::SensorModel::Truth
        {
            v.fail(
                "controller.kind",
                "\"pid\" follows a Pixy2's main vector: it needs sensors.model = \"camera\" or \"geometric\", not \"truth\"",
            );
        }
        sensors(&mut v, &self.sensors, &self.track);
        plant(
            &mut v,
            &self.plant,
            self.duration,
            &self.controller,
            &self.sensors,
        );
        motors(&mut v, &self.motors);
        chassis(&mut v, &self.chassis, &self.robot);
        floor(&mut v, &self.floor);
        super::track::check_path_on_floor(&mut v, &self.track, &self.floor);
        on_floor(&mut v, self);
        lens_clearance(&mut v, self);
        super::plant::check_physics(&mut v, self);
        render(&mut v, &self.render);
        for (i, f) in self.faults.iter().enumerate() {
            fault(&mut v, i, f, &self.track);
        }
        if let Err((key, msg)) = super::floor::check_barcodes(&self.floor, &self.faults) {
            v.fail(&key, &msg);
        }
        v.result()
    }
}

/// A scenario name is a label (it names the default output folder `out/<name>`): not empty,
/// no path separators, not `.` or `..`, no control characters, at most [`MAX_NAME_BYTES`].
pub fn name(n: &str) -> Result<(), InvalidKey> {
    let bad = |why: &str| {
        Err(InvalidKey::new(
            "name",
            format!(
                "{why}: a name is a label for the outputs (out/<name>), without `/`, `\\`, \
                 control characters, `.` or `..`, 1..{MAX_NAME_BYTES} bytes"
            ),
        ))
    };
    if n.trim().is_empty() {
        return bad("is empty");
    }
    if n.contains(['/', '\\']) {
        return bad("contains a path separator");
    }
    if n == "." || n == ".." {
        return bad(&format!("`{n}` is a folder, not a name"));
    }
    if n.chars().any(char::is_control) {
        return bad("contains a control character");
    }
    if n.len() > MAX_NAME_BYTES {
        return bad(&format!("is {} bytes long", n.len()));
    }
    Ok(())
}

/// `floor.image`, once resolved against the scenario's folder: an existing file the image
/// reader recognises (PNG, JPEG or GIF), small enough to decode. Reads only the header.
pub fn floor_image(f: &Floor) -> Result<(), InvalidKey> {
    let Some(path) = &f.image else {
        return Ok(());
    };
    let bad = |why: String| {
        Err(InvalidKey::new(
            "floor.image",
            format!("{why}; expected a PNG, JPEG or GIF file (relative to the scenario file)"),
        ))
    };
    let shown = path.display();
    if path.as_os_str().is_empty() {
        return bad("is empty".into());
    }
    match std::fs::metadata(path) {
        Err(e) => return bad(format!("cannot read `{shown}`: {}", io_reason(&e))),
        Ok(m) if m.is_dir() => return bad(format!("`{shown}` is a folder")),
        Ok(m) if !m.is_file() => return bad(format!("`{shown}` is not a regular file")),
        Ok(_) => {}
    }
    let (w, h) = match image_dimensions(path) {
        Ok(d) => d,
        Err(e) => return bad(format!("`{shown}` is not a readable image ({e})")),
    };
    let bytes = u64::from(w) * u64::from(h) * 4;
    let limit = image::Limits::default().max_alloc.unwrap_or(u64::MAX);
    if bytes > limit {
        return bad(format!(
            "`{shown}` is {w} x {h} pixels, {} MiB decoded; at most {} MiB",
            bytes >> 20,
            limit >> 20
        ));
    }
    Ok(())
}

/// The size of the image at `path`, from its header.
fn image_dimensions(path: &Path) -> Result<(u32, u32), image::ImageError> {
    image::ImageReader::open(path)?
        .with_guessed_format()?
        .into_dimensions()
}

/// An I/O error's reason without the "(os error N)" suffix.
fn io_reason(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error") {
        Some(i) => s[..i].to_string(),
        None => s,
    }
}

fn robot(v: &mut Validator, r: &Robot) {
    v.positive("robot.wheel_radius", r.wheel_radius);
    v.positive("robot.half_track", r.half_track);
    v.finite("robot.start.x", r.start.x);
    v.finite("robot.start.y", r.start.y);
    v.within(
        "robot.start.theta_deg",
        r.start.theta_deg,
        MAX_START_THETA_DEG,
        "degrees",
    );
    v.positive("robot.max_wheel_speed", r.max_wheel_speed);
}

fn track(v: &mut Validator, t: &Track) {
    v.finite("track.center", t.center[0]);
    v.finite("track.center", t.center[1]);
    v.positive("track.radius", t.radius);
    v.max_unit("track.radius", t.radius, MAX_TRACK_RADIUS, "m");
    v.positive("track.line_width", t.line_width);
    if t.line_width.is_finite() && t.radius.is_finite() && t.line_width >= t.radius {
        v.fail("track.line_width", "must be smaller than track.radius");
    }
    super::track::check_path(v, t);
}

fn controller(v: &mut Validator, c: &Controller) {
    for k in c.gains {
        v.non_negative("controller.gains", k);
        v.max("controller.gains", k, MAX_GAIN);
    }
    v.within("controller.w_ref", c.w_ref, MAX_GAIN, "rad/s");
    v.positive("controller.rate", c.rate);
    for (k, x) in [("kp", c.kp), ("ki", c.ki), ("kd", c.kd)] {
        v.within(&format!("controller.{k}"), x, MAX_GAIN, "");
    }
    for (k, x) in [
        ("speed", c.speed),
        ("intersection_speed", c.intersection_speed),
    ] {
        v.within(&format!("controller.{k}"), x, MAX_GAIN, "m/s");
    }
    if !(1..=3).contains(&c.sensor) {
        v.fail(
            "controller.sensor",
            "must be 1, 2 or 3 (the Pixy2 the PID follows)",
        );
    }
    v.positive("controller.timeout_ms", c.timeout_ms);
    v.max("controller.timeout_ms", c.timeout_ms, 3.6e6);
    let min_ms = super::controller::MIN_TIMEOUT_MS;
    if c.timeout_ms.is_finite() && c.timeout_ms > 0.0 && c.timeout_ms < min_ms {
        v.fail(
            "controller.timeout_ms",
            &format!(
                "must be at least {} ms, the resolution of the waits (got {} ms)",
                num(min_ms),
                num(c.timeout_ms)
            ),
        );
    }
    let max_log = super::controller::MAX_LOG_LIMIT;
    if c.log_limit > max_log {
        v.fail(
            "controller.log_limit",
            &format!(
                "must be at most {max_log} bytes (1 TiB; 0 keeps no output; got {})",
                c.log_limit
            ),
        );
    }
    if c.kind == super::ControllerKind::External {
        match c.command.first() {
            None => v.fail(
                "controller.command",
                "kind = \"external\" needs the program to run, e.g. [\"python3\", \"my_controller.py\"]",
            ),
            Some(p) if p.trim().is_empty() => {
                v.fail("controller.command", "the program name is empty")
            }
            _ => {}
        }
    }
}

/// The range checks of the `pixy2` keys, and what `kind = "pixy2"` needs of the rest of the
/// scenario (a program to run; Pixy2 features to serve).
fn check_pixy2(v: &mut Validator, sc: &Scenario) {
    let c = &sc.controller;
    let cams = &c.pixy2_cameras;
    let distinct = cams.iter().enumerate().all(|(i, s)| !cams[..i].contains(s));
    if cams.is_empty() || cams.len() > 3 || !distinct || cams.iter().any(|s| !(1..=3).contains(s)) {
        v.fail(
            "controller.pixy2_cameras",
            "must list 1 to 3 distinct sensors (1, 2 or 3), endpoint 1 first, e.g. [2, 1, 3]",
        );
    }
    if c.kind != super::ControllerKind::Pixy2 {
        return;
    }
    match c.command.first() {
        None => v.fail(
            "controller.command",
            "kind = \"pixy2\" needs the program to run, e.g. [\"python3\", \"line_follow.py\"]",
        ),
        Some(p) if p.trim().is_empty() => v.fail("controller.command", "the program name is empty"),
        _ => {}
    }
    if sc.sensors.model == super::SensorModel::Truth {
        v.fail(
            "controller.kind",
            "\"pixy2\" serves the Pixy2s' line features: it needs sensors.model = \"camera\" or \"geometric\", not \"truth\"",
        );
    }
}

fn sensors(v: &mut Validator, s: &Sensors, t: &Track) {
    v.positive("sensors.spacing", s.spacing);
    if s.spacing.is_finite() && t.radius.is_finite() && s.spacing >= t.radius {
        v.fail(
            "sensors.spacing",
            "must be smaller than track.radius (Assumption 3 puts the lenses on an arc of radius R)",
        );
    }
    v.positive("sensors.height", s.height);
    for f in s.fov_deg {
        v.positive("sensors.fov_deg", f);
        if f.is_finite() && f >= 170.0 {
            v.fail("sensors.fov_deg", "each angle must be below 170 degrees");
        }
    }
    for n in s.resolution {
        if n == 0 || n > 8192 {
            v.fail("sensors.resolution", "each size must be 1..8192 pixels");
        }
    }
    v.positive("sensors.rate", s.rate);
    if let Some(l) = s.latency_frames {
        if l > 60 {
            v.fail("sensors.latency_frames", "must be 0..60 frames");
        }
    }
    super::camera::validate(v, &s.camera, s.fov_deg);
    pixy(v, &s.pixy);
}

/// Largest Pixy2 edge distance d, samples (the firmware's edge detector compares pixels at
/// most this far apart).
pub const MAX_EDGE_DISTANCE: u32 = 32;

/// `[sensors.pixy]`: an edge distance the detector can use, and a width window some width
/// can pass (both bounds are exclusive: a kept edge pair is wider than `min_line_width` and
/// narrower than `max_line_width`).
fn pixy(v: &mut Validator, p: &crate::vision::PixyParams) {
    if !(1..=MAX_EDGE_DISTANCE).contains(&p.edge_distance) {
        v.fail(
            "sensors.pixy.edge_distance",
            &format!(
                "must be 1..{MAX_EDGE_DISTANCE} samples (got {})",
                p.edge_distance
            ),
        );
    }
    if u64::from(p.max_line_width) <= u64::from(p.min_line_width) + 1 {
        v.fail(
            "sensors.pixy.max_line_width",
            &format!(
                "must be at least sensors.pixy.min_line_width + 2 (both are exclusive, so \
                 no width lies between {} and {})",
                p.min_line_width, p.max_line_width
            ),
        );
    }
}

fn plant(v: &mut Validator, p: &PlantConfig, duration: f64, c: &Controller, s: &Sensors) {
    v.positive("plant.dt", p.dt);
    if p.dt.is_finite() && p.dt > 0.0 {
        if c.rate.is_finite() && p.dt > 1.0 / c.rate + 1e-12 {
            v.fail(
                "plant.dt",
                "must not exceed the control period 1/controller.rate",
            );
        }
        if s.rate.is_finite() && p.dt > 1.0 / s.rate + 1e-12 {
            v.fail(
                "plant.dt",
                "must not exceed the frame period 1/sensors.rate",
            );
        }
        if duration.is_finite() && duration / p.dt > 1.0e9 {
            v.fail("plant.dt", "too small for this duration (over 1e9 steps)");
        }
    }
}

fn motors(v: &mut Validator, m: &Motors) {
    v.positive("motors.stall_torque", m.stall_torque);
    v.non_negative("motors.time_constant", m.time_constant);
    v.positive("motors.gain", m.gain);
    if m.encoder_cpr == 0 {
        v.fail(
            "motors.encoder_cpr",
            "must be at least 1 count per revolution",
        );
    }
}

/// The chassis' own ranges and geometry; what the rapier plant needs beyond these (spring
/// travel, weight, f32 ranges) is its own check.
fn chassis(v: &mut Validator, ch: &Chassis, r: &Robot) {
    v.positive("chassis.mass", ch.mass);
    for x in ch.size {
        v.positive("chassis.size", x);
    }
    v.positive("chassis.com_height", ch.com_height);
    v.positive("chassis.wheel_mass", ch.wheel_mass);
    v.positive("chassis.wheel_width", ch.wheel_width);
    v.positive("chassis.caster_radius", ch.caster_radius);
    if !(1..=2).contains(&ch.casters) {
        v.fail("chassis.casters", "must be 1 or 2");
    }
    v.finite("chassis.com_x", ch.com_x);
    v.non_negative("chassis.caster_preload", ch.caster_preload);
    v.positive("chassis.caster_stiffness", ch.caster_stiffness);
    v.non_negative("chassis.caster_damping", ch.caster_damping);
    if ch.wheel_width.is_finite()
        && r.wheel_radius.is_finite()
        && ch.wheel_width >= 2.0 * r.wheel_radius
    {
        v.fail(
            "chassis.wheel_width",
            "must be smaller than 2 * robot.wheel_radius (the tyre profile is a half circle \
             as wide as the wheel)",
        );
    }
    if ch.caster_radius.is_finite()
        && ch.size[0].is_finite()
        && ch.caster_radius >= 0.5 * ch.size[0]
    {
        v.fail(
            "chassis.caster_radius",
            "must be smaller than half the chassis length chassis.size[0] (casters sit \
             under the chassis ends)",
        );
    }
    if ch.com_x.is_finite() && ch.size[0].is_finite() && ch.com_x.abs() >= 0.5 * ch.size[0] {
        v.fail(
            "chassis.com_x",
            "must lie within the chassis: |com_x| < chassis.size[0] / 2",
        );
    }
    if ch.casters == 1 && ch.com_x.is_finite() && ch.com_x >= 0.0 {
        v.fail(
            "chassis.com_x",
            "with a single (rear) caster the centre of mass must be behind the axle \
             (com_x < 0), or the robot tips forward",
        );
    }
}

fn floor(v: &mut Validator, f: &Floor) {
    for x in f.size {
        v.positive("floor.size", x);
    }
    v.non_negative("floor.mu", f.mu);
    for (i, z) in f.zones.iter().enumerate() {
        let k = format!("floor.zones[{i}]");
        v.finite(&format!("{k}.center"), z.center[0]);
        v.finite(&format!("{k}.center"), z.center[1]);
        let want = match z.shape {
            ZoneShape::Rect => 2..=2,
            ZoneShape::Disc => 1..=2,
        };
        if !want.contains(&z.size.len()) {
            v.fail(
                &format!("{k}.size"),
                match z.shape {
                    ZoneShape::Rect => "a rect needs [x, y] extents in metres",
                    ZoneShape::Disc => "a disc needs [diameter] in metres",
                },
            );
        }
        for s in &z.size {
            v.positive(&format!("{k}.size"), *s);
        }
        v.non_negative(&format!("{k}.mu"), z.mu);
    }
    if let Some(sc) = f.scale {
        v.positive("floor.scale", sc);
    }
    if f.image.is_some() && f.scale.is_none() {
        v.fail(
            "floor.scale",
            "required with floor.image: metres per pixel of the image",
        );
    }
    if f.image.as_ref().is_some_and(|p| p.as_os_str().is_empty()) {
        v.fail(
            "floor.image",
            "is empty; expected a PNG, JPEG or GIF file (relative to the scenario file)",
        );
    }
}

/// The robot's start and a circle track lie on the floor `[0, floor.size[0]] x [0,
/// floor.size[1]]` m (a path track is checked piece by piece in `track.rs`). A floor image
/// sets its own size, checked when it is read, so these checks then wait for the run's own.
fn on_floor(v: &mut Validator, sc: &Scenario) {
    let f = &sc.floor;
    if f.image.is_some() || !f.size.iter().all(|x| x.is_finite() && *x > 0.0) {
        return;
    }
    let [sx, sy] = f.size;
    let (x, y) = (sc.robot.start.x, sc.robot.start.y);
    if x.is_finite() && y.is_finite() && (!(0.0..=sx).contains(&x) || !(0.0..=sy).contains(&y)) {
        v.fail(
            "robot.start",
            &format!(
                "({}, {}) m is off the floor: it must lie within floor.size = [{}, {}] m \
                 (x in 0..{}, y in 0..{})",
                num(x),
                num(y),
                num(sx),
                num(sy),
                num(sx),
                num(sy)
            ),
        );
    }
    let t = &sc.track;
    if t.shape == super::TrackShape::Circle {
        let reach = t.radius + 0.5 * t.line_width;
        let [cx, cy] = t.center;
        if [cx, cy, reach].iter().all(|x| x.is_finite())
            && (cx - reach < 0.0 || cy - reach < 0.0 || cx + reach > sx || cy + reach > sy)
        {
            v.fail(
                "track.radius",
                &format!(
                    "the circle (centre ({}, {}) m, radius {} m, line {} m wide) reaches \
                     ({}, {})..({}, {}) m, outside floor.size = [{}, {}] m; enlarge \
                     floor.size or move track.center",
                    num(cx),
                    num(cy),
                    num(t.radius),
                    num(t.line_width),
                    num(cx - reach),
                    num(cy - reach),
                    num(cx + reach),
                    num(cy + reach),
                    num(sx),
                    num(sy)
                ),
            );
        }
    }
}

/// Largest chassis tilt the lens clearance check considers, degrees (a chassis box whose
/// corners never reach the floor is checked at this tilt).
pub const MAX_CLEARANCE_TILT_DEG: f64 = 80.0;

/// The chassis tilt (pitch, roll or both, about the axle midpoint at `axle` m above the
/// floor, as the plant's 3D robot frame turns) at which the lowest corner of the chassis box
/// first reaches the floor, radians; at most [`MAX_CLEARANCE_TILT_DEG`].
pub fn box_touch_tilt(ch: &Chassis, axle: f64) -> f64 {
    let [l, w, hz] = ch.size;
    let drop = ch.com_height - 0.5 * hz - axle;
    let reach = (ch.com_x.abs() + 0.5 * l).hypot(0.5 * w);
    let max = MAX_CLEARANCE_TILT_DEG.to_radians();
    // A corner at `reach` out and `drop` above the axle is at
    // axle + drop cos a - reach sin a above the floor after a tilt `a` towards it.
    let r = drop.hypot(reach);
    if r.is_nan() || r <= axle {
        return max;
    }
    ((-axle / r).acos() - reach.atan2(drop)).clamp(0.0, max)
}

/// Lowest `sensors.height` (m) that keeps every lens above the floor while the chassis tilts
/// up to [`box_touch_tilt`] in any direction about its axle: `r + (rho sin a - r) / cos a`
/// for the axle height r (the wheel radius) and the lens farthest from the axle midpoint,
/// rho m out. Beyond that tilt the chassis box itself is on the floor.
pub fn min_lens_height(sc: &Scenario) -> f64 {
    let s = &sc.sensors;
    let rig = crate::geometry::SensorRig::on_track_arc(
        s.spacing,
        sc.track.radius,
        s.height,
        s.fov_deg,
        s.resolution,
    );
    let rho = rig
        .lens
        .iter()
        .map(|l| l[0].hypot(l[1]))
        .fold(0.0, f64::max);
    let r = sc.robot.wheel_radius;
    let a = box_touch_tilt(&sc.chassis, r);
    r + (rho * a.sin() - r) / a.cos()
}

/// With the 3D plant the chassis pitches and rolls, carrying the cameras with it; a camera
/// run fails when a lens reaches the floor, so `check` refuses a `sensors.height` below
/// [`min_lens_height`].
fn lens_clearance(v: &mut Validator, sc: &Scenario) {
    if sc.plant.model != super::PlantModel::Rapier || sc.sensors.model != super::SensorModel::Camera
    {
        return;
    }
    let inputs = [
        sc.sensors.height,
        sc.sensors.spacing,
        sc.track.radius,
        sc.robot.wheel_radius,
        sc.chassis.com_height,
        sc.chassis.com_x,
    ];
    if !(inputs.iter().chain(&sc.chassis.size).all(|x| x.is_finite())) {
        return;
    }
    let min = min_lens_height(sc);
    if min.is_finite() && sc.sensors.height <= min {
        let tilt = box_touch_tilt(&sc.chassis, sc.robot.wheel_radius).to_degrees();
        v.fail(
            "sensors.height",
            &format!(
                "must be above {min:.4} m (got {}): a lens must stay above the floor while \
                 the chassis tilts up to {tilt:.1} degrees about its axle, where the chassis \
                 box itself reaches the floor",
                num(sc.sensors.height)
            ),
        );
    }
}

fn render(v: &mut Validator, rc: &RenderConfig) {
    for n in rc.overview_resolution {
        if !(16..=8192).contains(&n) {
            v.fail(
                "render.overview_resolution",
                "each size must be 16..8192 pixels",
            );
        }
    }
    if !(rc.video_fps.is_finite()
        && rc.video_fps.fract() == 0.0
        && (1.0..=100.0).contains(&rc.video_fps))
    {
        v.fail(
            "render.video_fps",
            &format!(
                "must be a whole number of frames per second, 1..100 (got {})",
                num(rc.video_fps)
            ),
        );
    }
}

fn fault(v: &mut Validator, i: usize, f: &Fault, track: &Track) {
    let k = format!("faults[{i}]");
    v.non_negative(&format!("{k}.from"), f.from);
    if let Some(to) = f.to {
        v.finite(&format!("{k}.to"), to);
        if to.is_finite() && to <= f.from {
            v.fail(&format!("{k}.to"), "must be later than `from`");
        }
    }
    let frac = |v: &mut Validator, key: &str, x: f64| {
        if !(x.is_finite() && (0.0..=1.0).contains(&x)) {
            v.fail(
                &format!("{k}.{key}"),
                &format!("must be within 0..1 (got {})", num(x)),
            );
        }
    };
    match &f.kind {
        FaultKind::CameraDead { .. } => {}
        FaultKind::LensOcclusion {
            coverage, position, ..
        } => {
            frac(v, "coverage", *coverage);
            frac(v, "position", position[0]);
            frac(v, "position", position[1]);
        }
        FaultKind::LineGap {
            at_deg,
            at_s,
            at,
            length,
        } => {
            super::faults::check_line_place(v, &k, track, *at_deg, *at_s, *at);
            v.positive(&format!("{k}.length"), *length);
        }
        FaultKind::LineFade {
            at_deg,
            at_s,
            at,
            length,
            contrast,
        } => {
            super::faults::check_line_place(v, &k, track, *at_deg, *at_s, *at);
            v.positive(&format!("{k}.length"), *length);
            frac(v, "contrast", *contrast);
        }
        FaultKind::FloorObject {
            center,
            size,
            height,
            ..
        } => {
            v.non_negative(&format!("{k}.height"), *height);
            v.max(&format!("{k}.height"), *height, 10.0);
            v.finite(&format!("{k}.center"), center[0]);
            v.finite(&format!("{k}.center"), center[1]);
            v.positive(&format!("{k}.size"), size[0]);
            v.positive(&format!("{k}.size"), size[1]);
        }
        FaultKind::CameraNoise {
            sigma, gain, blur, ..
        } => {
            v.non_negative(&format!("{k}.sigma"), *sigma);
            v.non_negative(&format!("{k}.gain"), *gain);
            v.non_negative(&format!("{k}.blur"), *blur);
            v.max(&format!("{k}.blur"), *blur, 100.0);
        }
        FaultKind::Glare {
            position,
            radius,
            strength,
            ..
        } => {
            frac(v, "position", position[0]);
            frac(v, "position", position[1]);
            v.positive(&format!("{k}.radius"), *radius);
            v.max_unit(
                &format!("{k}.radius"),
                *radius,
                MAX_GLARE_RADIUS,
                "image widths",
            );
            frac(v, "strength", *strength);
        }
        FaultKind::BarcodeSmudge { coverage, .. } => frac(v, "coverage", *coverage),
        FaultKind::LightLevel { level } => {
            v.non_negative(&format!("{k}.level"), *level);
            v.max(&format!("{k}.level"), *level, 10.0);
        }
    }
}

/// Collects the first range failure.
#[derive(Default)]
pub(crate) struct Validator {
    first: Option<InvalidKey>,
}

impl Validator {
    /// Records a failure of `key` unless an earlier one was recorded.
    pub(crate) fn fail(&mut self, key: &str, msg: &str) {
        if self.first.is_none() {
            self.first = Some(InvalidKey::new(key, msg));
        }
    }
    /// `x` must be finite.
    pub(crate) fn finite(&mut self, key: &str, x: f64) {
        if !x.is_finite() {
            self.fail(key, &format!("must be a finite number (got {})", num(x)));
        }
    }
    /// `x` must be finite and > 0.
    pub(crate) fn positive(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x > 0.0) {
            self.fail(
                key,
                &format!("must be a finite number > 0 (got {})", num(x)),
            );
        }
    }
    /// `x` must be finite and >= 0.
    pub(crate) fn non_negative(&mut self, key: &str, x: f64) {
        if !(x.is_finite() && x >= 0.0) {
            self.fail(
                key,
                &format!("must be a finite number >= 0 (got {})", num(x)),
            );
        }
    }
    /// A finite `x` must be at most `m`.
    pub(crate) fn max(&mut self, key: &str, x: f64, m: f64) {
        if x.is_finite() && x > m {
            self.fail(key, &format!("must be at most {} (got {})", num(m), num(x)));
        }
    }
    /// A finite `x` must be at most `m` (in `unit`).
    pub(crate) fn max_unit(&mut self, key: &str, x: f64, m: f64, unit: &str) {
        if x.is_finite() && x > m {
            self.fail(
                key,
                &format!("must be at most {} {unit} (got {})", num(m), num(x)),
            );
        }
    }
    /// `x` must be finite and within -m..=m (in `unit`).
    pub(crate) fn within(&mut self, key: &str, x: f64, m: f64, unit: &str) {
        if !(x.is_finite() && x.abs() <= m) {
            self.fail(
                key,
                &format!(
                    "must be a finite number within -{0}..{0} {unit} (got {1})",
                    num(m),
                    num(x)
                ),
            );
        }
    }
    /// The first failure, if any.
    pub(crate) fn result(self) -> Result<(), InvalidKey> {
        match self.first {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

//! Line paths of any shape: SVG path data in metres in {G}, parsed into straight pieces and
//! exact circular arcs, and a *route* through them along which the true tracking errors are
//! measured.
//!
//! - Lines (`M L H V Z`, absolute and relative) and circular arcs (`A` with rx = ry) are kept
//!   exact, so the nearest point on them is found in closed form.
//! - Cubic and quadratic curves (`C S Q T`) and elliptical arcs (rx != ry) are flattened into
//!   chords within [`FLATTEN_TOLERANCE`] (0.1 mm, a tenth of a floor texel); each chord keeps the
//!   curvature of the curve at its middle, so the local curvature stays that of the curve.
//! - Coordinates are in {G} (x east, y north), so an arc's sweep flag 1 turns counter-clockwise
//!   (the positive angle direction); SVG's y-down picture is mirrored.
//!
//! Signs: the cross-track distance is positive when the point lies to the left of the route's
//! direction of travel; curvature is positive where the route turns left (counter-clockwise);
//! the heading error is the route's direction at the nearest point minus the robot heading,
//! wrapped to (-pi, pi].

use serde::Serialize;

use super::wrap_angle;

/// Largest distance between a flattened curve and its chords, m.
pub const FLATTEN_TOLERANCE: f64 = 1e-4;

/// Largest gap between the end of one route subpath and the start of the next (or, for a
/// closed route, between its end and its start), m.
pub const JOIN_TOLERANCE: f64 = 1e-3;

/// Largest coordinate of a path point or curve control point, either axis, m (10 km: far
/// beyond any floor, and small enough that a curve flattens to within
/// [`FLATTEN_TOLERANCE`]; a control point at 1e300 m flattened to the chord).
pub const MAX_COORD: f64 = 1.0e4;

/// Largest arc radius, m. An arc flatter than this is a straight line within
/// [`FLATTEN_TOLERANCE`] over any floor; radii near 1e300 m made the arc draw nothing.
pub const MAX_ARC_RADIUS: f64 = 1.0e6;

/// Most pieces a path may make (lines, exact arcs and the chords of its flattened curves),
/// and a route may hold (its subpaths' pieces, a subpath counted once per time the route
/// takes it). The painter, the route's searches and the memory of a run grow with the
/// pieces; 500,000 hold a 250 m line of curves flattened to 0.5 mm chords.
pub const MAX_PIECES: usize = 500_000;

/// The path commands [`PathShape::parse`] accepts, for error messages.
pub const ALLOWED_COMMANDS: &str = "SVG path commands M L H V C S Q T A Z (upper case absolute, \
lower case relative) with numbers in metres in {G}, starting with M";

/// One piece of a path: a straight chord or an exact circular arc.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Piece {
    /// The straight piece from `a` to `b` (m in {G}). `curvature` (1/m, positive turning left)
    /// is 0 for a drawn line and the curve's own at the chord's middle for a flattened curve.
    Line {
        /// Start, m.
        a: [f64; 2],
        /// End, m.
        b: [f64; 2],
        /// Local curvature, 1/m.
        curvature: f64,
    },
    /// The arc of the circle of `center` (m) and `radius` (m) from angle `start` (rad,
    /// counter-clockwise from +x) over `sweep` (rad, positive counter-clockwise).
    Arc {
        /// Centre, m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
        /// Start angle, rad.
        start: f64,
        /// Signed sweep, rad.
        sweep: f64,
    },
}

/// A piece's point (m), direction of travel (rad) and curvature (1/m) at one of its ends, as
/// [`Piece::at`] gives them.
type PieceEnd = ([f64; 2], f64, f64);

/// The point of a piece nearest a query point.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PieceNearest {
    /// Distance along the piece, m.
    u: f64,
    /// The nearest point, m.
    point: [f64; 2],
    /// Direction of travel there, rad.
    heading: f64,
    /// Curvature there, 1/m.
    curvature: f64,
    /// Distance from the query point, m.
    distance: f64,
}

impl Piece {
    /// Length, m.
    pub fn length(&self) -> f64 {
        match *self {
            Piece::Line { a, b, .. } => (b[0] - a[0]).hypot(b[1] - a[1]),
            Piece::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    /// Start point, m.
    pub fn start(&self) -> [f64; 2] {
        self.at(0.0).0
    }

    /// End point, m.
    pub fn end(&self) -> [f64; 2] {
        match *self {
            Piece::Line { b, .. } => b,
            Piece::Arc { .. } => self.at(self.length()).0,
        }
    }

    /// Point (m), direction of travel (rad) and curvature (1/m) at `u` m from the start
    /// (clamped to the piece).
    pub fn at(&self, u: f64) -> ([f64; 2], f64, f64) {
        match *self {
            Piece::Line { a, b, curvature } => {
                let len = self.length();
                let t = if len > 0.0 {
                    (u / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                (p, (b[1] - a[1]).atan2(b[0] - a[0]), curvature)
            }
            Piece::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                let ang = arc_angle(start, radius, sweep, u);
                let p = [
                    center[0] + radius * ang.cos(),
                    center[1] + radius * ang.sin(),
                ];
                let (heading, curvature) = arc_heading(radius, sweep, ang);
                (p, heading, curvature)
            }
        }
    }

    /// The part of the piece from `u0` to `u1` m from its start.
    pub fn cut(&self, u0: f64, u1: f64) -> Piece {
        match *self {
            Piece::Line { curvature, .. } => Piece::Line {
                a: self.at(u0).0,
                b: self.at(u1).0,
                curvature,
            },
            Piece::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                let f = turn(sweep);
                Piece::Arc {
                    center,
                    radius,
                    start: start + f * u0 / radius,
                    sweep: f * (u1 - u0) / radius,
                }
            }
        }
    }

    /// Box holding the piece, m (min, max).
    pub fn bbox(&self) -> ([f64; 2], [f64; 2]) {
        match *self {
            Piece::Line { a, b, .. } => (
                [a[0].min(b[0]), a[1].min(b[1])],
                [a[0].max(b[0]), a[1].max(b[1])],
            ),
            Piece::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                // The ends, and each axis extreme (angles k pi / 2) the arc passes.
                let (a, b) = (self.start(), self.end());
                let mut lo = [a[0].min(b[0]), a[1].min(b[1])];
                let mut hi = [a[0].max(b[0]), a[1].max(b[1])];
                let (from, to) = if sweep >= 0.0 {
                    (start, start + sweep)
                } else {
                    (start + sweep, start)
                };
                let mut k = (from / std::f64::consts::FRAC_PI_2).ceil();
                while k * std::f64::consts::FRAC_PI_2 <= to {
                    let q = (k as i64).rem_euclid(4);
                    match q {
                        0 => hi[0] = center[0] + radius,
                        1 => hi[1] = center[1] + radius,
                        2 => lo[0] = center[0] - radius,
                        _ => lo[1] = center[1] - radius,
                    }
                    k += 1.0;
                }
                (lo, hi)
            }
        }
    }

    /// Distance from `p` to the piece, m: `Piece::nearest`'s, to the bit, without the
    /// heading and curvature there (the floor painter asks it for every texel near a piece).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            Piece::Line { a, b, .. } => {
                let q = segment_foot(a, b, p).1;
                (p[0] - q[0]).hypot(p[1] - q[1])
            }
            Piece::Arc {
                center,
                start,
                sweep,
                radius,
            } => {
                use std::f64::consts::TAU;
                let (dx, dy) = (p[0] - center[0], p[1] - center[1]);
                let phi = if dx == 0.0 && dy == 0.0 {
                    0.0
                } else {
                    rem_euclid(turn(sweep) * (dy.atan2(dx) - start), TAU)
                };
                if phi <= sweep.abs() {
                    (dx.hypot(dy) - radius).abs()
                } else {
                    let (p0, p1) = (self.at(0.0).0, self.at(self.length()).0);
                    let d0 = (p[0] - p0[0]).hypot(p[1] - p0[1]);
                    let d1 = (p[0] - p1[0]).hypot(p[1] - p1[1]);
                    if d0 <= d1 {
                        d0
                    } else {
                        d1
                    }
                }
            }
        }
    }

    #[cfg(test)]
    fn nearest(&self, p: [f64; 2]) -> PieceNearest {
        self.nearest_given_ends(p, None)
    }

    /// [`Self::nearest`], with the piece's ends as [`Self::at`] gives them at 0 and at its
    /// length where the caller holds them ([`Route`] does): an arc's nearest point outside
    /// its angles is one of them, and they need a sine and cosine each.
    fn nearest_given_ends(&self, p: [f64; 2], ends: Option<&[PieceEnd; 2]>) -> PieceNearest {
        match *self {
            Piece::Line { a, b, curvature } => {
                let d = [b[0] - a[0], b[1] - a[1]];
                let (t, q, len2) = segment_foot(a, b, p);
                PieceNearest {
                    u: t * len2.sqrt(),
                    point: q,
                    heading: d[1].atan2(d[0]),
                    curvature,
                    distance: (p[0] - q[0]).hypot(p[1] - q[1]),
                }
            }
            Piece::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                use std::f64::consts::TAU;
                let (dx, dy) = (p[0] - center[0], p[1] - center[1]);
                let f = turn(sweep);
                // Angle of p measured from the start in the direction of travel, [0, 2 pi).
                let phi = if dx == 0.0 && dy == 0.0 {
                    0.0
                } else {
                    rem_euclid(f * (dy.atan2(dx) - start), TAU)
                };
                let span = sweep.abs();
                let r = dx.hypot(dy);
                if phi <= span {
                    // As `at(phi radius)` gives them, without its point (not needed here).
                    let (heading, curvature) =
                        arc_heading(radius, sweep, arc_angle(start, radius, sweep, phi * radius));
                    let ang = start + f * phi;
                    let point = if r > 0.0 {
                        [center[0] + radius * dx / r, center[1] + radius * dy / r]
                    } else {
                        [
                            center[0] + radius * ang.cos(),
                            center[1] + radius * ang.sin(),
                        ]
                    };
                    PieceNearest {
                        u: phi * radius,
                        point,
                        heading,
                        curvature,
                        distance: (r - radius).abs(),
                    }
                } else {
                    // Outside the arc's angles: the nearer end.
                    let len = self.length();
                    let [(p0, h0, k0), (p1, h1, k1)] = match ends {
                        Some(e) => *e,
                        None => [self.at(0.0), self.at(len)],
                    };
                    let d0 = (p[0] - p0[0]).hypot(p[1] - p0[1]);
                    let d1 = (p[0] - p1[0]).hypot(p[1] - p1[1]);
                    if d0 <= d1 {
                        PieceNearest {
                            u: 0.0,
                            point: p0,
                            heading: h0,
                            curvature: k0,
                            distance: d0,
                        }
                    } else {
                        PieceNearest {
                            u: len,
                            point: p1,
                            heading: h1,
                            curvature: k1,
                            distance: d1,
                        }
                    }
                }
            }
        }
    }
}

/// Why a path string or route was refused: `position` is the 1-based character position in
/// the path string where the problem is (0 where it is not about one place in the string).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{reason}", if *position > 0 { format!("at character {position}: ") } else { String::new() })]
pub struct PathError {
    /// 1-based character position in the path string, 0 for the whole path or the route.
    pub position: usize,
    /// What is wrong.
    pub reason: String,
}

impl PathError {
    fn at(position: usize, reason: impl Into<String>) -> Self {
        Self {
            position,
            reason: reason.into(),
        }
    }
}

/// One subpath: the pieces from one `M` to the next.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Subpath {
    /// Pieces in order of travel.
    pub pieces: Vec<Piece>,
    /// Whether it ended with `Z`.
    pub closed: bool,
}

impl Subpath {
    /// Length, m.
    pub fn length(&self) -> f64 {
        self.pieces.iter().map(Piece::length).sum()
    }
}

/// A parsed path: its subpaths in the order written.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PathShape {
    /// Subpaths, each starting at an `M`.
    pub subpaths: Vec<Subpath>,
}

fn pt(p: kurbo::Point) -> [f64; 2] {
    [p.x, p.y]
}

/// Flattens one curve element starting at `from` into chords that keep the curve's
/// curvature at their middles.
fn flatten_curve(curve: kurbo::CubicBez, out: &mut Vec<Piece>) {
    use kurbo::{ParamCurve, ParamCurveArclen, ParamCurveCurvature};
    // Chord count from the flattening tolerance: the sagitta of a chord of length c on a
    // curve of curvature k is about k c^2 / 8.
    let n_samples = 64;
    let mut kmax: f64 = 0.0;
    for i in 0..=n_samples {
        let t = f64::from(i) / f64::from(n_samples);
        let k = -curve.curvature(t);
        if k.is_finite() {
            kmax = kmax.max(k.abs());
        }
    }
    let len = curve.arclen(1e-9);
    let chord = if kmax > 0.0 {
        (8.0 * FLATTEN_TOLERANCE / kmax).sqrt()
    } else {
        len.max(1e-9)
    };
    let n = ((len / chord).ceil() as usize).clamp(1, 100_000);
    let mut prev = curve.start();
    for i in 1..=n {
        let t = i as f64 / n as f64;
        let p = curve.eval(t);
        // kurbo's sign is the opposite of ours (positive turning left).
        let k = -curve.curvature((i as f64 - 0.5) / n as f64);
        if (p - prev).hypot() > 0.0 {
            out.push(Piece::Line {
                a: pt(prev),
                b: pt(p),
                curvature: if k.is_finite() { k } else { 0.0 },
            });
        }
        prev = p;
    }
}

fn svg_error(e: &svgtypes::Error, text: &str) -> PathError {
    use svgtypes::Error as E;
    let end = text.chars().count() + 1;
    match e {
        E::UnexpectedEndOfStream => PathError::at(end, "the path ends in the middle of a command"),
        E::UnexpectedData(p) => {
            PathError::at(*p, format!("unexpected text; allowed: {ALLOWED_COMMANDS}"))
        }
        E::InvalidNumber(p) => PathError::at(*p, "expected a number"),
        E::InvalidChar(_, p) | E::InvalidString(_, p) => PathError::at(
            *p,
            format!("unexpected character; allowed: {ALLOWED_COMMANDS}"),
        ),
        other => PathError::at(0, format!("{other}; allowed: {ALLOWED_COMMANDS}")),
    }
}

/// 1-based character positions of the command letters of `text`, in order (the segment
/// parser reports no position for a command it accepted, so the geometry checks use these).
fn command_positions(text: &str) -> Vec<usize> {
    text.chars()
        .enumerate()
        .filter(|(_, c)| "MmLlHhVvCcSsQqTtAaZz".contains(*c))
        .map(|(i, _)| i + 1)
        .collect()
}

impl PathShape {
    /// Parses SVG path data (coordinates in metres in {G}); see the module docs for what is
    /// kept exact and what is flattened.
    pub fn parse(text: &str) -> Result<Self, PathError> {
        use svgtypes::PathSegment as S;
        let cmds = command_positions(text);
        let mut subpaths: Vec<Subpath> = Vec::new();
        let mut cur: Option<Subpath> = None;
        let mut pos = kurbo::Point::ZERO;
        let mut start = kurbo::Point::ZERO;
        // The last control point of a cubic / quadratic, for S and T.
        let mut last_cubic: Option<kurbo::Point> = None;
        let mut last_quad: Option<kurbo::Point> = None;
        // Pieces made so far, every subpath's.
        let mut total = 0usize;
        // A segment's command letter (approximate after implicit repeats, which have none).
        for (count, seg) in svgtypes::PathParser::from(text).enumerate() {
            let seg = seg.map_err(|e| svg_error(&e, text))?;
            let here = cmds.get(count).copied().unwrap_or(0);
            let rel = |abs: bool, x: f64, y: f64, from: kurbo::Point| {
                if abs {
                    kurbo::Point::new(x, y)
                } else {
                    kurbo::Point::new(from.x + x, from.y + y)
                }
            };
            let check = |p: kurbo::Point| -> Result<(), PathError> {
                if !(p.x.is_finite() && p.y.is_finite()) {
                    Err(PathError::at(here, "coordinates must be finite numbers"))
                } else if p.x.abs().max(p.y.abs()) > MAX_COORD {
                    Err(PathError::at(
                        here,
                        format!(
                            "coordinates (control points too) must be within {MAX_COORD} m \
                             of the origin"
                        ),
                    ))
                } else {
                    Ok(())
                }
            };
            let before = cur.as_ref().map_or(0, |s| s.pieces.len());
            let mut pieces = Vec::new();
            let (mut next_cubic, mut next_quad) = (None, None);
            match seg {
                S::MoveTo { abs, x, y } => {
                    let p = rel(abs, x, y, pos);
                    check(p)?;
                    if let Some(s) = cur.take() {
                        if !s.pieces.is_empty() {
                            subpaths.push(s);
                        }
                    }
                    cur = Some(Subpath {
                        pieces: Vec::new(),
                        closed: false,
                    });
                    pos = p;
                    start = p;
                    last_cubic = None;
                    last_quad = None;
                    continue;
                }
                S::LineTo { abs, x, y } => {
                    let p = rel(abs, x, y, pos);
                    check(p)?;
                    push_line(&mut pieces, pos, p);
                    pos = p;
                }
                S::HorizontalLineTo { abs, x } => {
                    let p = kurbo::Point::new(if abs { x } else { pos.x + x }, pos.y);
                    check(p)?;
                    push_line(&mut pieces, pos, p);
                    pos = p;
                }
                S::VerticalLineTo { abs, y } => {
                    let p = kurbo::Point::new(pos.x, if abs { y } else { pos.y + y });
                    check(p)?;
                    push_line(&mut pieces, pos, p);
                    pos = p;
                }
                S::CurveTo {
                    abs,
                    x1,
                    y1,
                    x2,
                    y2,
                    x,
                    y,
                } => {
                    let (c1, c2, p) = (
                        rel(abs, x1, y1, pos),
                        rel(abs, x2, y2, pos),
                        rel(abs, x, y, pos),
                    );
                    for q in [c1, c2, p] {
                        check(q)?;
                    }
                    flatten_curve(kurbo::CubicBez::new(pos, c1, c2, p), &mut pieces);
                    next_cubic = Some(c2);
                    pos = p;
                }
                S::SmoothCurveTo { abs, x2, y2, x, y } => {
                    let c1 = last_cubic.map_or(pos, |c| pos + (pos - c));
                    let (c2, p) = (rel(abs, x2, y2, pos), rel(abs, x, y, pos));
                    for q in [c2, p] {
                        check(q)?;
                    }
                    flatten_curve(kurbo::CubicBez::new(pos, c1, c2, p), &mut pieces);
                    next_cubic = Some(c2);
                    pos = p;
                }
                S::Quadratic { abs, x1, y1, x, y } => {
                    let (c, p) = (rel(abs, x1, y1, pos), rel(abs, x, y, pos));
                    for q in [c, p] {
                        check(q)?;
                    }
                    flatten_curve(kurbo::QuadBez::new(pos, c, p).raise(), &mut pieces);
                    next_quad = Some(c);
                    pos = p;
                }
                S::SmoothQuadratic { abs, x, y } => {
                    let c = last_quad.map_or(pos, |c| pos + (pos - c));
                    let p = rel(abs, x, y, pos);
                    check(p)?;
                    flatten_curve(kurbo::QuadBez::new(pos, c, p).raise(), &mut pieces);
                    next_quad = Some(c);
                    pos = p;
                }
                S::EllipticalArc {
                    abs,
                    rx,
                    ry,
                    x_axis_rotation,
                    large_arc,
                    sweep,
                    x,
                    y,
                } => {
                    let p = rel(abs, x, y, pos);
                    check(p)?;
                    if !(rx.is_finite() && ry.is_finite() && x_axis_rotation.is_finite()) {
                        return Err(PathError::at(here, "arc radii must be finite numbers"));
                    }
                    if rx.abs().max(ry.abs()) > MAX_ARC_RADIUS {
                        return Err(PathError::at(
                            here,
                            format!(
                                "arc radii must be at most {MAX_ARC_RADIUS} m (got {rx:e}, {ry:e}); \
                                 an arc that flat is a straight line: use L"
                            ),
                        ));
                    }
                    arc_pieces(
                        pos,
                        p,
                        rx,
                        ry,
                        x_axis_rotation,
                        large_arc,
                        sweep,
                        &mut pieces,
                    );
                    pos = p;
                }
                S::ClosePath { .. } => {
                    push_line(&mut pieces, pos, start);
                    pos = start;
                    if let Some(s) = cur.as_mut() {
                        total += pieces.len();
                        s.pieces.append(&mut pieces);
                        s.closed = true;
                    }
                    if total > MAX_PIECES {
                        return Err(too_many_pieces(here));
                    }
                    last_cubic = None;
                    last_quad = None;
                    continue;
                }
            }
            last_cubic = next_cubic;
            last_quad = next_quad;
            match cur.as_mut() {
                Some(s) => s.pieces.append(&mut pieces),
                None => return Err(PathError::at(here, "the path must start with M")),
            }
            total += cur.as_ref().map_or(0, |s| s.pieces.len()) - before;
            if total > MAX_PIECES {
                return Err(too_many_pieces(here));
            }
        }
        if let Some(s) = cur.take() {
            if !s.pieces.is_empty() {
                subpaths.push(s);
            }
        }
        if subpaths.is_empty() {
            return Err(PathError::at(
                0,
                format!("the path draws nothing; allowed: {ALLOWED_COMMANDS}"),
            ));
        }
        Ok(Self { subpaths })
    }

    /// Every piece of every subpath (what is painted).
    pub fn pieces(&self) -> impl Iterator<Item = &Piece> {
        self.subpaths.iter().flat_map(|s| s.pieces.iter())
    }
}

fn too_many_pieces(position: usize) -> PathError {
    PathError::at(
        position,
        format!(
            "the path makes more than {MAX_PIECES} pieces (lines, arcs and the chords of \
             flattened curves, each within 0.1 mm); draw it with fewer or longer pieces"
        ),
    )
}

fn push_line(out: &mut Vec<Piece>, a: kurbo::Point, b: kurbo::Point) {
    if (b - a).hypot() > 0.0 {
        out.push(Piece::Line {
            a: pt(a),
            b: pt(b),
            curvature: 0.0,
        });
    }
}

/// An SVG arc from `from` to `to`: exact for a circle (rx = ry after SVG's radius scale-up),
/// flattened for an ellipse, a straight line for zero radii (as SVG says).
#[allow(clippy::too_many_arguments)]
fn arc_pieces(
    from: kurbo::Point,
    to: kurbo::Point,
    rx: f64,
    ry: f64,
    x_rotation_deg: f64,
    large_arc: bool,
    sweep: bool,
    out: &mut Vec<Piece>,
) {
    let svg = kurbo::SvgArc {
        from,
        to,
        radii: kurbo::Vec2::new(rx.abs(), ry.abs()),
        x_rotation: x_rotation_deg.to_radians(),
        large_arc,
        sweep,
    };
    if (to - from).hypot() == 0.0 {
        return;
    }
    let Some(arc) = kurbo::Arc::from_svg_arc(&svg) else {
        push_line(out, from, to);
        return;
    };
    let (a, b) = (arc.radii.x, arc.radii.y);
    if (a - b).abs() <= 1e-12 * a.max(b) {
        let c = arc.center;
        out.push(Piece::Arc {
            center: pt(c),
            radius: a,
            start: (from.y - c.y).atan2(from.x - c.x),
            sweep: arc.sweep_angle,
        });
    } else {
        let mut prev = from;
        for el in arc.append_iter(FLATTEN_TOLERANCE * 0.1) {
            if let kurbo::PathEl::CurveTo(c1, c2, p) = el {
                flatten_curve(kurbo::CubicBez::new(prev, c1, c2, p), out);
                prev = p;
            }
        }
    }
}

/// The point of a route nearest a query point, and the errors there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Nearest {
    /// Distance along the route from its start, m (in [0, length)).
    pub s: f64,
    /// The nearest point, m in {G}.
    pub point: [f64; 2],
    /// Direction of travel there, rad in {G}.
    pub heading: f64,
    /// Signed distance of the query point from the route, m, positive to the left.
    pub cross_track: f64,
    /// Local curvature, 1/m (positive turning left).
    pub curvature: f64,
}

/// The route: the subpaths a robot follows, in order, as one chain of pieces with the
/// distance along it. Where a path forks, the route picks the branch; where it crosses
/// itself, [`Route::nearest_near`] keeps to the branch near the last position.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Route {
    pieces: Vec<Piece>,
    /// Distance along the route at the start of each piece, m.
    starts: Vec<f64>,
    length: f64,
    closed: bool,
    /// Each piece's ends, `[at(0), at(length)]` (see [`Piece::nearest_given_ends`]).
    #[serde(skip)]
    ends: Vec<[PieceEnd; 2]>,
}

impl Route {
    /// The route through `shape`'s subpaths `order` (0-based; empty = all, in the order
    /// written). Consecutive subpaths must join within [`JOIN_TOLERANCE`], and a `closed`
    /// route's end must come back to its start.
    pub fn new(shape: &PathShape, order: &[usize], closed: bool) -> Result<Self, PathError> {
        let all: Vec<usize> = (0..shape.subpaths.len()).collect();
        let order = if order.is_empty() { &all[..] } else { order };
        let mut pieces: Vec<Piece> = Vec::new();
        for (k, &i) in order.iter().enumerate() {
            let Some(sub) = shape.subpaths.get(i) else {
                return Err(PathError::at(
                    0,
                    format!(
                        "route[{k}] = {i} names no subpath: the path has {} (0-based indices)",
                        shape.subpaths.len()
                    ),
                ));
            };
            if let (Some(last), Some(first)) = (pieces.last(), sub.pieces.first()) {
                let (e, s) = (last.end(), first.start());
                let gap = (e[0] - s[0]).hypot(e[1] - s[1]);
                if gap > JOIN_TOLERANCE {
                    return Err(PathError::at(
                        0,
                        format!(
                            "route[{k}]: subpath {i} starts at ({}, {}), {gap:.4} m from where the \
                             route got to ({}, {}); consecutive subpaths must join",
                            s[0], s[1], e[0], e[1]
                        ),
                    ));
                }
            }
            if pieces.len() + sub.pieces.len() > MAX_PIECES {
                return Err(PathError::at(
                    0,
                    format!(
                        "route[{k}] = {i}: the route would hold more than {MAX_PIECES} \
                         pieces (each subpath's pieces, once per time the route takes it); \
                         list a loop once (a route that ends where it starts is a loop; its laps are counted)"
                    ),
                ));
            }
            pieces.extend_from_slice(&sub.pieces);
        }
        if closed {
            let (s, e) = (pieces[0].start(), pieces[pieces.len() - 1].end());
            let gap = (e[0] - s[0]).hypot(e[1] - s[1]);
            if gap > JOIN_TOLERANCE {
                return Err(PathError::at(
                    0,
                    format!(
                        "a closed route must end where it starts: it ends {gap:.4} m away \
                         (set closed = false for an open route)"
                    ),
                ));
            }
        }
        Ok(Self::from_pieces(pieces, closed))
    }

    fn from_pieces(pieces: Vec<Piece>, closed: bool) -> Self {
        let mut starts = Vec::with_capacity(pieces.len());
        let mut s = 0.0;
        for p in &pieces {
            starts.push(s);
            s += p.length();
        }
        let ends = pieces
            .iter()
            .map(|p| [p.at(0.0), p.at(p.length())])
            .collect();
        Self {
            pieces,
            starts,
            length: s,
            closed,
            ends,
        }
    }

    /// The circle of `center` (m) and `radius` (m) as a route: two exact half arcs,
    /// counter-clockwise from its lowest point (centre - (0, R)), where s = 0.
    pub fn circle(center: [f64; 2], radius: f64) -> Self {
        let half = |start: f64| Piece::Arc {
            center,
            radius,
            start,
            sweep: std::f64::consts::PI,
        };
        Self::from_pieces(
            vec![
                half(-std::f64::consts::FRAC_PI_2),
                half(std::f64::consts::FRAC_PI_2),
            ],
            true,
        )
    }

    /// Length, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Whether the route is a loop (s wraps at its length).
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// The pieces in order of travel.
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Point (m), direction of travel (rad) and curvature (1/m) at `s` m along the route
    /// (wrapped for a closed route, clamped for an open one).
    pub fn at(&self, s: f64) -> ([f64; 2], f64, f64) {
        let s = self.wrap(s);
        let i = self.starts.partition_point(|&x| x <= s).saturating_sub(1);
        self.pieces[i].at(s - self.starts[i])
    }

    /// The pieces of the route from `s0` to `s1` (m, `s0 < s1`), cut at both ends; on a
    /// closed route the stretch may run over the start (wrapping), on an open one it is
    /// clamped to the route.
    pub fn stretch(&self, s0: f64, s1: f64) -> Vec<Piece> {
        let mut out = Vec::new();
        if s1.partial_cmp(&s0) != Some(std::cmp::Ordering::Greater) {
            return out;
        }
        let l = self.length;
        let mut ranges = Vec::new();
        if self.closed && l > 0.0 {
            let span = (s1 - s0).min(l);
            let a = s0.rem_euclid(l);
            if a + span <= l {
                ranges.push((a, a + span));
            } else {
                ranges.push((a, l));
                ranges.push((0.0, a + span - l));
            }
        } else {
            ranges.push((s0.max(0.0), s1.min(l)));
        }
        for (a, b) in ranges {
            for (i, p) in self.pieces.iter().enumerate() {
                let (p0, len) = (self.starts[i], p.length());
                let (u0, u1) = ((a - p0).max(0.0), (b - p0).min(len));
                if u1 > u0 {
                    out.push(p.cut(u0, u1));
                }
            }
        }
        out
    }

    /// The nearest point of piece `i` to `p`, from its ends held.
    fn piece_nearest(&self, i: usize, p: [f64; 2]) -> PieceNearest {
        self.pieces[i].nearest_given_ends(p, Some(&self.ends[i]))
    }

    fn wrap(&self, s: f64) -> f64 {
        if self.closed && self.length > 0.0 {
            rem_euclid(s, self.length)
        } else {
            s.clamp(0.0, self.length)
        }
    }

    fn result(&self, i: usize, n: PieceNearest, p: [f64; 2]) -> Nearest {
        let (sn, cs) = n.heading.sin_cos();
        let cross = cs * (p[1] - n.point[1]) - sn * (p[0] - n.point[0]);
        let mut s = self.starts[i] + n.u;
        if self.closed && s >= self.length {
            s -= self.length;
        }
        Nearest {
            s,
            point: n.point,
            heading: n.heading,
            cross_track: cross,
            curvature: n.curvature,
        }
    }

    /// The nearest point of the whole route to `p` (m in {G}); at equal distances the
    /// earlier piece wins.
    pub fn nearest(&self, p: [f64; 2]) -> Nearest {
        let mut best = (0, self.piece_nearest(0, p));
        for i in 1..self.pieces.len() {
            let n = self.piece_nearest(i, p);
            if n.distance < best.1.distance {
                best = (i, n);
            }
        }
        self.result(best.0, best.1, p)
    }

    /// The nearest point to `p` among the pieces within `window` m of route distance
    /// `s_hint` (both ways, wrapping on a closed route): a robot at a crossing keeps to its
    /// own branch. Falls back to [`Route::nearest`] when no piece is in the window. At equal
    /// distances the earlier piece wins. The pieces in the window are found by bisection on
    /// the route distance, so the cost follows the window, not the route's length.
    pub fn nearest_near(&self, p: [f64; 2], s_hint: f64, window: f64) -> Nearest {
        let l = self.length;
        let hints: &[f64] = if self.closed {
            &[s_hint - l, s_hint, s_hint + l]
        } else {
            &[s_hint]
        };
        let n = self.pieces.len();
        let end = |i: usize| self.starts[i] + self.pieces[i].length();
        // Piece i is in the window of hint h when h - end(i) <= window (true from some
        // index on, as ends grow) and starts[i] - h <= window (true up to some index).
        // At most three ranges: kept on the stack (this runs at every control tick).
        let mut ranges = [(0usize, 0usize); 3];
        let mut k = 0;
        for &h in hints {
            let lo = partition(n, |i| h - end(i) > window);
            let hi = partition(n, |i| self.starts[i] - h <= window);
            if lo < hi {
                ranges[k] = (lo, hi);
                k += 1;
            }
        }
        let ranges = &mut ranges[..k];
        ranges.sort_unstable();
        let mut best: Option<(usize, PieceNearest)> = None;
        let mut next = 0;
        for &mut (lo, hi) in ranges {
            for i in lo.max(next)..hi {
                let q = self.piece_nearest(i, p);
                if best.is_none_or(|(_, b)| q.distance < b.distance) {
                    best = Some((i, q));
                }
            }
            next = next.max(hi);
        }
        match best {
            Some((i, q)) => self.result(i, q, p),
            None => self.nearest(p),
        }
    }
}

/// `x.rem_euclid(m)` for `m > 0`, to the bit. The remainder is exact, so for |x| < m it is
/// `x` itself: the call into the maths library (fmod) is needed only beyond, and route
/// distances and angles are nearly always within one length or turn.
fn rem_euclid(x: f64, m: f64) -> f64 {
    let r = if x.abs() < m { x } else { x % m };
    if r < 0.0 {
        r + m
    } else {
        r
    }
}

/// The first index in `0..n` at which `pred` is false, `pred` being true on a prefix.
#[inline]
fn partition(n: usize, pred: impl Fn(usize) -> bool) -> usize {
    let (mut lo, mut hi) = (0, n);
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if pred(mid) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Follows a robot along a route: the nearest point near the last one (see
/// [`Route::nearest_near`]), and the progress along the route with whole laps counted.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteTracker {
    last: Option<Nearest>,
    /// Route distance travelled since the first point, m (negative when going backwards).
    progress: f64,
}

/// How far along the route (m, both ways) [`RouteTracker`] looks from its last point.
pub const TRACK_WINDOW: f64 = 0.5;

impl Default for RouteTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl RouteTracker {
    /// A tracker that has seen no point yet (its first point is found on the whole route).
    pub fn new() -> Self {
        Self {
            last: None,
            progress: 0.0,
        }
    }

    /// The nearest point of `route` to `p` near the last one, and the progress updated.
    pub fn update(&mut self, route: &Route, p: [f64; 2]) -> Nearest {
        let n = match self.last {
            None => route.nearest(p),
            Some(prev) => route.nearest_near(p, prev.s, TRACK_WINDOW),
        };
        if let Some(prev) = self.last {
            let mut ds = n.s - prev.s;
            if route.closed() {
                let l = route.length();
                if ds > 0.5 * l {
                    ds -= l;
                } else if ds < -0.5 * l {
                    ds += l;
                }
            }
            self.progress += ds;
        }
        self.last = Some(n);
        n
    }

    /// Route distance travelled since the first point, m.
    pub fn progress(&self) -> f64 {
        self.progress
    }
}

/// The angle (rad) on the circle of an arc (`start` angle, `radius` m, signed `sweep` rad)
/// of its point `u` m from its start, clamped to the arc.
fn arc_angle(start: f64, radius: f64, sweep: f64, u: f64) -> f64 {
    start + turn(sweep) * (u / radius).clamp(0.0, sweep.abs())
}

/// The heading (rad) and signed curvature (1/m) of an arc (`radius` m, signed `sweep` rad)
/// at its angle `ang` (rad).
fn arc_heading(radius: f64, sweep: f64, ang: f64) -> (f64, f64) {
    let f = turn(sweep);
    (
        wrap_angle(ang + f * std::f64::consts::FRAC_PI_2),
        f / radius,
    )
}

/// The turning direction of an arc of signed sweep `sweep` (rad): 1 counter-clockwise
/// (sweep >= 0), -1 clockwise.
fn turn(sweep: f64) -> f64 {
    if sweep >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// The point of the segment `a` -> `b` nearest `p` (m): its parameter `t` in [0, 1] (0 for a
/// segment of no length), the point, and the squared length of the segment, m^2.
#[inline]
fn segment_foot(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> (f64, [f64; 2], f64) {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (t, [a[0] + t * d[0], a[1] + t * d[1]], len2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rem_euclid_is_the_std_ones_to_the_bit() {
        use std::f64::consts::TAU;
        for m in [TAU, 1.0, 7.3, 1e-3] {
            let mut xs = vec![0.0, -0.0, m, -m, 2.0 * m, f64::NAN, f64::INFINITY, -1e-300];
            xs.extend([m.next_up(), m.next_down(), -m.next_up(), -m.next_down()]);
            xs.extend((-3000..=3000).map(|k| k as f64 * 0.00127 * m));
            for x in xs {
                assert_eq!(
                    rem_euclid(x, m).to_bits(),
                    x.rem_euclid(m).to_bits(),
                    "{x} {m}"
                );
            }
        }
    }
    use std::f64::consts::{FRAC_PI_2, PI};

    fn shape(d: &str) -> PathShape {
        PathShape::parse(d).unwrap()
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// The painter's short cut gives `nearest`'s distance to the bit, for lines (points
    /// too), arcs either way round, on and off their angles, and at the centre.
    #[test]
    fn distance_is_the_nearest_points_to_the_bit() {
        let pieces = [
            Piece::Line {
                a: [0.1, 0.2],
                b: [1.7, -0.4],
                curvature: 0.3,
            },
            Piece::Line {
                a: [0.5, 0.5],
                b: [0.5, 0.5],
                curvature: 0.0,
            },
            Piece::Arc {
                center: [0.3, 0.1],
                radius: 0.7,
                start: 2.5,
                sweep: -4.0,
            },
            Piece::Arc {
                center: [-0.2, 0.4],
                radius: 0.05,
                start: -7.0,
                sweep: 6.2,
            },
        ];
        let mut n = 0;
        for i in -40..40 {
            for j in -40..40 {
                let p = [f64::from(i) * 0.0371, f64::from(j) * 0.0293];
                for q in &pieces {
                    assert_eq!(q.distance(p).to_bits(), q.nearest(p).distance.to_bits());
                    n += 1;
                }
            }
        }
        for q in &pieces[2..] {
            if let Piece::Arc { center, .. } = q {
                assert_eq!(q.distance(*center), q.nearest(*center).distance);
            }
        }
        assert_eq!(n, 80 * 80 * 4);
    }

    #[test]
    fn lines_absolute_and_relative() {
        let s = shape("M 1 1 L 3 1 l 0 2 H 1 v -2");
        assert_eq!(s.subpaths.len(), 1);
        let p = &s.subpaths[0].pieces;
        assert_eq!(p.len(), 4);
        assert_eq!(p[1].start(), [3.0, 1.0]);
        assert_eq!(p[1].end(), [3.0, 3.0]);
        assert_eq!(p[2].end(), [1.0, 3.0]);
        assert_eq!(p[3].end(), [1.0, 1.0]);
        assert_eq!(s.subpaths[0].length(), 8.0);
        // Relative moves and implicit line-tos after a move.
        let s = shape("m 1 1 2 0 m 0 1 h 1 z");
        assert_eq!(s.subpaths.len(), 2);
        assert_eq!(s.subpaths[0].pieces[0].end(), [3.0, 1.0]);
        assert_eq!(s.subpaths[1].pieces[0].start(), [3.0, 2.0]);
        assert!(s.subpaths[1].closed);
        assert_eq!(s.subpaths[1].length(), 2.0);
    }

    #[test]
    fn arcs_are_exact_and_turn_the_right_way() {
        // Sweep 1 is counter-clockwise in {G}: from (3, 1) to (3, 3) around (3, 2) via x = 4.
        let s = shape("M 3 1 A 1 1 0 0 1 3 3");
        let Piece::Arc {
            center,
            radius,
            sweep,
            ..
        } = s.subpaths[0].pieces[0]
        else {
            panic!("an arc");
        };
        assert!(close(center[0], 3.0, 1e-12) && close(center[1], 2.0, 1e-12));
        assert!(close(radius, 1.0, 1e-12) && close(sweep, PI, 1e-12));
        assert!(close(s.subpaths[0].length(), PI, 1e-12));
        let (mid, heading, k) = s.subpaths[0].pieces[0].at(FRAC_PI_2);
        assert!(close(mid[0], 4.0, 1e-12) && close(mid[1], 2.0, 1e-12));
        assert!(close(heading, FRAC_PI_2, 1e-12) && close(k, 1.0, 1e-12));
        // Sweep 0 turns right: curvature negative, the arc passes x = 2.
        let s = shape("M 3 1 a 1 1 0 0 0 0 2");
        let (mid, heading, k) = s.subpaths[0].pieces[0].at(FRAC_PI_2);
        assert!(close(mid[0], 2.0, 1e-12), "{mid:?}");
        assert!(close(heading, FRAC_PI_2, 1e-12) && close(k, -1.0, 1e-12));
        // A zero radius is a straight line, as SVG says.
        let s = shape("M 0 0 A 0 0 0 0 1 1 0");
        assert!(matches!(s.subpaths[0].pieces[0], Piece::Line { .. }));
        // An elliptical arc is flattened; its length is the quarter ellipse's.
        let s = shape("M 2 0 A 2 1 0 0 1 0 1");
        assert!(s.subpaths[0].pieces.len() > 10);
        // Quarter of an ellipse with semi-axes 2, 1: 2.422112055 m (the chords are shorter
        // than the curve by a few 1e-5 m at the 0.1 mm tolerance).
        assert!(
            close(s.subpaths[0].length(), 2.422_112_055, 1e-4),
            "{}",
            s.subpaths[0].length()
        );
    }

    #[test]
    fn curves_flatten_within_tolerance_and_keep_curvature() {
        // A cubic approximating a quarter circle of radius 1 (k = 0.5523).
        let k = 0.552_284_749_8;
        let s = shape(&format!("M 1 0 C 1 {k} {k} 1 0 1"));
        let pieces = &s.subpaths[0].pieces;
        assert!(pieces.len() > 20);
        for p in pieces {
            let m = p.at(0.5 * p.length()).0;
            // Within the curve's own 2.7e-4 deviation from the circle plus the tolerance.
            assert!(((m[0]).hypot(m[1]) - 1.0).abs() < 3e-4 + FLATTEN_TOLERANCE);
            let Piece::Line { curvature, .. } = p else {
                panic!("chords");
            };
            assert!((curvature - 1.0).abs() < 0.05, "{curvature}");
        }
        assert!(close(s.subpaths[0].length(), FRAC_PI_2, 1e-3));
        // Smooth cubic, quadratic and smooth quadratic reach their end points.
        let s = shape("M 0 0 C 0 1 1 1 1 0 S 2 -1 2 0 Q 2.5 1 3 0 T 4 0");
        let last = s.subpaths[0].pieces.last().unwrap().end();
        assert!(close(last[0], 4.0, 1e-12) && close(last[1], 0.0, 1e-12));
        // The smooth cubic mirrors the control point: it dips below y = 0 (a right turn).
        let dips = s.subpaths[0]
            .pieces
            .iter()
            .any(|p| p.start()[0] > 1.2 && p.start()[0] < 1.8 && p.start()[1] < -0.3);
        assert!(dips);
        // The smooth quadratic mirrors too: it goes below y = 0 after x = 3.
        let below = s.subpaths[0]
            .pieces
            .iter()
            .any(|p| p.start()[0] > 3.3 && p.start()[1] < -0.2);
        assert!(below);
    }

    #[test]
    fn bad_paths_name_the_position() {
        let e = PathShape::parse("M 1 1 L 3 1 X 2 2").unwrap_err();
        assert_eq!(e.position, 13, "{e}");
        assert!(e.to_string().starts_with("at character 13: "), "{e}");
        assert!(e.to_string().contains("M L H V C S Q T A Z"), "{e}");
        let e = PathShape::parse("M 1 1 L 3").unwrap_err();
        assert!(e.position >= 10, "{e}");
        let e = PathShape::parse("L 1 1").unwrap_err();
        assert_eq!(e.position, 1, "{e}");
        let e = PathShape::parse("M 1 1 A 1 1 0 2 1 3 3").unwrap_err();
        assert!(e.position > 0, "{e}");
        assert!(PathShape::parse("").is_err());
        assert!(PathShape::parse("M 1 1").is_err());
    }

    #[test]
    fn nearest_point_arc_length_and_signs() {
        // The square 1..3 x 1..3, counter-clockwise.
        let r = Route::new(&shape("M 1 1 H 3 V 3 H 1 Z"), &[], true).unwrap();
        assert_eq!(r.length(), 8.0);
        // Inside (left of travel) the bottom side, 0.25 m above it at x = 1.5.
        let n = r.nearest([1.5, 1.25]);
        assert!(close(n.s, 0.5, 1e-15) && close(n.cross_track, 0.25, 1e-15));
        assert_eq!(n.point, [1.5, 1.0]);
        assert_eq!(n.heading, 0.0);
        // Outside the right side: negative (right of travel), s = 2 + 0.5.
        let n = r.nearest([3.5, 1.5]);
        assert!(close(n.s, 2.5, 1e-15) && close(n.cross_track, -0.5, 1e-15));
        assert!(close(n.heading, FRAC_PI_2, 1e-15));
        // at() is the inverse along the route, wrapping.
        let (p, h, _) = r.at(8.0 + 4.5);
        assert_eq!(p, [2.5, 3.0]);
        assert!(close(h, PI, 1e-15));
        // Stadium: the nearest point on its right half circle.
        let d = "M 1 1 L 3 1 A 1 1 0 0 1 3 3 L 1 3 A 1 1 0 0 1 1 1 Z";
        let r = Route::new(&shape(d), &[], true).unwrap();
        assert!(close(r.length(), 4.0 + 2.0 * PI, 1e-12));
        let n = r.nearest([3.0 + 0.8 * 0.5f64.sqrt(), 2.0 + 0.8 * 0.5f64.sqrt()]);
        assert!(close(n.s, 2.0 + 0.75 * PI, 1e-12));
        assert!(close(n.cross_track, 0.2, 1e-12), "{n:?}");
        assert!(close(n.curvature, 1.0, 1e-12));
        assert!(close(n.heading, 0.75 * PI, 1e-12));
    }

    #[test]
    fn stretches_cut_pieces_and_wrap() {
        let d = "M 1 1 L 3 1 A 1 1 0 0 1 3 3 L 1 3 A 1 1 0 0 1 1 1 Z";
        let r = Route::new(&shape(d), &[], true).unwrap();
        // Over the end of the first straight into the arc.
        let st = r.stretch(1.5, 2.5);
        assert_eq!(st.len(), 2);
        assert_eq!(st[0].start(), [2.5, 1.0]);
        let len: f64 = st.iter().map(Piece::length).sum();
        assert!(close(len, 1.0, 1e-12));
        let e = st[1].end();
        assert!(close(e[0], 3.0 + 0.5f64.sin(), 1e-12) && close(e[1], 2.0 - 0.5f64.cos(), 1e-12));
        // Over the start of a closed route: from s = L - 0.25 to 0.25.
        let l = r.length();
        let st = r.stretch(l - 0.25, l + 0.25);
        let len: f64 = st.iter().map(Piece::length).sum();
        assert!(close(len, 0.5, 1e-12), "{st:?}");
        assert!(st.iter().any(|p| p.end() == [1.25, 1.0]));
    }

    /// [`Route::nearest_near`] as it was written first: every piece, kept when its interval
    /// of route distance comes within the window of the hint.
    fn nearest_near_plainly(r: &Route, p: [f64; 2], s_hint: f64, window: f64) -> Nearest {
        let l = r.length;
        let mut best: Option<(usize, PieceNearest)> = None;
        for (i, piece) in r.pieces.iter().enumerate() {
            let (a, b) = (r.starts[i], r.starts[i] + piece.length());
            let gap = |h: f64| {
                if h < a {
                    a - h
                } else if h > b {
                    h - b
                } else {
                    0.0
                }
            };
            let g = if r.closed {
                gap(s_hint).min(gap(s_hint + l)).min(gap(s_hint - l))
            } else {
                gap(s_hint)
            };
            if g > window {
                continue;
            }
            let n = piece.nearest(p);
            if best.is_none_or(|(_, b)| n.distance < b.distance) {
                best = Some((i, n));
            }
        }
        match best {
            Some((i, n)) => r.result(i, n, p),
            None => r.nearest(p),
        }
    }

    /// The bisection finds the plain search's point: open and closed routes (the window
    /// wrapping over the start), a crossing, hints near both ends and off the route,
    /// windows from nothing to more than the route.
    #[test]
    fn nearest_near_by_bisection_is_the_plain_search() {
        let h = 0.6 / 2f64.sqrt();
        let eight = format!(
            "M 0 0 L {h} {h} A 0.6 0.6 0 1 0 {h} {m} L {m} {h} A 0.6 0.6 0 1 1 {m} {m} Z",
            m = -h
        );
        let wiggle = "M 0 0 Q 0.5 1 1 0 T 2 0 L 2 0.001 L 2.3 0.001 C 2.5 1 3 -1 3.5 0";
        let routes = [
            Route::new(&shape(&eight), &[], true).unwrap(),
            Route::new(&shape(&eight), &[], false).unwrap(),
            Route::new(&shape(wiggle), &[], false).unwrap(),
            Route::circle([0.3, -0.2], 0.7),
        ];
        let mut checked = 0;
        for r in &routes {
            let l = r.length();
            for k in 0..300 {
                let t = f64::from(k);
                let p = [(t * 0.37).sin() * 2.0, (t * 0.61).cos() * 1.2];
                let hint = (t * 0.173).rem_euclid(1.3) * l - 0.15 * l;
                for window in [0.0, 1e-3, 0.5, 2.0, 2.0 * l] {
                    let fast = r.nearest_near(p, hint, window);
                    let plain = nearest_near_plainly(r, p, hint, window);
                    assert_eq!(fast, plain, "{p:?} hint {hint} window {window}");
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 4 * 300 * 5);
    }

    #[test]
    fn routes_check_their_joins() {
        let s = shape("M 0 0 H 1 M 1 0 H 2 M 1 0 V 1");
        assert!(Route::new(&s, &[0, 1], false).is_ok());
        let ok = Route::new(&s, &[0, 2], false).unwrap();
        assert_eq!(ok.length(), 2.0);
        assert!(close(ok.at(1.5).0[1], 0.5, 1e-15));
        let e = Route::new(&s, &[1, 2], false).unwrap_err();
        assert!(e.reason.contains("must join"), "{e}");
        let e = Route::new(&s, &[0, 7], false).unwrap_err();
        assert!(e.reason.contains("route[1] = 7"), "{e}");
        let e = Route::new(&s, &[0, 1], true).unwrap_err();
        assert!(e.reason.contains("closed"), "{e}");
    }

    #[test]
    fn the_tracker_keeps_to_its_branch_and_counts_laps() {
        // A figure eight: the crossing at (0, 0) is passed twice.
        let h = 0.6 / 2f64.sqrt();
        let d = format!(
            "M 0 0 L {h} {h} A 0.6 0.6 0 1 0 {h} {m} L {m2} {h} A 0.6 0.6 0 1 1 {m2} {m} Z",
            m = -h,
            m2 = -h
        );
        let r = Route::new(&shape(&d), &[], true).unwrap();
        let l = r.length();
        assert!(close(l, 4.0 * 0.6 + 2.0 * 1.5 * PI * 0.6, 1e-9), "{l}");
        let mut t = RouteTracker::new();
        let mut k = 0;
        while f64::from(k) * 0.01 < 2.0 * l {
            let (p, heading, _) = r.at(f64::from(k) * 0.01);
            let n = t.update(&r, p);
            assert!(n.cross_track.abs() < 1e-9);
            // At the crossing the tracker keeps the heading of its own branch.
            assert!(wrap_angle(n.heading - heading).abs() < 1e-9, "{k}");
            k += 1;
        }
        assert!(close(t.progress(), f64::from(k - 1) * 0.01, 1e-6));
    }
}

//! `[track]`: the painted line.

use serde::{Deserialize, Serialize};

use crate::geometry::path::{PathError, PathShape, Route};

/// Shape of the line path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackShape {
    /// A circle of `radius` around `center`, travelled counter-clockwise.
    Circle,
    /// Any line: SVG path data in `path` (m in {G}), followed along `route`.
    Path,
}

/// `[track]`: the painted line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Track {
    /// Path shape.
    pub shape: TrackShape,
    /// Circle centre in {G}, m (`shape = "circle"`).
    pub center: [f64; 2],
    /// R: circle radius, m. With `shape = "path"` it is the radius of the controller's and
    /// estimator's model (the SMC of eqs (14)-(19), the known-radius fit, the sensor arc of
    /// Assumption 3), not a property of the line.
    pub radius: f64,
    /// Width of the painted band, m.
    pub line_width: f64,
    /// `shape = "path"`: SVG path data, coordinates in m in {G} (x east, y north; an arc's
    /// sweep flag 1 turns counter-clockwise). Several subpaths (several `M`) make forks and
    /// crossings; all are painted.
    pub path: String,
    /// `shape = "path"`: the subpaths the robot follows, in order (0-based, as written in
    /// `path`); consecutive ones must join. Empty (the default): all subpaths in order.
    pub route: Vec<usize>,
    /// `shape = "path"`: whether the route is a loop (its end joins its start; distance
    /// along it wraps and laps are counted).
    pub closed: bool,
}

impl Default for Track {
    fn default() -> Self {
        Self {
            shape: TrackShape::Circle,
            center: [2.0, 2.0],
            radius: 1.0,
            line_width: 0.02,
            path: String::new(),
            route: Vec::new(),
            closed: true,
        }
    }
}

impl Track {
    /// The parsed `path` (`shape = "path"` only).
    pub fn shape(&self) -> Option<Result<PathShape, PathError>> {
        (self.shape == TrackShape::Path).then(|| PathShape::parse(&self.path))
    }

    /// The route the true errors are measured along: the circle as two exact half arcs
    /// (s = 0 at its lowest point, see [`Route::circle`]) or the path's `route`.
    pub fn route(&self) -> Result<Route, PathError> {
        match self.shape {
            TrackShape::Circle => Ok(Route::circle(self.center, self.radius)),
            TrackShape::Path => {
                Route::new(&PathShape::parse(&self.path)?, &self.route, self.closed)
            }
        }
    }
}

/// Range checks of `[track]`'s path keys: the path parses (the position in the string where
/// it does not), the route joins up.
pub(crate) fn check_path(v: &mut super::Validator, t: &Track) {
    if t.shape != TrackShape::Path {
        if !t.path.is_empty() {
            v.fail("track.path", "is only read with track.shape = \"path\"");
        }
        if !t.route.is_empty() {
            v.fail(
                "track.route",
                "is only read with track.shape = \"path\" (a circle is one loop)",
            );
        }
        if !t.closed {
            v.fail(
                "track.closed",
                "is only read with track.shape = \"path\" (a circle is always closed)",
            );
        }
        return;
    }
    let shape = match PathShape::parse(&t.path) {
        Ok(s) => s,
        Err(e) => {
            v.fail("track.path", &e.to_string());
            return;
        }
    };
    let finite = shape.pieces().all(|p| {
        let (lo, hi) = p.bbox();
        lo.iter().chain(&hi).all(|x| x.is_finite() && x.abs() < 1e4)
    });
    if !finite {
        v.fail(
            "track.path",
            "coordinates must be finite and within 10 km of the origin",
        );
        return;
    }
    if let Err(e) = Route::new(&shape, &t.route, t.closed) {
        let key = if e.reason.starts_with("a closed route") {
            "track.closed"
        } else {
            "track.route"
        };
        v.fail(key, &e.to_string());
    }
}

/// Places the `[[floor.barcodes]]` given by `at_s` on the track's route (their `center` and
/// absolute `yaw_deg`; see [`super::FloorBarcode::at_s`]). Refuses a code that gives both
/// `center` and `at_s`, or a non-finite `at_s`. A track whose route does not build is left to
/// the range checks.
pub(crate) fn place_barcodes(sc: &mut super::Scenario) -> Result<(), super::InvalidKey> {
    if sc.floor.barcodes.iter().all(|b| b.at_s.is_none()) {
        return Ok(());
    }
    let Ok(route) = sc.track.route() else {
        return Ok(());
    };
    for (i, b) in sc.floor.barcodes.iter_mut().enumerate() {
        let Some(s) = b.at_s else {
            continue;
        };
        let key = format!("floor.barcodes[{i}].at_s");
        if !s.is_finite() {
            return Err(super::InvalidKey::new(
                &key,
                "must be a finite number of metres along the route",
            ));
        }
        if b.center != [0.0, 0.0] {
            return Err(super::InvalidKey::new(
                &key,
                "give either center or at_s, not both",
            ));
        }
        if !route.closed() && !(0.0..=route.length()).contains(&s) {
            return Err(super::InvalidKey::new(
                &key,
                format!(
                    "must lie on the open route: 0..{} m, its length (got {} m)",
                    super::error::num(route.length()),
                    super::error::num(s)
                ),
            ));
        }
        let (p, heading, _) = route.at(s);
        b.center = p;
        b.yaw_deg += heading.to_degrees() - 90.0;
        b.at_s = None;
    }
    Ok(())
}

/// A path must lie on the floor: every piece inside [0, floor.size] (not checked for a
/// user's floor picture, whose extent is its own).
pub(crate) fn check_path_on_floor(v: &mut super::Validator, t: &Track, floor: &super::Floor) {
    if floor.image.is_some() {
        return;
    }
    let Some(Ok(shape)) = t.shape() else {
        return;
    };
    for p in shape.pieces() {
        let (lo, hi) = p.bbox();
        if lo[0] < 0.0 || lo[1] < 0.0 || hi[0] > floor.size[0] || hi[1] > floor.size[1] {
            v.fail(
                "track.path",
                &format!(
                    "leaves the floor: a piece reaches from ({:.3}, {:.3}) to ({:.3}, {:.3}) m, \
                     outside floor.size = [{}, {}] m; enlarge floor.size or move the path",
                    lo[0], lo[1], hi[0], hi[1], floor.size[0], floor.size[1]
                ),
            );
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Scenario;

    fn refusal(toml: &str) -> String {
        let err = Scenario::parse(toml, "t.toml", &[]).unwrap_err();
        err.to_string()
    }

    #[test]
    fn a_path_track_parses_and_routes() {
        let sc = Scenario::parse(
            "[track]\nshape = \"path\"\npath = \"M 1 1 H 3 V 3 H 1 Z\"\n",
            "t.toml",
            &[],
        )
        .unwrap();
        assert_eq!(sc.track.route().unwrap().length(), 8.0);
    }

    /// The path's keys on a circle track would be ignored: refused, naming the key.
    #[test]
    fn route_and_closed_on_a_circle_are_refused() {
        let e = refusal("[track]\nroute = [0, 0]\n");
        assert!(
            e.contains("track.route") && e.contains("only read with"),
            "{e}"
        );
        let e = refusal("[track]\nclosed = false\n");
        assert!(
            e.contains("track.closed") && e.contains("only read with"),
            "{e}"
        );
    }

    /// A path that makes more pieces than the painter and the route searches are sized for
    /// is refused where it passes the limit (curves count their chords), and so is a route
    /// that takes a subpath so many times that it would hold more.
    #[test]
    fn paths_and_routes_of_too_many_pieces_are_refused_with_their_key() {
        use crate::geometry::path::MAX_PIECES;
        let track = |path: &str, more: &str| {
            format!(
                "[floor]\nsize = [6.0, 6.0]\n[track]\nshape = \"path\"\npath = \"{path}\"\n{more}"
            )
        };
        // Exactly the limit is taken; one more is not.
        let zig = |n: usize| {
            let mut p = String::from("M 1 1");
            for k in 0..n {
                p.push_str(if k % 2 == 0 { " h.001" } else { " h-.001" });
            }
            p
        };
        let sc = Scenario::parse(&track(&zig(MAX_PIECES), "closed = false\n"), "t.toml", &[])
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(sc.track.route().unwrap().pieces().len(), MAX_PIECES);
        let e = refusal(&track(&zig(MAX_PIECES + 1), "closed = false\n"));
        assert!(e.contains("t.toml") && e.contains("track.path"), "{e}");
        assert!(e.contains("more than 500000 pieces"), "{e}");
        // Twelve curves whose control points lie 10 km away flatten to 100,000 chords each.
        let e = refusal(&track(
            &"M 1 1 Q 9999 9999 3 1 ".repeat(12),
            "closed = false\n",
        ));
        assert!(
            e.contains("track.path") && e.contains("more than 500000 pieces"),
            "{e}"
        );
        // A route taking a 4-piece loop 125,001 times.
        let route = vec!["0"; MAX_PIECES / 4 + 1].join(",");
        let e = refusal(&track(
            "M 1 1 H 3 V 3 H 1 Z",
            &format!("route = [{route}]\n"),
        ));
        assert!(e.contains("t.toml") && e.contains("track.route"), "{e}");
        assert!(
            e.contains("route[125000] = 0") && e.contains("500000"),
            "{e}"
        );
    }

    #[test]
    fn bad_paths_name_the_file_key_and_position() {
        let e = refusal("[track]\nshape = \"path\"\npath = \"M 1 1 L 3 1 X 2\"\n");
        assert!(e.contains("t.toml"), "{e}");
        assert!(e.contains("track.path"), "{e}");
        assert!(e.contains("at character 13"), "{e}");
        assert!(e.contains("M L H V C S Q T A Z"), "{e}");
        let e =
            refusal("[track]\nshape = \"path\"\npath = \"M 1 1 H 3 M 5 5 H 6\"\nclosed = false\n");
        assert!(e.contains("track.route") && e.contains("must join"), "{e}");
        let e = refusal("[track]\nshape = \"path\"\npath = \"M 1 1 H 3\"\n");
        assert!(e.contains("track.closed"), "{e}");
        let e = refusal(
            "[track]\nshape = \"path\"\npath = \"M 1 1 H 3\"\nclosed = false\nroute = [1]\n",
        );
        assert!(
            e.contains("track.route") && e.contains("names no subpath"),
            "{e}"
        );
        // Line faults on a path: by distance or by point, never by angle; exactly one place.
        let path = "[track]\nshape = \"path\"\npath = \"M 1 1 H 3 V 3 H 1 Z\"\n";
        let gap =
            |place: &str| format!("{path}[[faults]]\nkind = \"line_gap\"\n{place}length = 0.2\n");
        for ok in ["at_s = 1.5\n", "at = [2.0, 0.9]\n"] {
            Scenario::parse(&gap(ok), "t.toml", &[]).unwrap_or_else(|e| panic!("{e}"));
        }
        let e = refusal(&gap("at_deg = 90.0\n"));
        assert!(e.contains("faults[0].at_deg") && e.contains("at_s"), "{e}");
        let e = refusal(&gap("at_s = 1.0\nat = [1.0, 1.0]\n"));
        assert!(e.contains("exactly one"), "{e}");
        let e = refusal(&gap(""));
        assert!(e.contains("exactly one"), "{e}");
        let e = refusal("[track]\nshape = \"path\"\npath = \"M 1 1 H 5 V 3 H 1 Z\"\n");
        assert!(
            e.contains("track.path") && e.contains("leaves the floor"),
            "{e}"
        );
        // Barcodes along the route: on the line at s, read across it by a robot on the route.
        let sc = Scenario::parse(
            &format!("{path}[[floor.barcodes]]\nat_s = 2.5\ncode = 3\n"),
            "t.toml",
            &[],
        )
        .unwrap();
        let b = &sc.floor.barcodes[0];
        assert_eq!((b.center, b.at_s), ([3.0, 1.5], None));
        assert!((b.yaw_deg - 0.0).abs() < 1e-12, "{}", b.yaw_deg);
        let e = refusal(&format!(
            "{path}[[floor.barcodes]]\nat_s = 2.5\ncenter = [1.0, 1.0]\ncode = 3\n"
        ));
        assert!(
            e.contains("floor.barcodes[0].at_s") && e.contains("not both"),
            "{e}"
        );
        let e = refusal("[track]\npath = \"M 1 1 H 3\"\n");
        assert!(e.contains("track.path") && e.contains("shape"), "{e}");
    }

    #[test]
    fn far_curve_control_points_and_flat_arcs_are_refused() {
        let path = |d: &str| format!("[track]\nshape = \"path\"\npath = \"{d}\"\nclosed = false\n");
        // 1e15 was refused and 1e300 drew the chord in silence: both are refused now.
        for d in [
            "M 1 1 Q 1e300 1e300 3 1",
            "M 1 1 Q 1e15 1e15 3 1",
            "M 1 1 C 1 1 2e4 1 3 1",
        ] {
            let e = refusal(&path(d));
            assert!(
                e.contains("track.path") && e.contains("must be within 10000 m"),
                "{d}: {e}"
            );
        }
        let e = refusal(&path("M 1 1 A 1e300 1e300 0 0 1 3 1"));
        assert!(
            e.contains("track.path") && e.contains("arc radii must be at most 1000000 m"),
            "{e}"
        );
        assert!(!e.contains("draws nothing"), "{e}");
        // A control point off the floor but near is fine: the curve stays on it.
        Scenario::parse(&path("M 1 1 Q 2 5 3 1"), "t.toml", &[]).unwrap();
        Scenario::parse(&path("M 1 1 A 1e5 1e5 0 0 1 3 1"), "t.toml", &[]).unwrap();
    }

    #[test]
    fn a_barcode_past_the_end_of_an_open_route_is_refused() {
        let open = "[track]\nshape = \"path\"\npath = \"M 1 1 H 3\"\nclosed = false\n";
        let code = |s: &str| format!("{open}[[floor.barcodes]]\nat_s = {s}\ncode = 3\n");
        for s in ["2.5", "-0.1"] {
            let e = refusal(&code(s));
            assert!(
                e.contains("floor.barcodes[0].at_s") && e.contains("0..2 m, its length"),
                "{s}: {e}"
            );
        }
        let sc = Scenario::parse(&code("2.0"), "t.toml", &[]).unwrap();
        assert_eq!(sc.floor.barcodes[0].center, [3.0, 1.0]);
        // On a loop the distance wraps: 8.5 m along a loop of 8 m is 0.5 m along it.
        let closed = "[track]\nshape = \"path\"\npath = \"M 1 1 H 3 V 3 H 1 Z\"\n";
        let sc = Scenario::parse(
            &format!("{closed}[[floor.barcodes]]\nat_s = 8.5\ncode = 3\n"),
            "t.toml",
            &[],
        )
        .unwrap();
        assert_eq!(sc.floor.barcodes[0].center, [1.5, 1.0]);
    }
}

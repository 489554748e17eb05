//! `[[faults]]`: faults injected during a run, each in its own time window.

use serde::{Deserialize, Serialize};

/// Which sensors a fault affects: `1`, `2`, `3` or `"all"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorSel {
    /// One sensor, 1-based as in the paper.
    One(u8),
    /// All three.
    All,
}

impl SensorSel {
    /// Whether the 0-based sensor index `i` is selected.
    pub fn includes(self, i: usize) -> bool {
        match self {
            Self::All => true,
            Self::One(n) => usize::from(n) == i + 1,
        }
    }
}

impl Serialize for SensorSel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::One(n) => s.serialize_u8(*n),
            Self::All => s.serialize_str("all"),
        }
    }
}

impl<'de> Deserialize<'de> for SensorSel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = SensorSel;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a sensor number 1, 2 or 3, or \"all\"")
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<SensorSel, E> {
                if (1..=3).contains(&v) {
                    Ok(SensorSel::One(v as u8))
                } else {
                    Err(E::custom(format!(
                        "sensor {v} does not exist: use 1 (front), 2 (centre), 3 (rear) or \"all\""
                    )))
                }
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<SensorSel, E> {
                self.visit_i64(v.min(i64::MAX as u64) as i64)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<SensorSel, E> {
                match v {
                    "all" => Ok(SensorSel::All),
                    "1" | "2" | "3" => self.visit_i64(v.parse().unwrap_or(0)),
                    _ => Err(E::custom(format!(
                        "`{v}`: use 1 (front), 2 (centre), 3 (rear) or \"all\""
                    ))),
                }
            }
        }
        d.deserialize_any(V)
    }
}

fn all_sensors() -> SensorSel {
    SensorSel::All
}

fn one() -> f64 {
    1.0
}

/// What a fault does. Faults that change what a camera sees are rendered (floor texture
/// edits, overlays in the GPU pass, or pixel noise on the read-back image), so the
/// extractor meets them as it would on a real floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, strum::IntoStaticStr)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
#[strum(serialize_all = "snake_case")]
pub enum FaultKind {
    /// The sensor reports nothing (power loss, cable).
    CameraDead {
        /// Affected sensor(s).
        sensor: SensorSel,
    },
    /// Dirt or tape on the lens: an opaque blob (or a band across the image) covering
    /// `coverage` of the image area.
    LensOcclusion {
        /// Affected sensor(s).
        sensor: SensorSel,
        /// Fraction of the image covered, 0..1.
        coverage: f64,
        /// `blob` (a disc) or `band` (a horizontal stripe).
        #[serde(default)]
        shape: OcclusionShape,
        /// Centre of the blob/band as a fraction of the image (x right, y down).
        #[serde(default = "image_centre")]
        position: [f64; 2],
    },
    /// Paint missing over a stretch of the line (an arc of the circle, or a stretch of a
    /// path's route).
    LineGap {
        /// Centre of the stretch, degrees counter-clockwise from +x around the circle centre
        /// (circle tracks). Give exactly one of `at_deg`, `at_s`, `at`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at_deg: Option<f64>,
        /// Centre of the stretch as a distance along the route, m (any track).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at_s: Option<f64>,
        /// Centre of the stretch as the route point nearest this point in {G}, m (any track).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at: Option<[f64; 2]>,
        /// Length of the stretch along the line, m.
        length: f64,
    },
    /// Worn paint: the line's contrast drops to `contrast` over a stretch of the line.
    LineFade {
        /// Centre of the stretch, degrees counter-clockwise from +x around the circle centre
        /// (circle tracks). Give exactly one of `at_deg`, `at_s`, `at`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at_deg: Option<f64>,
        /// Centre of the stretch as a distance along the route, m (any track).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at_s: Option<f64>,
        /// Centre of the stretch as the route point nearest this point in {G}, m (any track).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at: Option<[f64; 2]>,
        /// Length of the stretch along the line, m.
        length: f64,
        /// Remaining contrast, 0 (gone) .. 1 (intact).
        contrast: f64,
    },
    /// Something lying on the floor (drawn into the floor texture).
    FloorObject {
        /// Centre in {G}, m.
        center: [f64; 2],
        /// Extent (x, y), m.
        size: [f64; 2],
        /// Colour, 8-bit RGB.
        #[serde(default = "object_color")]
        color: [u8; 3],
        /// Height, m: 0 (the default) is paint only; above 0 the object is also a fixed box
        /// obstacle of that height for the whole run (see `[[floor.obstacles]]`).
        #[serde(default)]
        height: f64,
    },
    /// Gaussian pixel noise, a gain (exposure) change and motion blur on the images.
    CameraNoise {
        /// Affected sensor(s).
        #[serde(default = "all_sensors")]
        sensor: SensorSel,
        /// Standard deviation of the pixel noise, 8-bit units.
        #[serde(default)]
        sigma: f64,
        /// Gain applied to the pixel values (1 = unchanged).
        #[serde(default = "one")]
        gain: f64,
        /// Motion blur length along the image y axis, pixels (0 = none).
        #[serde(default)]
        blur: f64,
    },
    /// A bright spot (reflection of a lamp) on the image.
    Glare {
        /// Affected sensor(s).
        #[serde(default = "all_sensors")]
        sensor: SensorSel,
        /// Centre as a fraction of the image (x right, y down).
        #[serde(default = "image_centre")]
        position: [f64; 2],
        /// Radius as a fraction of the image width.
        radius: f64,
        /// Peak brightness added, 0..1 of full scale.
        #[serde(default = "one")]
        strength: f64,
    },
    /// The room light changes: every camera's image is scaled by `level`.
    LightLevel {
        /// Brightness factor (1 = nominal, 0.3 = dim, 1.5 = bright).
        level: f64,
    },
    /// A dark blotch (dirt, a shoe print) on a floor barcode: a disc of the line colour
    /// centred on the code, covering `coverage` of its bar field's area (drawn into the floor
    /// texture).
    BarcodeSmudge {
        /// Which code: 0-based index into `floor.barcodes`.
        barcode: usize,
        /// Fraction of the bar field's area covered, 0..1.
        coverage: f64,
    },
}

/// Where along the line a `line_gap` / `line_fade` sits, from its `at_deg`, `at_s` or `at`:
/// the distance along the track's route, m. `at_deg` on a circle is the angle around the
/// centre (the circle's route starts at -90 degrees, see `geometry::path::Route::circle`).
pub fn line_place_s(
    track: &super::Track,
    route: &crate::geometry::path::Route,
    at_deg: Option<f64>,
    at_s: Option<f64>,
    at: Option<[f64; 2]>,
) -> f64 {
    match (at_deg, at_s, at) {
        (Some(d), _, _) => track.radius * (d.to_radians() + std::f64::consts::FRAC_PI_2),
        (_, Some(s), _) => s,
        (_, _, Some(p)) => route.nearest(p).s,
        _ => 0.0,
    }
}

/// Range checks of a line fault's place (`faults[i]` = `k`): exactly one of `at_deg`,
/// `at_s`, `at`; `at_deg` only on a circle.
pub(crate) fn check_line_place(
    v: &mut super::Validator,
    k: &str,
    track: &super::Track,
    at_deg: Option<f64>,
    at_s: Option<f64>,
    at: Option<[f64; 2]>,
) {
    let given =
        usize::from(at_deg.is_some()) + usize::from(at_s.is_some()) + usize::from(at.is_some());
    if given != 1 {
        v.fail(
            &format!("{k}.at_deg"),
            "give exactly one of at_deg (degrees around a circle), at_s (m along the route)              or at = [x, y] (m in {G})",
        );
        return;
    }
    if let Some(d) = at_deg {
        v.finite(&format!("{k}.at_deg"), d);
        if track.shape != super::TrackShape::Circle {
            v.fail(
                &format!("{k}.at_deg"),
                "is an angle around a circle track; on a path use at_s or at",
            );
        }
    }
    if let Some(s) = at_s {
        v.finite(&format!("{k}.at_s"), s);
    }
    if let Some(p) = at {
        v.finite(&format!("{k}.at"), p[0]);
        v.finite(&format!("{k}.at"), p[1]);
    }
}

fn image_centre() -> [f64; 2] {
    [0.5, 0.5]
}

fn object_color() -> [u8; 3] {
    [60, 40, 30]
}

/// Shape of a lens occlusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum OcclusionShape {
    /// A disc.
    #[default]
    Blob,
    /// A horizontal band across the whole image width.
    Band,
}

/// `[[faults]]`: a fault and its time window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// What it does.
    #[serde(flatten)]
    pub kind: FaultKind,
    /// Start of the window, s (default: the start of the run).
    #[serde(default)]
    pub from: f64,
    /// End of the window, s (default: the end of the run).
    #[serde(default)]
    pub to: Option<f64>,
}

impl Fault {
    /// The `kind` name as written in scenario files.
    pub fn name(&self) -> &'static str {
        (&self.kind).into()
    }
}

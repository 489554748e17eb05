//! `[floor]`: size, friction zones and texture.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Shape of a friction zone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZoneShape {
    /// Axis-aligned rectangle of `size` (x, y) around `center`.
    Rect,
    /// Disc of diameter `size[0]` around `center`.
    Disc,
}

/// `[[floor.zones]]`: a patch of floor with its own friction coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    /// Patch shape.
    pub shape: ZoneShape,
    /// Centre in {G}, m.
    pub center: [f64; 2],
    /// Rect: (x, y) extent, m; disc: `[diameter]` or `[diameter, diameter]`, m.
    pub size: Vec<f64>,
    /// Friction coefficient inside the patch.
    pub mu: f64,
    /// Rolling-resistance coefficient inside the patch (default: the floor's).
    #[serde(default)]
    pub rolling_resistance: Option<f64>,
}

/// `[floor]`: size, friction, texture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Floor {
    /// Floor extent from (0, 0) in {G}, m.
    pub size: [f64; 2],
    /// Friction coefficient of the floor outside any zone.
    pub mu: f64,
    /// Friction zones; a later zone wins where zones overlap.
    pub zones: Vec<Zone>,
    /// A user's PNG as the floor texture (path relative to the scenario file).
    pub image: Option<PathBuf>,
    /// Metres per pixel of `image`.
    pub scale: Option<f64>,
    /// Floor colour, 8-bit RGB.
    pub color: [u8; 3],
    /// Line colour, 8-bit RGB.
    pub line_color: [u8; 3],
    /// Rolling-resistance coefficient of the driving wheels on the floor: a drag of
    /// rolling_resistance * N against each wheel's rolling (rapier plant).
    pub rolling_resistance: f64,
    /// Solid obstacles on the floor (rapier plant; drawn by the renderer).
    pub obstacles: Vec<super::Obstacle>,
    /// Pixy2 line-mode barcodes painted on the floor (see [`FloorBarcode`]).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub barcodes: Vec<FloorBarcode>,
}

impl Default for Floor {
    fn default() -> Self {
        Self {
            size: [4.0, 4.0],
            mu: 0.8,
            zones: Vec::new(),
            image: None,
            scale: None,
            color: [200, 200, 195],
            line_color: [30, 30, 30],
            rolling_resistance: 0.0,
            obstacles: Vec::new(),
            barcodes: Vec::new(),
        }
    }
}

/// Smallest printed barcode size, m (a 1 mm unit: one floor texel).
pub const MIN_BARCODE_SIZE: f64 = 0.011;
/// Largest printed barcode size, m.
pub const MAX_BARCODE_SIZE: f64 = 2.0;

fn default_barcode_size() -> f64 {
    crate::vision::barcode::DEFAULT_SIZE_M
}

/// `[[floor.barcodes]]`: a Pixy2 line-mode barcode printed on the floor, in the line colour on
/// a quiet zone of floor colour, to the geometry of `vision::barcode` (a 1-unit start bar,
/// 4 bits of 2 units, an 11-unit field; 6 units of quiet zone each side along the reading
/// direction, 1 unit above and below the bars).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorBarcode {
    /// Centre of the code in {G}, m (default [0, 0]; set by `at_s` when that is given).
    #[serde(default)]
    pub center: [f64; 2],
    /// Value, 0..=15.
    pub code: i64,
    /// Reading direction (from the start bar across the bars), degrees counter-clockwise from
    /// +x of {G}. A Pixy2 reads left to right in its image, whose +x is the robot's right: a
    /// robot heading `theta` reads a code of `yaw_deg = theta - 90` (bars along its heading).
    #[serde(default)]
    pub yaw_deg: f64,
    /// Length of the bar field across the bars (11 units), m; the bars are as long. Default
    /// [`crate::vision::barcode::DEFAULT_SIZE_M`] (0.08 m).
    #[serde(default = "default_barcode_size")]
    pub size: f64,
    /// In place of `center`: the code sits on the track's route `at_s` m from its start, and
    /// `yaw_deg` is then relative to the reading direction of a robot driving the route there
    /// (route heading - 90 degrees). Resolved when the scenario is loaded (into `center` and
    /// an absolute `yaw_deg`), so it never appears in a loaded scenario.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_s: Option<f64>,
}

impl FloorBarcode {
    /// The code's value as the decoder reports it (valid after the scenario's range checks).
    pub fn value(&self) -> u8 {
        self.code.clamp(0, 15) as u8
    }
}

/// Range checks of `floor.barcodes` and of the `barcode_smudge` faults that point at them;
/// the first failure as (key, message).
pub(crate) fn check_barcodes(
    floor: &Floor,
    faults: &[super::Fault],
) -> Result<(), (String, String)> {
    for (i, b) in floor.barcodes.iter().enumerate() {
        let k = format!("floor.barcodes[{i}]");
        for (j, c) in b.center.iter().enumerate() {
            if !(c.is_finite() && (0.0..=floor.size[j]).contains(c)) {
                return Err((
                    format!("{k}.center"),
                    format!(
                        "must lie on the floor: 0..{} m in {} (got {c})",
                        floor.size[j],
                        ["x", "y"][j]
                    ),
                ));
            }
        }
        if !(0..=15).contains(&b.code) {
            return Err((
                format!("{k}.code"),
                format!("must be a Pixy2 barcode value 0..15 (got {})", b.code),
            ));
        }
        if !(b.yaw_deg.is_finite() && b.yaw_deg.abs() <= 360.0) {
            return Err((
                format!("{k}.yaw_deg"),
                format!(
                    "must be a finite angle within -360..360 degrees (got {})",
                    b.yaw_deg
                ),
            ));
        }
        if !(b.size.is_finite() && (MIN_BARCODE_SIZE..=MAX_BARCODE_SIZE).contains(&b.size)) {
            return Err((
                format!("{k}.size"),
                format!(
                    "must be {MIN_BARCODE_SIZE}..{MAX_BARCODE_SIZE} m, the printed bar field's \
                     length (got {})",
                    b.size
                ),
            ));
        }
        // The bar field (`size` square, turned by `yaw_deg`) lies wholly on the floor: a code
        // whose centre is near an edge would be painted in part, or mostly not at all.
        let yaw = b.yaw_deg.to_radians();
        let half = 0.5 * b.size * (yaw.cos().abs() + yaw.sin().abs());
        if half.is_finite() {
            for (j, c) in b.center.iter().enumerate() {
                if *c - half < 0.0 || *c + half > floor.size[j] {
                    return Err((
                        format!("{k}.center"),
                        format!(
                            "puts the code partly off the floor: its bar field reaches {:.3}..{:.3} m \
                             in {}, outside 0..{} m (floor.size)",
                            c - half,
                            c + half,
                            ["x", "y"][j],
                            floor.size[j]
                        ),
                    ));
                }
            }
        }
    }
    for (i, f) in faults.iter().enumerate() {
        if let super::FaultKind::BarcodeSmudge { barcode, .. } = f.kind {
            if barcode >= floor.barcodes.len() {
                return Err((
                    format!("faults[{i}].barcode"),
                    format!(
                        "names floor.barcodes[{barcode}], but the scenario has {} barcode(s) \
                         (0-based index)",
                        floor.barcodes.len()
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::config::Scenario;

    fn err(toml: &str) -> String {
        // `parse` runs the range checks too.
        Scenario::parse(toml, "t.toml", &[])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    }

    #[test]
    fn a_barcode_parses_with_its_defaults() {
        let sc = Scenario::parse(
            "[[floor.barcodes]]\ncenter = [1.0, 2.0]\ncode = 7\n",
            "t.toml",
            &[],
        )
        .unwrap();
        let b = &sc.floor.barcodes[0];
        assert_eq!((b.center, b.value(), b.yaw_deg), ([1.0, 2.0], 7, 0.0));
        assert_eq!(b.size, crate::vision::barcode::DEFAULT_SIZE_M);
        assert!(sc.validate().is_ok());
    }

    #[test]
    fn bad_barcodes_name_the_key() {
        let cases = [
            (
                "center = [1.0, 2.0]\ncode = 16",
                "floor.barcodes[0].code",
                "0..15",
            ),
            (
                "center = [1.0, 2.0]\ncode = -1",
                "floor.barcodes[0].code",
                "0..15",
            ),
            (
                "center = [5.0, 2.0]\ncode = 1",
                "floor.barcodes[0].center",
                "on the floor",
            ),
            (
                "center = [1.0, 2.0]\ncode = 1\nsize = 0.001",
                "floor.barcodes[0].size",
                "0.011",
            ),
            (
                "center = [1.0, 2.0]\ncode = 1\nsize = 9.0",
                "floor.barcodes[0].size",
                "2 m",
            ),
            (
                "center = [1.0, 2.0]\ncode = 1\nyaw_deg = 1e9",
                "floor.barcodes[0].yaw_deg",
                "-360..360",
            ),
            (
                "center = [1.0, 2.0]\ncode = 1\ncolour = 3",
                "colour",
                "unknown field",
            ),
        ];
        for (body, key, allowed) in cases {
            let e = err(&format!("[[floor.barcodes]]\n{body}\n"));
            assert!(e.contains(key) && e.contains(allowed), "{body}: {e}");
            assert!(e.starts_with("t.toml"), "{e}");
        }
    }

    #[test]
    fn a_barcode_partly_off_the_floor_is_refused() {
        // Default floor 4 x 4 m, default bar field 0.08 m: its centre must be 0.04 m in.
        for c in ["[0.01, 2.0]", "[2.0, 3.99]", "[4.0, 2.0]"] {
            let e = err(&format!("[[floor.barcodes]]\ncenter = {c}\ncode = 1\n"));
            assert!(
                e.contains("floor.barcodes[0].center") && e.contains("partly off the floor"),
                "{c}: {e}"
            );
        }
        // Turned by 45 degrees it reaches 0.0566 m from its centre.
        let turned =
            |x: f64| format!("[[floor.barcodes]]\ncenter = [{x}, 2.0]\ncode = 1\nyaw_deg = 45\n");
        assert!(err(&turned(0.05)).contains("partly off the floor"));
        assert_eq!(err(&turned(0.06)), "");
        assert_eq!(
            err("[[floor.barcodes]]\ncenter = [0.04, 3.96]\ncode = 1\n"),
            ""
        );
    }

    #[test]
    fn a_smudge_must_name_an_existing_barcode() {
        let base = "[[floor.barcodes]]\ncenter = [1.0, 2.0]\ncode = 3\n";
        let smudge = |i: usize, c: f64| {
            format!("{base}[[faults]]\nkind = \"barcode_smudge\"\nbarcode = {i}\ncoverage = {c}\n")
        };
        assert_eq!(err(&smudge(0, 0.3)), "");
        let e = err(&smudge(1, 0.3));
        assert!(
            e.contains("faults[0].barcode") && e.contains("1 barcode(s)"),
            "{e}"
        );
        let e = err(&smudge(0, 1.5));
        assert!(
            e.contains("faults[0].coverage") && e.contains("0..1"),
            "{e}"
        );
    }
}

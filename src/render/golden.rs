//! Golden frames: compare rendered images with reference PNGs under a stated tolerance.
//!
//! A pixel *differs* when any of its four channels differs by more than
//! [`Tolerance::channel_threshold`] (0..255); a comparison passes when the fraction of
//! differing pixels is at most [`Tolerance::max_fraction`] and the sizes match. A missing golden
//! is a failure, never a silent pass. On failure `NAME-actual.png` (what was rendered) and,
//! when the sizes match, `NAME-diff.png` (differences in red over a dimmed grey copy of the
//! golden) are written beside `NAME.png`; on a pass, stale ones are removed.
//! Goldens are rewritten only on request ([`GoldenMode::Update`], which
//! [`GoldenMode::from_env`] picks when `UPDATE_GOLDEN=1`).

use std::path::{Path, PathBuf};

use image::{Rgba, RgbaImage};
use serde::Serialize;

use super::RenderError;

/// Environment variable that switches [`GoldenMode::from_env`] to [`GoldenMode::Update`].
pub const UPDATE_ENV: &str = "UPDATE_GOLDEN";

/// How close an image must be to its golden.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tolerance {
    /// Largest per-channel difference (0..255) that still counts as equal.
    pub channel_threshold: u8,
    /// Largest fraction (0..1) of pixels allowed to differ by more than the threshold.
    pub max_fraction: f64,
}

impl Default for Tolerance {
    /// 4/255 per channel on at most 0.2 % of the pixels. Lavapipe is byte-exact run to run and
    /// Vulkan vs GL on llvmpipe differ by at most 1/255 on < 0.1 % of pixels, so this passes
    /// across software adapters (measured: at most 2/255 except single edge pixels); moving
    /// the robot by one Pixy2 pixel (1.6 mm) changes about 2 % of a view's pixels by up to
    /// 130/255, ten times the allowed fraction, so it fails.
    fn default() -> Self {
        Self {
            channel_threshold: 4,
            max_fraction: 0.002,
        }
    }
}

/// The result of one comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Status {
    /// Within tolerance.
    Pass,
    /// Out of tolerance (or a different size).
    Fail,
    /// No golden file: a failure.
    Missing,
    /// The golden was (re)written from the actual image.
    Updated,
}

/// What a comparison found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The image's name (the golden is `NAME.png`).
    pub name: String,
    /// Pass, fail, missing or updated.
    pub status: Status,
    /// Largest per-channel difference seen, 0..255 (0 when missing or of another size).
    pub max_diff: u8,
    /// Pixels differing by more than the threshold.
    pub differing_pixels: u64,
    /// Pixels compared.
    pub total_pixels: u64,
    /// `differing_pixels / total_pixels`.
    pub fraction: f64,
    /// Golden size (x, y) if it was read.
    pub golden_size: Option<[u32; 2]>,
    /// Actual size (x, y).
    pub actual_size: [u32; 2],
    /// The golden's path.
    pub golden: PathBuf,
    /// Where the actual image was written, on failure.
    pub actual_path: Option<PathBuf>,
    /// Where the difference image was written, on failure with equal sizes.
    pub diff_path: Option<PathBuf>,
}

impl Outcome {
    /// True for [`Status::Pass`] and [`Status::Updated`].
    pub fn passed(&self) -> bool {
        matches!(self.status, Status::Pass | Status::Updated)
    }

    /// One line for logs and test failures.
    pub fn summary(&self) -> String {
        if self.status == Status::Missing {
            let mut s = format!(
                "{}: Missing: golden {} does not exist (write it with `pixytrack frames \
                 update`, or {UPDATE_ENV}=1 in the tests)",
                self.name,
                self.golden.display()
            );
            if let Some(p) = &self.actual_path {
                s.push_str(&format!("; actual: {}", p.display()));
            }
            return s;
        }
        let other_size = self.golden_size.filter(|g| *g != self.actual_size);
        if let (Some(g), Status::Fail) = (other_size, &self.status) {
            let mut s = format!(
                "{}: Fail: the frame is {} x {} px but the golden {} x {} px (no pixel compared)",
                self.name, self.actual_size[0], self.actual_size[1], g[0], g[1]
            );
            if let Some(p) = &self.actual_path {
                s.push_str(&format!("; actual: {}", p.display()));
            }
            return s;
        }
        let mut s = format!(
            "{}: {:?}: max diff {}/255, {} of {} pixels ({:.4} %) beyond threshold",
            self.name,
            self.status,
            self.max_diff,
            self.differing_pixels,
            self.total_pixels,
            100.0 * self.fraction
        );
        if let Some(p) = &self.actual_path {
            s.push_str(&format!("; actual: {}", p.display()));
        }
        if let Some(p) = &self.diff_path {
            s.push_str(&format!("; diff: {}", p.display()));
        }
        s
    }
}

/// Check against goldens, or rewrite them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum GoldenMode {
    /// Compare; never write a golden.
    Check,
    /// Write every golden from the actual image.
    Update,
}

impl GoldenMode {
    /// [`GoldenMode::Update`] when `UPDATE_GOLDEN=1`, else [`GoldenMode::Check`].
    pub fn from_env() -> Self {
        match std::env::var(UPDATE_ENV) {
            Ok(v) if v.trim() == "1" => Self::Update,
            _ => Self::Check,
        }
    }
}

fn sibling(golden: &Path, suffix: &str) -> PathBuf {
    let stem = golden
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "golden".to_string());
    golden.with_file_name(format!("{stem}-{suffix}.png"))
}

fn name_of(golden: &Path) -> String {
    golden
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn save(img: &RgbaImage, path: &Path) -> Result<(), RenderError> {
    if let Some(dir) = path.parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| RenderError::Golden {
                path: dir.to_path_buf(),
                reason: e.to_string(),
            })?;
        }
    }
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| RenderError::Golden {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
}

fn remove_stale(path: &Path) -> Result<(), RenderError> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(RenderError::Golden {
            path: path.to_path_buf(),
            reason: e.to_string(),
        }),
    }
}

/// Per-pixel statistics of `a` against `b` (same size): (max diff, differing pixels, diff image).
fn diff_images(a: &RgbaImage, b: &RgbaImage, threshold: u8) -> (u8, u64, RgbaImage) {
    let (w, h) = a.dimensions();
    let mut max_diff = 0u8;
    let mut differing = 0u64;
    let mut vis = RgbaImage::new(w, h);
    for ((pa, pb), pv) in a.pixels().zip(b.pixels()).zip(vis.pixels_mut()) {
        let d =
            pa.0.iter()
                .zip(pb.0.iter())
                .map(|(x, y)| x.abs_diff(*y))
                .max()
                .unwrap_or(0);
        max_diff = max_diff.max(d);
        let grey = ((u16::from(pb.0[0]) + u16::from(pb.0[1]) + u16::from(pb.0[2])) / 3 / 3) as u8;
        *pv = if d > threshold {
            differing += 1;
            Rgba([255, 0, 0, 255])
        } else if d > 0 {
            Rgba([grey.saturating_add(100), grey, grey, 255])
        } else {
            Rgba([grey, grey, grey, 255])
        };
    }
    (max_diff, differing, vis)
}

/// Compares `actual` with the PNG at `golden` under `tol`. Writes `NAME-actual.png` and
/// `NAME-diff.png` beside the golden on failure (the actual image also when the golden is
/// missing) and removes stale ones on a pass. Errors only on I/O or decoding problems.
pub fn compare(actual: &RgbaImage, golden: &Path, tol: &Tolerance) -> Result<Outcome, RenderError> {
    let (aw, ah) = actual.dimensions();
    let mut out = Outcome {
        name: name_of(golden),
        status: Status::Fail,
        max_diff: 0,
        differing_pixels: 0,
        total_pixels: u64::from(aw) * u64::from(ah),
        fraction: 0.0,
        golden_size: None,
        actual_size: [aw, ah],
        golden: golden.to_path_buf(),
        actual_path: None,
        diff_path: None,
    };
    let actual_path = sibling(golden, "actual");
    let diff_path = sibling(golden, "diff");
    if !golden.exists() {
        out.status = Status::Missing;
        save(actual, &actual_path)?;
        out.actual_path = Some(actual_path);
        return Ok(out);
    }
    let expected = image::open(golden)
        .map_err(|e| RenderError::Golden {
            path: golden.to_path_buf(),
            reason: e.to_string(),
        })?
        .to_rgba8();
    let (gw, gh) = expected.dimensions();
    out.golden_size = Some([gw, gh]);
    if (gw, gh) != (aw, ah) {
        out.differing_pixels = out.total_pixels;
        out.fraction = 1.0;
        save(actual, &actual_path)?;
        remove_stale(&diff_path)?;
        out.actual_path = Some(actual_path);
        return Ok(out);
    }
    let (max_diff, differing, vis) = diff_images(actual, &expected, tol.channel_threshold);
    out.max_diff = max_diff;
    out.differing_pixels = differing;
    out.fraction = if out.total_pixels == 0 {
        0.0
    } else {
        differing as f64 / out.total_pixels as f64
    };
    if out.fraction <= tol.max_fraction {
        out.status = Status::Pass;
        remove_stale(&actual_path)?;
        remove_stale(&diff_path)?;
    } else {
        save(actual, &actual_path)?;
        save(&vis, &diff_path)?;
        out.actual_path = Some(actual_path);
        out.diff_path = Some(diff_path);
    }
    Ok(out)
}

/// Writes `actual` as the golden at `golden` (creating folders) and removes stale
/// `-actual`/`-diff` files.
pub fn update(actual: &RgbaImage, golden: &Path) -> Result<Outcome, RenderError> {
    save(actual, golden)?;
    remove_stale(&sibling(golden, "actual"))?;
    remove_stale(&sibling(golden, "diff"))?;
    let (w, h) = actual.dimensions();
    Ok(Outcome {
        name: name_of(golden),
        status: Status::Updated,
        max_diff: 0,
        differing_pixels: 0,
        total_pixels: u64::from(w) * u64::from(h),
        fraction: 0.0,
        golden_size: Some([w, h]),
        actual_size: [w, h],
        golden: golden.to_path_buf(),
        actual_path: None,
        diff_path: None,
    })
}

/// A name usable as a file stem: letters, digits, `-`, `_`, `.`, not starting with `.`.
fn check_name(name: &str) -> Result<(), RenderError> {
    let ok = !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if ok {
        Ok(())
    } else {
        Err(RenderError::InvalidInput(format!(
            "golden image name {name:?} must be letters, digits, '-', '_' or '.'"
        )))
    }
}

/// Checks (or, in [`GoldenMode::Update`], rewrites) each named image against `DIR/NAME.png`
/// and returns one outcome per image, in order. All images are processed even when some fail.
pub fn check_set(
    images: &[(&str, &RgbaImage)],
    dir: &Path,
    tol: &Tolerance,
    mode: GoldenMode,
) -> Result<Vec<Outcome>, RenderError> {
    images
        .iter()
        .map(|(name, img)| {
            check_name(name)?;
            let path = dir.join(format!("{name}.png"));
            match mode {
                GoldenMode::Check => compare(img, &path, tol),
                GoldenMode::Update => update(img, &path),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| Rgba([(x * 7) as u8, (y * 5) as u8, 128, 255]))
    }

    #[test]
    fn missing_golden_fails_and_writes_actual() {
        let dir = tempfile::tempdir().unwrap();
        let img = gradient(20, 10);
        let out = compare(&img, &dir.path().join("a.png"), &Tolerance::default()).unwrap();
        assert_eq!(out.status, Status::Missing);
        assert!(!out.passed());
        assert!(dir.path().join("a-actual.png").exists());
        assert!(out.summary().contains("UPDATE_GOLDEN=1"));
    }

    #[test]
    fn tolerance_is_applied_per_channel_and_fraction() {
        let dir = tempfile::tempdir().unwrap();
        let golden = dir.path().join("g.png");
        let img = gradient(100, 10); // 1000 pixels
        update(&img, &golden).unwrap();
        assert_eq!(
            compare(&img, &golden, &Tolerance::default())
                .unwrap()
                .status,
            Status::Pass
        );

        // Two pixels off by 10: 0.2 % -> passes at the default 0.2 %, max diff reported.
        let mut two = img.clone();
        two.get_pixel_mut(3, 3).0[0] += 10;
        two.get_pixel_mut(4, 3).0[1] += 10;
        let out = compare(&two, &golden, &Tolerance::default()).unwrap();
        assert_eq!(
            (out.status.clone(), out.max_diff, out.differing_pixels),
            (Status::Pass, 10, 2)
        );

        // Three pixels: 0.3 % -> fails, and writes actual and diff.
        let mut three = two.clone();
        three.get_pixel_mut(5, 3).0[2] = 0;
        let out = compare(&three, &golden, &Tolerance::default()).unwrap();
        assert_eq!(out.status, Status::Fail);
        assert_eq!(out.max_diff, 128);
        assert!(dir.path().join("g-actual.png").exists());
        let diff = image::open(dir.path().join("g-diff.png"))
            .unwrap()
            .to_rgba8();
        assert_eq!(diff.get_pixel(5, 3).0, [255, 0, 0, 255]);
        assert_ne!(diff.get_pixel(6, 3).0, [255, 0, 0, 255]);

        // Differences at or under the threshold do not count.
        let mut small = img.clone();
        for p in small.pixels_mut() {
            p.0[0] = p.0[0].saturating_add(4);
        }
        let out = compare(&small, &golden, &Tolerance::default()).unwrap();
        assert_eq!(out.status, Status::Pass);
        assert_eq!(out.max_diff, 4);
        // A pass clears stale failure files.
        assert!(!dir.path().join("g-actual.png").exists());
        assert!(!dir.path().join("g-diff.png").exists());
    }

    #[test]
    fn size_mismatch_fails() {
        let dir = tempfile::tempdir().unwrap();
        let golden = dir.path().join("s.png");
        update(&gradient(10, 10), &golden).unwrap();
        let out = compare(&gradient(10, 11), &golden, &Tolerance::default()).unwrap();
        assert_eq!(out.status, Status::Fail);
        let s = out.summary();
        assert!(
            s.contains("the frame is 10 x 11 px but the golden 10 x 10 px")
                && !s.contains("max diff"),
            "{s}"
        );
    }

    #[test]
    fn check_set_updates_then_checks() {
        let dir = tempfile::tempdir().unwrap();
        let a = gradient(8, 8);
        let b = gradient(9, 4);
        let set = [("one", &a), ("two", &b)];
        let up = check_set(&set, dir.path(), &Tolerance::default(), GoldenMode::Update).unwrap();
        assert!(up.iter().all(|o| o.status == Status::Updated));
        let chk = check_set(&set, dir.path(), &Tolerance::default(), GoldenMode::Check).unwrap();
        assert!(chk.iter().all(|o| o.status == Status::Pass), "{chk:?}");
        let swapped = [("one", &b)];
        let chk = check_set(
            &swapped,
            dir.path(),
            &Tolerance::default(),
            GoldenMode::Check,
        )
        .unwrap();
        assert_eq!(chk[0].status, Status::Fail);
        assert!(check_set(
            &[("../x", &a)],
            dir.path(),
            &Tolerance::default(),
            GoldenMode::Check
        )
        .is_err());
    }
}

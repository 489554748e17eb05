//! Synthetic camera views (draw-then-detect tests, benchmarks, examples): anti-aliased dark or
//! light strokes on a uniform floor with seeded Gaussian noise, as RGBA bytes.
//!
//! Coordinates are image pixels of the view: x to the right, y down, (0, 0) the top-left
//! corner of the top-left pixel; pixel (i, j) covers [i, i+1) x [j, j+1).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::pixy2;

/// Supersamples per pixel per axis for coverage.
const SUPERSAMPLE: usize = 4;

/// One painted stroke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stroke {
    /// A straight band of `width` pixels around the segment a-b (round caps).
    Segment {
        /// Start, pixels.
        a: [f64; 2],
        /// End, pixels.
        b: [f64; 2],
        /// Full width, pixels.
        width: f64,
    },
    /// A band of `width` pixels around the full circle of `radius` about `centre`.
    Circle {
        /// Centre, pixels.
        centre: [f64; 2],
        /// Radius of the band's centre line, pixels.
        radius: f64,
        /// Full width, pixels.
        width: f64,
    },
}

impl Stroke {
    fn contains(&self, p: [f64; 2]) -> bool {
        match *self {
            Stroke::Segment { a, b, width } => {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let len2 = dx * dx + dy * dy;
                let t = if len2 > 0.0 {
                    (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
                qx * qx + qy * qy <= width * width / 4.0
            }
            Stroke::Circle {
                centre,
                radius,
                width,
            } => {
                let r = (p[0] - centre[0]).hypot(p[1] - centre[1]);
                (r - radius).abs() <= width / 2.0
            }
        }
    }
}

/// A view to draw: size, floor and paint values (8-bit), noise and its seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Floor value (0..=255).
    pub floor: f64,
    /// Paint value of the strokes (0..=255).
    pub paint: f64,
    /// Standard deviation of additive Gaussian noise (8-bit units), 0 for none.
    pub noise_sigma: f64,
    /// Seed of the noise stream.
    pub seed: u64,
    /// The strokes.
    pub strokes: Vec<Stroke>,
}

impl Default for Scene {
    fn default() -> Self {
        Self {
            width: pixy2::FRAME_WIDTH,
            height: pixy2::FRAME_HEIGHT,
            floor: 200.0,
            paint: 40.0,
            noise_sigma: 0.0,
            seed: 0,
            strokes: Vec::new(),
        }
    }
}

impl Scene {
    /// Renders the scene as RGBA bytes (gray: r = g = b, alpha 255), row-major.
    pub fn render_rgba(&self) -> Vec<u8> {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut out = vec![255u8; w * h * 4];
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let noise = Normal::new(0.0, self.noise_sigma.max(0.0)).ok();
        let n2 = (SUPERSAMPLE * SUPERSAMPLE) as f64;
        for y in 0..h {
            for x in 0..w {
                let mut hits = 0usize;
                for sy in 0..SUPERSAMPLE {
                    for sx in 0..SUPERSAMPLE {
                        let p = [
                            x as f64 + (sx as f64 + 0.5) / SUPERSAMPLE as f64,
                            y as f64 + (sy as f64 + 0.5) / SUPERSAMPLE as f64,
                        ];
                        if self.strokes.iter().any(|s| s.contains(p)) {
                            hits += 1;
                        }
                    }
                }
                let cover = hits as f64 / n2;
                let mut v = self.floor + (self.paint - self.floor) * cover;
                if let Some(n) = &noise {
                    if self.noise_sigma > 0.0 {
                        v += n.sample(&mut rng);
                    }
                }
                let v = v.round().clamp(0.0, 255.0) as u8;
                let o = (y * w + x) * 4;
                out[o] = v;
                out[o + 1] = v;
                out[o + 2] = v;
            }
        }
        out
    }
}

/// The part of the infinite line through `p` with direction `dir` inside the rectangle
/// [0, w] x [0, h], as (entry, exit) points ordered along `dir`; `None` if it misses.
pub fn clip_line(p: [f64; 2], dir: [f64; 2], w: f64, h: f64) -> Option<([f64; 2], [f64; 2])> {
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for (pi, di, hi) in [(p[0], dir[0], w), (p[1], dir[1], h)] {
        if di.abs() < 1e-12 {
            if pi < 0.0 || pi > hi {
                return None;
            }
            continue;
        }
        let (a, b) = ((0.0 - pi) / di, (hi - pi) / di);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 < t1).then(|| {
        (
            [p[0] + t0 * dir[0], p[1] + t0 * dir[1]],
            [p[0] + t1 * dir[0], p[1] + t1 * dir[1]],
        )
    })
}

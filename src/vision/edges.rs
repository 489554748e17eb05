//! Stage A and B: edge scans of the working image and line crossings marked on the grid.

use super::image::{WorkingImage, WORK_HEIGHT, WORK_WIDTH};
use super::params::PixyParams;
use super::{GRID_HEIGHT, GRID_WIDTH};

/// Grid flag: a horizontal scan (along a row) crossed a line in this cell.
pub(crate) const FLAG_H: u8 = 0x01;
/// Grid flag: a vertical scan (down a column) crossed a line in this cell.
pub(crate) const FLAG_V: u8 = 0x02;

/// Working columns between two vertical scans (firmware frame_m0.c, vScan: columns 0, 4, 8,
/// ...).
const VSCAN_STEP: usize = 4;
/// Samples skipped after a horizontal edge is emitted (frame_m0.c, hScan: the scan resumes
/// three samples after the edge).
const EDGE_SKIP: usize = 3;

/// The edge-detector settings derived from [`PixyParams`], clamped to safe ranges.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EdgeSettings {
    /// Edge distance d (working columns), 1..=32.
    pub d: usize,
    /// Threshold T (8-bit units).
    pub t: i32,
    /// Hysteresis h = 3T/5.
    pub h: i32,
    /// Exclusive minimum crossing width (working columns).
    pub min_w: u32,
    /// Exclusive maximum crossing width (working columns).
    pub max_w: u32,
    /// White line on dark floor.
    pub white: bool,
}

impl EdgeSettings {
    pub fn new(p: &PixyParams) -> Self {
        let t = p.edge_threshold.min(255) as i32;
        Self {
            d: (p.edge_distance as usize).clamp(1, 32),
            t,
            h: 3 * t / 5,
            min_w: p.min_line_width,
            max_w: p.max_line_width,
            white: p.white_line,
        }
    }

    fn width_ok(&self, w: u32) -> bool {
        self.min_w < w && w < self.max_w
    }
}

/// One emitted edge of a row scan: working column and polarity (`true` = getting brighter).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Edge {
    pub col: u16,
    pub rising: bool,
}

/// Scans one working row as the firmware's horizontal edge detector does (firmware
/// frame_m0.c, function hScan) and appends its edges.
///
/// `g(i) = I[i+d] - I[i]` for `i < 636 - d`. Looking for an edge, `g <= -T` emits a falling
/// edge at `i` and `g >= T` a rising one; the scan then resumes [`EDGE_SKIP`] samples later
/// inside that edge, which lasts while `|g| >= h` (same sign). The sample where an edge ends
/// is not itself tested for a new edge: the next edge (of either sign) can be found one
/// sample later at the earliest. So in a falling-then-rising pair the rising edge comes one
/// sample after the first sample where `g >= T`, when that sample also ended the falling edge.
pub(crate) fn scan_row(row: &[u8], s: &EdgeSettings, out: &mut Vec<Edge>) {
    out.clear();
    if row.len() <= s.d {
        return;
    }
    let n = row.len() - s.d;
    let (near, far) = (&row[..n], &row[s.d..]);
    // 0: looking for an edge, -1: inside a falling edge, 1: inside a rising edge.
    let mut state = 0i8;
    let mut i = 0usize;
    while i < n {
        if state == 0 {
            // Looking for an edge, a sample with |g| < T only moves on: skip whole blocks
            // whose largest |g| stays below T (most of a row), then find the sample.
            i = next_strong(near, far, i, s.t);
            if i >= n {
                break;
            }
        }
        let g = i32::from(far[i]) - i32::from(near[i]);
        match state {
            0 if g <= -s.t || g >= s.t => {
                let rising = g >= s.t;
                out.push(Edge {
                    col: i as u16,
                    rising,
                });
                state = if rising { 1 } else { -1 };
                i += EDGE_SKIP;
            }
            -1 if g > -s.h => {
                state = 0;
                i += 1;
            }
            1 if g < s.h => {
                state = 0;
                i += 1;
            }
            _ => i += 1,
        }
    }
}

/// Samples compared at once when skipping a row's flat stretches.
const BLOCK: usize = 32;

/// The largest `|a[k] - b[k]|` of two blocks of [`BLOCK`] samples (vectorised).
#[inline]
fn block_max_diff(a: &[u8], b: &[u8]) -> u8 {
    let a: &[u8; BLOCK] = a.try_into().expect("a block");
    let b: &[u8; BLOCK] = b.try_into().expect("a block");
    a.iter().zip(b).fold(0u8, |m, (x, y)| m.max(x.abs_diff(*y)))
}

/// The first `j >= i` with `|far[j] - near[j]| >= t`, or `near.len()` if there is none.
/// `far` and `near` have the same length up to `near.len()` (`far` may be longer).
#[inline]
fn next_strong(near: &[u8], far: &[u8], mut i: usize, t: i32) -> usize {
    let n = near.len();
    while i + BLOCK <= n {
        if i32::from(block_max_diff(&near[i..i + BLOCK], &far[i..i + BLOCK])) >= t {
            break;
        }
        i += BLOCK;
    }
    while i < n && i32::from(near[i].abs_diff(far[i])) < t {
        i += 1;
    }
    i
}

/// Marks one horizontal crossing of stored row `y` on the grid, as the firmware does
/// (firmware line.cpp, line_hLine): cell x = ((col_open + col_close) / 2 + d) / 8 at grid
/// row y / 2. A crossing centred in the last half cell (x = 79) lands, as on the camera, in
/// the first cell of the next grid row (dropped below the last row).
fn mark_h(grid: &mut [u8], y: usize, a: Edge, b: Edge, s: &EdgeSettings) {
    let width = u32::from(b.col - a.col);
    if !s.width_ok(width) {
        return;
    }
    let gx = ((usize::from(a.col) + usize::from(b.col)) / 2 + s.d) / 8;
    let idx = (y / 2) * GRID_WIDTH + gx;
    if let Some(c) = grid.get_mut(idx) {
        *c |= FLAG_H;
    }
}

/// Runs both edge detectors on the image and returns the 79 x 52 grid of H/V flags
/// (row-major), as the camera's grab and the line program's edge handlers do.
///
/// Per stored row, in the firmware's order (frame_m0.c grabM0R3; line.cpp line_processMain):
/// the horizontal scan of the row ([`scan_row`]), its consecutive opening-closing edge pairs
/// marked as crossings (line.cpp, line_hLine); then, from row `k = (d + 5) / 4` on, the
/// vertical scan of every 4th column from column 0 (`g = I[r][c] - I[r-k][c]`, no
/// hysteresis; frame_m0.c, vScan), where each column remembers the row of its latest opening
/// edge and the next closing edge marks a crossing of width `4 (r - r_open)` at cell
/// (c / 8, (r - width / 8) / 2) (line.cpp, line_vLine). Both width tests are strict.
///
/// The per-row edge list is where the firmware also looks for barcodes (line.cpp,
/// line_processMain calls detectCodes on each row's edges just before line_hLine).
pub(crate) fn detect(img: &WorkingImage, s: &EdgeSettings) -> Vec<u8> {
    detect_with(img, s, |_, _| {})
}

/// [`detect`], handing each working row's horizontal edge list to `on_row(row, edges)` before
/// its crossings are marked (the barcode hook: firmware `line_process` calls `detectCodes`
/// on each row's edges before `line_hLine`).
pub(crate) fn detect_with(
    img: &WorkingImage,
    s: &EdgeSettings,
    mut on_row: impl FnMut(usize, &[Edge]),
) -> Vec<u8> {
    let mut grid = vec![0u8; GRID_WIDTH * GRID_HEIGHT];
    let mut edges = Vec::with_capacity(64);
    // The edge that opens a line crossing: falling (getting darker) for a dark line.
    let opening_rising = s.white;
    let k = (s.d + 5) / 4;
    // Row (+ 1) of each scanned column's latest opening edge; 0 = none.
    let mut vstate = [0usize; WORK_WIDTH / VSCAN_STEP];
    for y in 0..WORK_HEIGHT {
        scan_row(img.row(y), s, &mut edges);
        on_row(y, &edges); // barcode hook
        for pair in edges.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if a.rising == opening_rising && b.rising != opening_rising {
                mark_h(&mut grid, y, a, b, s);
            }
        }
        if y < k {
            continue;
        }
        let (now, before) = (img.row(y), img.row(y - k));
        // Only a column with |g| >= T changes anything: blocks of columns whose largest |g|
        // (over every column of the block, scanned or not) stays below T are skipped.
        let mut c0 = 0;
        while c0 < WORK_WIDTH {
            let c1 = (c0 + BLOCK).min(WORK_WIDTH);
            if c1 - c0 == BLOCK && i32::from(block_max_diff(&now[c0..c1], &before[c0..c1])) < s.t {
                c0 = c1;
                continue;
            }
            for c in (c0..c1).step_by(VSCAN_STEP) {
                let v = c / VSCAN_STEP;
                let g = i32::from(now[c]) - i32::from(before[c]);
                let (opening, closing) = if s.white {
                    (g >= s.t, g <= -s.t)
                } else {
                    (g <= -s.t, g >= s.t)
                };
                if opening {
                    vstate[v] = y + 1;
                } else if closing && vstate[v] != 0 {
                    let width = ((y - (vstate[v] - 1)) * 4) as u32;
                    if s.width_ok(width) {
                        let gy = (y - (width as usize >> 3)) >> 1;
                        let idx = gy * GRID_WIDTH + (v >> 1);
                        if let Some(cell) = grid.get_mut(idx) {
                            *cell |= FLAG_V;
                        }
                    }
                    vstate[v] = 0;
                }
            }
            c0 = c1;
        }
    }
    grid
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The plain sample-by-sample scan (the firmware's hScan as first written here), kept
    /// as the reference of the block-skipping [`scan_row`].
    fn scan_row_plain(row: &[u8], s: &EdgeSettings, out: &mut Vec<Edge>) {
        out.clear();
        if row.len() <= s.d {
            return;
        }
        let n = row.len() - s.d;
        let mut state = 0i8;
        let mut i = 0usize;
        while i < n {
            let g = i32::from(row[i + s.d]) - i32::from(row[i]);
            match state {
                0 if g <= -s.t || g >= s.t => {
                    let rising = g >= s.t;
                    out.push(Edge {
                        col: i as u16,
                        rising,
                    });
                    state = if rising { 1 } else { -1 };
                    i += EDGE_SKIP;
                }
                -1 if g > -s.h => {
                    state = 0;
                    i += 1;
                }
                1 if g < s.h => {
                    state = 0;
                    i += 1;
                }
                _ => i += 1,
            }
        }
    }

    /// Rows of flat runs with noise: steps of every size, slow ramps, single spikes.
    fn row_strategy() -> impl Strategy<Value = Vec<u8>> {
        (
            prop::collection::vec((1usize..80, any::<u8>(), 0u8..12), 1..40),
            any::<u64>(),
        )
            .prop_map(|(runs, seed)| {
                let mut row = Vec::with_capacity(WORK_WIDTH);
                let mut x = seed | 1;
                'outer: for (len, level, noise) in runs.iter().cycle() {
                    for _ in 0..*len {
                        x ^= x << 13;
                        x ^= x >> 7;
                        x ^= x << 17;
                        let jitter = if *noise == 0 {
                            0
                        } else {
                            (x % (2 * u64::from(*noise) + 1)) as i32 - i32::from(*noise)
                        };
                        row.push((i32::from(*level) + jitter).clamp(0, 255) as u8);
                        if row.len() == WORK_WIDTH {
                            break 'outer;
                        }
                    }
                }
                row
            })
    }

    /// The plain column-by-column detector, kept as the reference of [`detect`].
    fn detect_plain(img: &WorkingImage, s: &EdgeSettings) -> Vec<u8> {
        let mut grid = vec![0u8; GRID_WIDTH * GRID_HEIGHT];
        let mut edges = Vec::new();
        let opening_rising = s.white;
        let k = (s.d + 5) / 4;
        let pix = img.pixels();
        let mut vstate = [0usize; WORK_WIDTH / VSCAN_STEP];
        for y in 0..WORK_HEIGHT {
            scan_row_plain(img.row(y), s, &mut edges);
            for pair in edges.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                if a.rising == opening_rising && b.rising != opening_rising {
                    mark_h(&mut grid, y, a, b, s);
                }
            }
            if y < k {
                continue;
            }
            for (v, c) in (0..WORK_WIDTH).step_by(VSCAN_STEP).enumerate() {
                let g =
                    i32::from(pix[y * WORK_WIDTH + c]) - i32::from(pix[(y - k) * WORK_WIDTH + c]);
                let (opening, closing) = if s.white {
                    (g >= s.t, g <= -s.t)
                } else {
                    (g <= -s.t, g >= s.t)
                };
                if opening {
                    vstate[v] = y + 1;
                } else if closing && vstate[v] != 0 {
                    let width = ((y - (vstate[v] - 1)) * 4) as u32;
                    if s.width_ok(width) {
                        let gy = (y - (width as usize >> 3)) >> 1;
                        if let Some(cell) = grid.get_mut(gy * GRID_WIDTH + (v >> 1)) {
                            *cell |= FLAG_V;
                        }
                    }
                    vstate[v] = 0;
                }
            }
        }
        grid
    }

    /// Images of random dark and bright rectangles on a noisy floor.
    fn image_strategy() -> impl Strategy<Value = WorkingImage> {
        (
            prop::collection::vec(
                (
                    0usize..636,
                    0usize..104,
                    1usize..120,
                    1usize..40,
                    any::<u8>(),
                ),
                0..12,
            ),
            any::<u8>(),
            0u64..16,
            any::<u64>(),
        )
            .prop_map(|(rects, floor, noise, seed)| {
                let mut x = seed | 1;
                let mut p = vec![floor; WORK_WIDTH * WORK_HEIGHT];
                for (x0, y0, w, h, v) in rects {
                    for y in y0..(y0 + h).min(WORK_HEIGHT) {
                        p[y * WORK_WIDTH + x0..y * WORK_WIDTH + (x0 + w).min(WORK_WIDTH)].fill(v);
                    }
                }
                if noise > 0 {
                    for q in &mut p {
                        x ^= x << 13;
                        x ^= x >> 7;
                        x ^= x << 17;
                        let j = (x % (2 * noise + 1)) as i32 - noise as i32;
                        *q = (i32::from(*q) + j).clamp(0, 255) as u8;
                    }
                }
                WorkingImage::from_working_pixels(p).unwrap()
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn block_skipping_detector_equals_the_plain_detector(
            img in image_strategy(),
            t in 0u32..120,
            d in 1u32..12,
            white in any::<bool>(),
        ) {
            let p = PixyParams {
                edge_threshold: t,
                edge_distance: d,
                white_line: white,
                ..PixyParams::default()
            };
            let s = EdgeSettings::new(&p);
            prop_assert_eq!(detect(&img, &s), detect_plain(&img, &s));
        }
    }

    proptest! {
        #[test]
        fn block_skipping_scan_equals_the_plain_scan(
            row in row_strategy(),
            t in 0u32..120,
            d in 1u32..40,
            white in any::<bool>(),
        ) {
            let p = PixyParams {
                edge_threshold: t,
                edge_distance: d,
                white_line: white,
                ..PixyParams::default()
            };
            let s = EdgeSettings::new(&p);
            let (mut fast, mut plain) = (Vec::new(), Vec::new());
            scan_row(&row, &s, &mut fast);
            scan_row_plain(&row, &s, &mut plain);
            prop_assert_eq!(fast, plain);
        }
    }

    fn settings() -> EdgeSettings {
        EdgeSettings::new(&PixyParams::default())
    }

    #[test]
    fn a_dark_bar_gives_one_falling_then_one_rising_edge() {
        let mut row = vec![200u8; WORK_WIDTH];
        row[300..320].fill(40);
        let mut e = Vec::new();
        scan_row(&row, &settings(), &mut e);
        assert_eq!(
            e,
            vec![
                Edge {
                    col: 296,
                    rising: false
                },
                Edge {
                    col: 316,
                    rising: true
                }
            ]
        );
    }

    #[test]
    fn hysteresis_keeps_a_slow_ramp_as_one_edge() {
        // A ramp of 10 per column: g = 40 for a long stretch, one edge only.
        let row: Vec<u8> = (0..WORK_WIDTH)
            .map(|i| (200i32 - 10 * (i as i32 - 100).clamp(0, 16)) as u8)
            .collect();
        let mut e = Vec::new();
        scan_row(&row, &settings(), &mut e);
        assert_eq!(e.len(), 1, "{e:?}");
        assert!(!e[0].rising);
    }

    #[test]
    fn weak_steps_give_no_edges() {
        let mut row = vec![200u8; WORK_WIDTH];
        row[300..320].fill(170); // contrast 30 < T = 35
        let mut e = Vec::new();
        scan_row(&row, &settings(), &mut e);
        assert!(e.is_empty());
    }

    fn image_with(f: impl Fn(usize, usize) -> u8) -> WorkingImage {
        let mut p = vec![0u8; WORK_WIDTH * WORK_HEIGHT];
        for y in 0..WORK_HEIGHT {
            for x in 0..WORK_WIDTH {
                p[y * WORK_WIDTH + x] = f(x, y);
            }
        }
        WorkingImage::from_working_pixels(p).unwrap()
    }

    #[test]
    fn vertical_dark_bar_flags_its_centre_cell_in_every_row() {
        // Columns 300..320 dark: centre 310 -> cell 38.
        let img = image_with(|x, _| if (300..320).contains(&x) { 40 } else { 200 });
        let g = detect(&img, &settings());
        for gy in 0..GRID_HEIGHT {
            for gx in 0..GRID_WIDTH {
                let f = g[gy * GRID_WIDTH + gx];
                assert_eq!(f, if gx == 38 { FLAG_H } else { 0 }, "cell {gx},{gy}");
            }
        }
    }

    #[test]
    fn horizontal_dark_bar_flags_vertical_nodes_at_its_centre_row() {
        // Rows 50..56 dark: the latest opening edge is row 51 (I[51] - I[49]), the closing
        // one row 56, width 20 -> cell row (56 - 20 / 8) / 2 = 27 (firmware line_vLine).
        // The last scanned column (632) maps to x = 79, which lands in the next grid row's
        // first cell, as on the camera. Too wide for horizontal crossings.
        let img = image_with(|_, y| if (50..56).contains(&y) { 40 } else { 200 });
        let g = detect(&img, &settings());
        for gy in 0..GRID_HEIGHT {
            for gx in 0..GRID_WIDTH {
                let f = g[gy * GRID_WIDTH + gx];
                let want = gy == 27 || (gy, gx) == (28, 0);
                assert_eq!(f, if want { FLAG_V } else { 0 }, "cell {gx},{gy}");
            }
        }
    }

    #[test]
    fn rising_edge_right_after_a_falling_one_comes_one_sample_later() {
        // A 4-column dark bar: g(300) = +160 both ends the falling edge and crosses T; the
        // firmware leaves the falling state there and finds the rising edge at 301.
        let mut row = vec![200u8; WORK_WIDTH];
        row[300..304].fill(40);
        let mut e = Vec::new();
        scan_row(&row, &settings(), &mut e);
        let cols: Vec<_> = e.iter().map(|e| (e.col, e.rising)).collect();
        assert_eq!(cols, vec![(296, false), (301, true)]);
    }

    #[test]
    fn vertical_scans_start_at_column_zero() {
        // A short dark blob covering only columns 0..4 of rows 40..44: seen by the column-0
        // scan (the firmware scans 0, 4, 8, ...).
        let img = image_with(|x, y| {
            if x < 4 && (40..44).contains(&y) {
                40
            } else {
                200
            }
        });
        let g = detect(&img, &settings());
        assert_ne!(
            g[21 * GRID_WIDTH] & FLAG_V,
            0,
            "{:?}",
            &g[20 * GRID_WIDTH..23 * GRID_WIDTH]
        );
    }

    #[test]
    fn width_limits_are_strict() {
        let img = image_with(|x, _| if (300..320).contains(&x) { 40 } else { 200 });
        let mut p = PixyParams {
            max_line_width: 20,
            ..PixyParams::default()
        };
        assert!(detect(&img, &EdgeSettings::new(&p)).iter().all(|&f| f == 0));
        p.max_line_width = 21;
        assert!(detect(&img, &EdgeSettings::new(&p)).iter().any(|&f| f != 0));
        p.min_line_width = 20;
        assert!(detect(&img, &EdgeSettings::new(&p)).iter().all(|&f| f == 0));
    }

    #[test]
    fn white_mode_swaps_polarity() {
        let img = image_with(|x, _| if (300..320).contains(&x) { 200 } else { 40 });
        assert!(detect(&img, &settings()).iter().all(|&f| f == 0));
        let p = PixyParams {
            white_line: true,
            ..PixyParams::default()
        };
        let g = detect(&img, &EdgeSettings::new(&p));
        assert_eq!(g[10 * GRID_WIDTH + 38], FLAG_H);
    }
}

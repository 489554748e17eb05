//! Stage C: tracing flagged grid cells into polylines ("lines"), cut into 12-point segments.

use super::{GRID_HEIGHT, GRID_WIDTH};

/// Points per segment (including the joint shared with the next segment).
pub(crate) const SEGMENT_POINTS: usize = 12;
/// A segment whose mean signed deviation from its chord reaches this (cells) is split.
pub(crate) const FIT_ERROR: f32 = 0.9;
/// Consecutive segments turning by more than this (degrees) end the line at the joint.
pub(crate) const JOINT_ANGLE_DEG: f32 = 45.0;
/// Most lines per frame.
pub(crate) const MAX_LINES: usize = 127;
/// Most segments per frame.
pub(crate) const MAX_SEGMENTS: usize = 256;
/// Most cells prepended to a trace by walking back from its start.
const MAX_START_EXTENSION: usize = 6;
/// Sideways drift (cells over the last 5 moves) from which a trace may not turn back.
const REVERSE_TREND: i16 = 2;
/// Cells marked visited on each side of a closed segment, perpendicular to its dominant axis.
const SIDE_CELLS: i32 = 2;

/// A grid cell, x then y (grid units).
pub(crate) type Cell = [i16; 2];

/// One traced line: its points in trace order. `points[0]` is the trace start (p0, usually the
/// lower end) and the last point is the end of the last segment (p1).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TracedLine {
    pub points: Vec<Cell>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Vertical,
    Left,
    Right,
}

const N: (i16, i16) = (0, -1);
const NW: (i16, i16) = (-1, -1);
const NE: (i16, i16) = (1, -1);
const W: (i16, i16) = (-1, 0);
const SW: (i16, i16) = (-1, 1);
const E: (i16, i16) = (1, 0);
const SE: (i16, i16) = (1, 1);

fn idx(c: Cell) -> usize {
    c[1] as usize * GRID_WIDTH + c[0] as usize
}

fn inside(x: i32, y: i32) -> bool {
    x >= 0 && y >= 0 && (x as usize) < GRID_WIDTH && (y as usize) < GRID_HEIGHT
}

struct Tracer<'a> {
    flags: &'a [u8],
    visited: Vec<bool>,
    labels: Vec<u8>,
    segments: usize,
}

impl Tracer<'_> {
    fn free(&self, c: Cell, o: (i16, i16)) -> Option<Cell> {
        let (x, y) = (i32::from(c[0] + o.0), i32::from(c[1] + o.1));
        if !inside(x, y) {
            return None;
        }
        let n = [x as i16, y as i16];
        (self.flags[idx(n)] != 0 && !self.visited[idx(n)]).then_some(n)
    }

    fn first_free(&self, c: Cell, order: &[(i16, i16)]) -> Option<Cell> {
        order.iter().find_map(|&o| self.free(c, o))
    }

    /// One move from `c`. Vertical mode tries N and the upward diagonals, then the sideways
    /// groups (switching to a horizontal mode); horizontal modes keep going sideways and return
    /// to vertical by stepping N. Never straight down. `trend` (> 0: drifting right) picks
    /// which side is tried first; a clear drift ([`REVERSE_TREND`] or more) forbids turning
    /// back sideways against it (which would run back along the other side of a thick line).
    fn step(&self, c: Cell, mode: Mode, trend: i16) -> Option<(Cell, Mode)> {
        let right_first = trend > 0;
        match mode {
            Mode::Vertical => {
                let up: &[(i16, i16)] = if right_first {
                    &[N, NE, NW]
                } else {
                    &[N, NW, NE]
                };
                if let Some(n) = self.first_free(c, up) {
                    return Some((n, Mode::Vertical));
                }
                let left = (trend < REVERSE_TREND)
                    .then(|| self.first_free(c, &[W, SW]))
                    .flatten()
                    .map(|n| (n, Mode::Left));
                let right = (trend > -REVERSE_TREND)
                    .then(|| self.first_free(c, &[E, SE]))
                    .flatten()
                    .map(|n| (n, Mode::Right));
                if right_first {
                    right.or(left)
                } else {
                    left.or(right)
                }
            }
            Mode::Left => self
                .first_free(c, &[W, NW, SW])
                .map(|n| (n, Mode::Left))
                .or_else(|| self.free(c, N).map(|n| (n, Mode::Vertical))),
            Mode::Right => self
                .first_free(c, &[E, NE, SE])
                .map(|n| (n, Mode::Right))
                .or_else(|| self.free(c, N).map(|n| (n, Mode::Vertical))),
        }
    }

    /// Marks up to [`SIDE_CELLS`] flagged cells on each side of `pts` (perpendicular to the
    /// segment's dominant axis) visited, and records them so they can carry the line's label.
    fn mark_sides(&mut self, pts: &[Cell], steep: bool, marked: &mut Vec<Cell>) {
        for p in pts {
            for s in 1..=SIDE_CELLS {
                for sign in [-1i32, 1] {
                    let (x, y) = if steep {
                        (i32::from(p[0]) + sign * s, i32::from(p[1]))
                    } else {
                        (i32::from(p[0]), i32::from(p[1]) + sign * s)
                    };
                    if !inside(x, y) {
                        continue;
                    }
                    let n = [x as i16, y as i16];
                    if self.flags[idx(n)] != 0 && !self.visited[idx(n)] {
                        self.visited[idx(n)] = true;
                        marked.push(n);
                    }
                }
            }
        }
    }

    /// Traces one line from `start`; `None` if it is too short to keep.
    fn trace_from(&mut self, start: Cell) -> Option<(TracedLine, Vec<Cell>)> {
        let mut points = vec![start];
        self.visited[idx(start)] = true;
        let mut marked = Vec::new();
        let mut mode = Mode::Vertical;
        let mut seg_start = 0usize;
        let mut segs = 0usize;
        let mut prev_dir: Option<[f32; 2]> = None;
        let mut ended = false;
        while self.segments + segs < MAX_SEGMENTS {
            let last = *points.last().unwrap_or(&start);
            let back = points[points.len().saturating_sub(6)];
            let trend = last[0] - back[0];
            let Some((next, m)) = self.step(last, mode, trend) else {
                break;
            };
            self.visited[idx(next)] = true;
            points.push(next);
            mode = m;
            if points.len() - seg_start < SEGMENT_POINTS {
                continue;
            }
            match check_segment(&points[seg_start..], prev_dir) {
                SegmentCheck::Accept { dir, steep } => {
                    let body = points[seg_start..points.len() - 1].to_vec();
                    self.mark_sides(&body, steep, &mut marked);
                    prev_dir = Some(dir);
                    seg_start = points.len() - 1;
                    segs += 1;
                }
                SegmentCheck::EndAt(k) => {
                    self.end_at(&mut points, seg_start + k);
                    if k > 0 {
                        let steep = is_steep(&points[seg_start..]);
                        let body = points[seg_start..].to_vec();
                        self.mark_sides(&body, steep, &mut marked);
                    }
                    ended = true;
                    break;
                }
            }
        }
        // A trace that ran off the end of a thick line may have turned back along its other
        // side: drop trailing moves against the line's overall direction.
        if !ended {
            let first = points[0];
            while points.len() - seg_start > 1 {
                let n = points.len();
                let (a, b) = (points[n - 2], points[n - 1]);
                let along = i32::from(b[0] - a[0]) * i32::from(points[n - 1][0] - first[0])
                    + i32::from(b[1] - a[1]) * i32::from(points[n - 1][1] - first[1]);
                if along >= 0 {
                    break;
                }
                self.visited[idx(b)] = false;
                points.pop();
            }
        }
        // The final partial segment.
        let mut partial = points.len() - seg_start;
        if !ended && partial >= 4 {
            if let SegmentCheck::EndAt(k) = check_segment(&points[seg_start..], prev_dir) {
                self.end_at(&mut points, seg_start + k);
                partial = k + 1;
            }
        }
        if segs == 0 && partial <= 2 {
            return None;
        }
        if partial >= 2 {
            let steep = is_steep(&points[seg_start..]);
            let body = points[seg_start..points.len() - 1].to_vec();
            self.mark_sides(&body, steep, &mut marked);
            segs += 1;
        }
        self.segments += segs;
        self.extend_start(&mut points);
        Some((TracedLine { points }, marked))
    }

    /// Walks back from the trace start, away from the line, over free cells (at most
    /// [`MAX_START_EXTENSION`]). The start is the leftmost free cell of the lowest row, so a
    /// shallow line that leaves its lowest row to the left leaves a few cells of that row to
    /// the right of the start: without this they would form a 1-2 point fragment and be lost.
    fn extend_start(&mut self, points: &mut Vec<Cell>) {
        let n = points.len();
        if n < 2 {
            return;
        }
        let start = points[0];
        let inner = points[(n - 1).min(5)];
        let out = (
            f32::from(start[0] - inner[0]),
            f32::from(start[1] - inner[1]),
        );
        let norm = out.0.hypot(out.1);
        if norm == 0.0 {
            return;
        }
        let mut cur = start;
        let mut added = Vec::new();
        for _ in 0..MAX_START_EXTENSION {
            let mut best: Option<(Cell, f32)> = None;
            for o in [N, NW, NE, W, SW, E, SE, (0, 1)] {
                let Some(c) = self.free(cur, o) else { continue };
                let dot = (f32::from(o.0) * out.0 + f32::from(o.1) * out.1)
                    / (norm * f32::from(o.0).hypot(f32::from(o.1)));
                // Within 45 degrees of the outward direction.
                if dot > 0.7 && best.is_none_or(|b| dot > b.1) {
                    best = Some((c, dot));
                }
            }
            let Some((c, _)) = best else { break };
            self.visited[idx(c)] = true;
            added.push(c);
            cur = c;
        }
        if !added.is_empty() {
            added.reverse();
            added.extend_from_slice(points);
            *points = added;
        }
    }

    /// Ends the line at point `keep`, releasing the points after it for later traces.
    fn end_at(&mut self, points: &mut Vec<Cell>, keep: usize) {
        for p in &points[keep + 1..] {
            self.visited[idx(*p)] = false;
        }
        points.truncate(keep + 1);
    }
}

enum SegmentCheck {
    Accept {
        dir: [f32; 2],
        steep: bool,
    },
    /// End the line at this point index of the segment.
    EndAt(usize),
}

fn is_steep(pts: &[Cell]) -> bool {
    let (a, b) = (pts[0], pts[pts.len() - 1]);
    (b[1] - a[1]).abs() >= (b[0] - a[0]).abs()
}

/// Fit and joint test of one segment: the chord from its first to its last point; the mean
/// signed deviation of its points from the chord (in x for a steep chord, in y for a shallow
/// one) must stay below [`FIT_ERROR`] (checked with more than 5 points), else split at the
/// largest deviation; and it must not turn more than [`JOINT_ANGLE_DEG`] from `prev`.
fn check_segment(pts: &[Cell], prev: Option<[f32; 2]>) -> SegmentCheck {
    let (a, b) = (pts[0], pts[pts.len() - 1]);
    let dx = f32::from(b[0] - a[0]);
    let dy = f32::from(b[1] - a[1]);
    let steep = dy.abs() >= dx.abs();
    if pts.len() > 5 && (dx != 0.0 || dy != 0.0) {
        let mut sum = 0.0f32;
        let mut worst = (0usize, 0.0f32);
        for (i, p) in pts.iter().enumerate() {
            let (px, py) = (f32::from(p[0] - a[0]), f32::from(p[1] - a[1]));
            let dev = if steep {
                px - py * dx / dy
            } else {
                py - px * dy / dx
            };
            sum += dev;
            if dev.abs() > worst.1 {
                worst = (i, dev.abs());
            }
        }
        if (sum / pts.len() as f32).abs() >= FIT_ERROR && worst.0 > 0 {
            return SegmentCheck::EndAt(worst.0);
        }
    }
    let len = (dx * dx + dy * dy).sqrt().max(f32::EPSILON);
    let dir = [dx / len, dy / len];
    if let Some(p) = prev {
        let cos = (p[0] * dir[0] + p[1] * dir[1]).clamp(-1.0, 1.0);
        if cos.acos().to_degrees() > JOINT_ANGLE_DEG {
            return SegmentCheck::EndAt(0);
        }
    }
    SegmentCheck::Accept { dir, steep }
}

/// Traces every flagged cell of the 79 x 52 `flags` grid. Start points are taken from the
/// bottom row up, left to right; the scan repeats while cells released by a split remain.
/// Returns the lines and the label grid (line number + 1 per cell, 0 = none).
pub(crate) fn trace_lines(flags: &[u8]) -> (Vec<TracedLine>, Vec<u8>) {
    let mut t = Tracer {
        flags,
        visited: vec![false; GRID_WIDTH * GRID_HEIGHT],
        labels: vec![0u8; GRID_WIDTH * GRID_HEIGHT],
        segments: 0,
    };
    let mut lines: Vec<TracedLine> = Vec::new();
    'scan: loop {
        let mut started = false;
        for y in (0..GRID_HEIGHT).rev() {
            for x in 0..GRID_WIDTH {
                let c = [x as i16, y as i16];
                if flags[idx(c)] == 0 || t.visited[idx(c)] {
                    continue;
                }
                if lines.len() >= MAX_LINES || t.segments >= MAX_SEGMENTS {
                    break 'scan;
                }
                started = true;
                if let Some((line, marked)) = t.trace_from(c) {
                    let label = (lines.len() + 1) as u8;
                    for p in line.points.iter().chain(&marked) {
                        t.labels[idx(*p)] = label;
                    }
                    lines.push(line);
                }
            }
        }
        if !started {
            break;
        }
    }
    (lines, t.labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid_from(cells: &[(i16, i16)]) -> Vec<u8> {
        let mut g = vec![0u8; GRID_WIDTH * GRID_HEIGHT];
        for &(x, y) in cells {
            g[idx([x, y])] = 1;
        }
        g
    }

    #[test]
    fn vertical_column_is_one_line_from_bottom_to_top() {
        let cells: Vec<_> = (0..52).map(|y| (30, y)).collect();
        let (lines, labels) = trace_lines(&grid_from(&cells));
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].points[0], [30, 51]);
        assert_eq!(*lines[0].points.last().unwrap(), [30, 0]);
        assert_eq!(lines[0].points.len(), 52);
        assert!(cells.iter().all(|&(x, y)| labels[idx([x, y])] == 1));
    }

    #[test]
    fn thick_column_gives_one_line() {
        let cells: Vec<_> = (0..52).flat_map(|y| [(30, y), (31, y)]).collect();
        let (lines, _) = trace_lines(&grid_from(&cells));
        assert_eq!(lines.len(), 1, "{lines:?}");
    }

    #[test]
    fn horizontal_row_is_traced_sideways() {
        let cells: Vec<_> = (5..70).map(|x| (x, 20)).collect();
        let (lines, _) = trace_lines(&grid_from(&cells));
        assert_eq!(lines.len(), 1);
        let p = &lines[0].points;
        assert_eq!(p[0], [5, 20]);
        assert_eq!(*p.last().unwrap(), [69, 20]);
    }

    #[test]
    fn diagonal_is_one_line() {
        let cells: Vec<_> = (0..40).map(|i| (10 + i, 45 - i)).collect();
        let (lines, _) = trace_lines(&grid_from(&cells));
        assert_eq!(lines.len(), 1);
        assert_eq!(lines[0].points[0], [10, 45]);
        assert_eq!(*lines[0].points.last().unwrap(), [49, 6]);
    }

    #[test]
    fn right_angle_corner_is_cut_into_two_lines() {
        // Up a column, then right along a row: the fit test splits at the corner.
        let mut cells: Vec<_> = (20..46).map(|y| (30, y)).collect();
        cells.extend((31..70).map(|x| (x, 20)));
        let (lines, _) = trace_lines(&grid_from(&cells));
        assert_eq!(lines.len(), 2, "{lines:?}");
        let ends: Vec<_> = lines
            .iter()
            .map(|l| (l.points[0], *l.points.last().unwrap()))
            .collect();
        // One line ends near the corner, the other starts near it.
        let near = |c: Cell| (c[0] - 30).abs() <= 3 && (c[1] - 20).abs() <= 3;
        assert!(ends.iter().all(|(a, b)| near(*a) || near(*b)), "{ends:?}");
    }

    #[test]
    fn isolated_dots_make_no_lines() {
        let (lines, _) = trace_lines(&grid_from(&[(3, 3), (40, 20), (41, 20), (70, 50)]));
        assert!(lines.is_empty());
    }
}

//! Stage D: intersections. Joins traced lines whose ends meet (or whose end meets the middle
//! of another line) into a graph of lines and intersections, then cleans it up.

use std::collections::BTreeMap;

use super::trace::{Cell, TracedLine};
use super::{GRID_HEIGHT, GRID_WIDTH};

/// Most lines in one intersection cluster.
const MAX_CLUSTER_LINES: usize = 8;
/// Two branches of one intersection closer than this (degrees) are duplicates.
pub(crate) const DUPLICATE_ANGLE_DEG: f32 = 18.0;
/// A sharp 2-line bend this close to the border (cells) is kept as an intersection.
const BORDER_CELLS: f32 = 10.0;
/// A 2-line intersection whose branches are at least this far apart (degrees) is a nearly
/// straight line and is always merged.
const STRAIGHT_BEND_DEG: f32 = 135.0;
/// Most candidate junctions considered per frame (the closest are kept).
const MAX_CANDIDATES: usize = 256;
/// Upper bound on cleanup passes (each pass removes or merges something).
const MAX_PASSES: usize = 256;

/// A line of the graph: endpoints p0, p1 (grid units), the intersection at each end.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GLine {
    pub p: [[f32; 2]; 2],
    pub ends: [Option<usize>; 2],
    pub alive: bool,
}

impl GLine {
    pub fn length(&self) -> f32 {
        dist(self.p[0], self.p[1])
    }
}

/// An intersection: its position (grid units).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GInter {
    pub pos: [f32; 2],
    pub alive: bool,
}

/// The lines and intersections of one frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Graph {
    pub lines: Vec<GLine>,
    pub inters: Vec<GInter>,
}

fn dist2(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    dist2(a, b).sqrt()
}

fn cellf(c: Cell) -> [f32; 2] {
    [f32::from(c[0]), f32::from(c[1])]
}

/// Branch angle in integer-degree convention of the API: from `from` toward `to`, image frame,
/// 0 = toward the top, +90 = left, -90 = right, +-180 = bottom. Degrees.
pub(crate) fn branch_angle(from: [f32; 2], to: [f32; 2]) -> f32 {
    // `0.0 - v` rather than `-v`: no negative zero, so straight down is +180, not -180.
    (0.0 - (to[0] - from[0]))
        .atan2(0.0 - (to[1] - from[1]))
        .to_degrees()
}

/// Absolute difference of two angles in degrees, in 0..=180.
pub(crate) fn angle_diff(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Attach {
    End(usize),
    /// A point index inside the line.
    Mid(usize),
}

#[derive(Debug, Clone)]
struct Candidate {
    a: (usize, Attach),
    b: (usize, Attach),
    pos: [f32; 2],
    d2: f32,
}

#[derive(Debug, Clone)]
struct Cluster {
    sum: [f32; 2],
    count: f32,
    members: Vec<(usize, Attach)>,
    /// Bit per line number (lines are at most 127 a frame).
    lines: u128,
}

impl Cluster {
    fn pos(&self) -> [f32; 2] {
        [self.sum[0] / self.count, self.sum[1] / self.count]
    }
}

fn nearest_point(points: &[Cell], c: [f32; 2]) -> usize {
    let mut best = (0usize, f32::INFINITY);
    for (i, p) in points.iter().enumerate() {
        let d = dist2(cellf(*p), c);
        if d < best.1 {
            best = (i, d);
        }
    }
    best.0
}

/// Candidate junctions: endpoint pairs of different lines within `m` cells, and an endpoint
/// plus a labelled cell of another line found along the four axis directions within `m` cells.
/// Per line pair only the closest candidate is kept.
fn candidates(lines: &[TracedLine], labels: &[u8], m: i32) -> Vec<Candidate> {
    let mut best: BTreeMap<(usize, usize), Candidate> = BTreeMap::new();
    let mut offer = |c: Candidate| {
        let key = (c.a.0.min(c.b.0), c.a.0.max(c.b.0));
        let better = match best.get(&key) {
            None => true,
            Some(old) => c.d2 < old.d2,
        };
        if better {
            best.insert(key, c);
        }
    };
    let ends = |l: &TracedLine| [l.points[0], l.points[l.points.len() - 1]];
    let m2 = (m * m) as f32;
    for i in 0..lines.len() {
        let ei = ends(&lines[i]);
        for (j, lj) in lines.iter().enumerate().skip(i + 1) {
            let ej = ends(lj);
            for (a, pa) in ei.iter().enumerate() {
                for (b, pb) in ej.iter().enumerate() {
                    let d2 = dist2(cellf(*pa), cellf(*pb));
                    if d2 <= m2 {
                        offer(Candidate {
                            a: (i, Attach::End(a)),
                            b: (j, Attach::End(b)),
                            pos: [
                                (f32::from(pa[0]) + f32::from(pb[0])) / 2.0,
                                (f32::from(pa[1]) + f32::from(pb[1])) / 2.0,
                            ],
                            d2,
                        });
                    }
                }
            }
        }
        for (a, pa) in ei.iter().enumerate() {
            for dir in [(1i32, 0i32), (-1, 0), (0, 1), (0, -1)] {
                for s in 1..=m {
                    let (x, y) = (i32::from(pa[0]) + dir.0 * s, i32::from(pa[1]) + dir.1 * s);
                    if x < 0 || y < 0 || x >= GRID_WIDTH as i32 || y >= GRID_HEIGHT as i32 {
                        break;
                    }
                    let label = labels[y as usize * GRID_WIDTH + x as usize];
                    if label == 0 || usize::from(label) - 1 == i {
                        continue;
                    }
                    let j = usize::from(label) - 1;
                    let hit = [x as f32, y as f32];
                    let pj = &lines[j].points;
                    let ej = ends(&lines[j]);
                    let near_end = (0..2)
                        .map(|e| (e, dist2(cellf(ej[e]), hit)))
                        .min_by(|p, q| p.1.total_cmp(&q.1))
                        .filter(|p| p.1 <= 4.0);
                    let attach = match near_end {
                        Some((e, _)) => Attach::End(e),
                        None => Attach::Mid(nearest_point(pj, hit)),
                    };
                    offer(Candidate {
                        a: (i, Attach::End(a)),
                        b: (j, attach),
                        pos: [
                            (f32::from(pa[0]) + hit[0]) / 2.0,
                            (f32::from(pa[1]) + hit[1]) / 2.0,
                        ],
                        d2: (s * s) as f32,
                    });
                    break;
                }
            }
        }
    }
    let mut out: Vec<Candidate> = best.into_values().collect();
    if out.len() > MAX_CANDIDATES {
        out.sort_by(|p, q| p.d2.total_cmp(&q.d2));
        out.truncate(MAX_CANDIDATES);
    }
    out
}

fn line_bit(l: usize) -> u128 {
    1u128 << (l % 128)
}

/// Merges candidates whose positions are within squared distance `merge2` (closest pair
/// first, repeatedly), at most [`MAX_CLUSTER_LINES`] lines a cluster; position = mean.
fn cluster(cands: Vec<Candidate>, merge2: f32) -> Vec<Cluster> {
    let mut cl: Vec<Cluster> = cands
        .into_iter()
        .map(|c| Cluster {
            sum: c.pos,
            count: 1.0,
            members: vec![c.a, c.b],
            lines: line_bit(c.a.0) | line_bit(c.b.0),
        })
        .collect();
    loop {
        let mut best: Option<(usize, usize, f32)> = None;
        for i in 0..cl.len() {
            for j in i + 1..cl.len() {
                let d2 = dist2(cl[i].pos(), cl[j].pos());
                if d2 > merge2 || best.is_some_and(|b| d2 >= b.2) {
                    continue;
                }
                if (cl[i].lines | cl[j].lines).count_ones() as usize <= MAX_CLUSTER_LINES {
                    best = Some((i, j, d2));
                }
            }
        }
        let Some((i, j, _)) = best else { break };
        let b = cl.remove(j);
        cl[i].sum[0] += b.sum[0];
        cl[i].sum[1] += b.sum[1];
        cl[i].count += b.count;
        cl[i].members.extend(b.members);
        cl[i].lines |= b.lines;
    }
    cl
}

/// Builds the frame's graph from the traced lines: candidates, clusters, endpoints snapped to
/// the clusters, lines crossed mid-line split, then [`Graph::cleanup`].
pub(crate) fn build(traced: &[TracedLine], labels: &[u8], max_merge: u32, min_len: u32) -> Graph {
    let m = max_merge.min(40) as i32;
    let clusters = cluster(candidates(traced, labels, m), 1.5 * (m * m) as f32);

    // Resolve attachments: per cluster and line one attachment (an end beats a mid point);
    // an end claimed by several clusters goes to the closest.
    let mut end_owner: BTreeMap<(usize, usize), (usize, f32)> = BTreeMap::new();
    let mut mids: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new(); // line -> (point, cluster)
    for (ci, c) in clusters.iter().enumerate() {
        let pos = c.pos();
        let mut per_line: BTreeMap<usize, Vec<Attach>> = BTreeMap::new();
        for &(l, a) in &c.members {
            per_line.entry(l).or_default().push(a);
        }
        for (l, atts) in per_line {
            let pts = &traced[l].points;
            let end_pos = |e: usize| cellf(if e == 0 { pts[0] } else { pts[pts.len() - 1] });
            let best_end = atts
                .iter()
                .filter_map(|a| match a {
                    Attach::End(e) => Some((*e, dist2(end_pos(*e), pos))),
                    Attach::Mid(_) => None,
                })
                .min_by(|p, q| p.1.total_cmp(&q.1));
            match best_end {
                Some((e, d2)) => {
                    let slot = end_owner.entry((l, e)).or_insert((ci, d2));
                    if d2 < slot.1 {
                        *slot = (ci, d2);
                    }
                }
                None => {
                    let k = nearest_point(pts, pos);
                    if k == 0 || k + 1 == pts.len() {
                        let e = usize::from(k != 0);
                        end_owner
                            .entry((l, e))
                            .or_insert((ci, dist2(end_pos(e), pos)));
                    } else {
                        mids.entry(l).or_default().push((k, ci));
                    }
                }
            }
        }
    }

    let mut g = Graph {
        lines: Vec::new(),
        inters: clusters
            .iter()
            .map(|c| GInter {
                pos: c.pos(),
                alive: true,
            })
            .collect(),
    };
    for (l, tl) in traced.iter().enumerate() {
        let pts = &tl.points;
        let mut cuts = mids.remove(&l).unwrap_or_default();
        cuts.sort_unstable();
        cuts.dedup_by_key(|c| c.0);
        let first_end = end_owner.get(&(l, 0)).map(|o| o.0);
        let last_end = end_owner.get(&(l, 1)).map(|o| o.0);
        // Piece boundaries: (position, intersection) from p0 through the cuts to p1.
        let mut bounds: Vec<([f32; 2], Option<usize>)> = Vec::with_capacity(cuts.len() + 2);
        bounds.push((cellf(pts[0]), first_end));
        for &(_, ci) in &cuts {
            bounds.push((g.inters[ci].pos, Some(ci)));
        }
        bounds.push((cellf(pts[pts.len() - 1]), last_end));
        for w in bounds.windows(2) {
            let snap = |b: &([f32; 2], Option<usize>)| b.1.map_or(b.0, |ci| g.inters[ci].pos);
            g.lines.push(GLine {
                p: [snap(&w[0]), snap(&w[1])],
                ends: [w[0].1, w[1].1],
                alive: true,
            });
        }
    }
    g.cleanup(min_len as f32);
    g
}

impl Graph {
    /// Alive lines attached to intersection `i`, with the attached end (0 or 1), line order.
    pub fn attached(&self, i: usize) -> Vec<(usize, usize)> {
        let mut v = Vec::new();
        for (l, line) in self.lines.iter().enumerate() {
            if !line.alive {
                continue;
            }
            for e in 0..2 {
                if line.ends[e] == Some(i) {
                    v.push((l, e));
                }
            }
        }
        v
    }

    fn kill_line(&mut self, l: usize) {
        self.lines[l].alive = false;
        self.lines[l].ends = [None, None];
    }

    fn links_two(&self, l: usize) -> bool {
        let e = self.lines[l].ends;
        e[0].is_some() && e[1].is_some() && e[0] != e[1]
    }

    /// One cleanup rule applied to every intersection; true if anything changed.
    fn pass(&mut self, min_len: f32) -> bool {
        for i in 0..self.inters.len() {
            if !self.inters[i].alive {
                continue;
            }
            let att = self.attached(i);
            // A nearly straight 2-line junction is one line broken in two (a trace that
            // started mid-line, a gap): merge it before any stub rule can eat a piece.
            if att.len() == 2 && self.merge_two(i, &att, true) {
                return true;
            }
            // Shortest attached line shorter than the minimum with a free other end.
            let stub = att
                .iter()
                .filter(|&&(l, e)| {
                    self.lines[l].ends[1 - e].is_none() && self.lines[l].length() < min_len
                })
                .min_by(|p, q| {
                    self.lines[p.0]
                        .length()
                        .total_cmp(&self.lines[q.0].length())
                });
            if let Some(&(l, _)) = stub {
                self.kill_line(l);
                return true;
            }
            // Duplicates: two lines joining the same pair of intersections.
            for (x, &(la, ea)) in att.iter().enumerate() {
                for &(lb, eb) in &att[x + 1..] {
                    if la == lb {
                        continue;
                    }
                    let (oa, ob) = (self.lines[la].ends[1 - ea], self.lines[lb].ends[1 - eb]);
                    if oa.is_some() && oa == ob {
                        let shorter = if self.lines[la].length() < self.lines[lb].length() {
                            la
                        } else {
                            lb
                        };
                        self.kill_line(shorter);
                        return true;
                    }
                }
            }
            // Branches within 18 degrees: keep the longer, unless the shorter links two
            // intersections (then the longer goes, if it does not link two itself).
            let pos = self.inters[i].pos;
            for (x, &(la, ea)) in att.iter().enumerate() {
                for &(lb, eb) in &att[x + 1..] {
                    if la == lb {
                        continue;
                    }
                    let aa = branch_angle(pos, self.lines[la].p[1 - ea]);
                    let ab = branch_angle(pos, self.lines[lb].p[1 - eb]);
                    if angle_diff(aa, ab) >= DUPLICATE_ANGLE_DEG {
                        continue;
                    }
                    let (short, long) = if self.lines[la].length() < self.lines[lb].length() {
                        (la, lb)
                    } else {
                        (lb, la)
                    };
                    let victim = if !self.links_two(short) {
                        Some(short)
                    } else if !self.links_two(long) {
                        Some(long)
                    } else {
                        None
                    };
                    if let Some(v) = victim {
                        self.kill_line(v);
                        return true;
                    }
                }
            }
            match att.len() {
                0 => {
                    self.inters[i].alive = false;
                    return true;
                }
                1 => {
                    let (l, e) = att[0];
                    self.lines[l].ends[e] = None;
                    self.inters[i].alive = false;
                    return true;
                }
                2 if self.merge_two(i, &att, false) => return true,
                _ => {}
            }
        }
        false
    }

    /// Merges the two lines of 2-line intersection `i` into one line from far end to far end.
    /// With `straight_only`, only if the bend is nearly straight; otherwise any bend, except a
    /// sharp one near the border. Returns true if merged.
    fn merge_two(&mut self, i: usize, att: &[(usize, usize)], straight_only: bool) -> bool {
        let ((la, ea), (lb, eb)) = (att[0], att[1]);
        if la == lb {
            return false;
        }
        let (fa, fb) = (self.lines[la].p[1 - ea], self.lines[lb].p[1 - eb]);
        let (oa, ob) = (self.lines[la].ends[1 - ea], self.lines[lb].ends[1 - eb]);
        if oa.is_some() && oa == ob {
            return false;
        }
        let pos = self.inters[i].pos;
        let bend = angle_diff(branch_angle(pos, fa), branch_angle(pos, fb));
        let straight = bend >= STRAIGHT_BEND_DEG;
        let near_border = pos[0] < BORDER_CELLS
            || pos[1] < BORDER_CELLS
            || pos[0] > (GRID_WIDTH - 1) as f32 - BORDER_CELLS
            || pos[1] > (GRID_HEIGHT - 1) as f32 - BORDER_CELLS;
        if !straight && (straight_only || near_border) {
            return false;
        }
        self.kill_line(la);
        self.kill_line(lb);
        self.lines.push(GLine {
            p: [fa, fb],
            ends: [oa, ob],
            alive: true,
        });
        self.inters[i].alive = false;
        true
    }

    /// Applies the cleanup rules until nothing changes, then drops free-standing lines shorter
    /// than `min_len` cells.
    pub fn cleanup(&mut self, min_len: f32) {
        for _ in 0..MAX_PASSES {
            if !self.pass(min_len) {
                break;
            }
        }
        for l in 0..self.lines.len() {
            let line = &self.lines[l];
            if line.alive && line.ends == [None, None] && line.length() < min_len {
                self.kill_line(l);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::trace::trace_lines;

    fn grid_from(cells: &[(i16, i16)]) -> Vec<u8> {
        let mut g = vec![0u8; GRID_WIDTH * GRID_HEIGHT];
        for &(x, y) in cells {
            g[y as usize * GRID_WIDTH + x as usize] = 1;
        }
        g
    }

    fn graph_of(cells: &[(i16, i16)]) -> Graph {
        let (lines, labels) = trace_lines(&grid_from(cells));
        build(&lines, &labels, 6, 10)
    }

    fn alive_inters(g: &Graph) -> Vec<usize> {
        (0..g.inters.len()).filter(|&i| g.inters[i].alive).collect()
    }

    fn sorted_angles(g: &Graph, i: usize) -> Vec<f32> {
        let pos = g.inters[i].pos;
        let mut a: Vec<f32> = g
            .attached(i)
            .iter()
            .map(|&(l, e)| branch_angle(pos, g.lines[l].p[1 - e]))
            .collect();
        a.sort_by(f32::total_cmp);
        a
    }

    #[test]
    fn angle_convention() {
        let o = [10.0, 10.0];
        assert_eq!(branch_angle(o, [10.0, 0.0]), 0.0);
        assert_eq!(branch_angle(o, [0.0, 10.0]), 90.0);
        assert_eq!(branch_angle(o, [20.0, 10.0]), -90.0);
        assert_eq!(branch_angle(o, [10.0, 20.0]), 180.0);
        assert_eq!(angle_diff(170.0, -170.0), 20.0);
    }

    #[test]
    fn plus_junction_gives_four_branches() {
        // A column x = 40 with a gap at y = 25..27, and a row y = 26 with a gap at x = 39..41.
        let mut cells: Vec<_> = (0..52)
            .filter(|y| !(25..=27).contains(y))
            .map(|y| (40, y))
            .collect();
        cells.extend((0..79).filter(|x| !(39..=41).contains(x)).map(|x| (x, 26)));
        let g = graph_of(&cells);
        let inters = alive_inters(&g);
        assert_eq!(inters.len(), 1, "{g:?}");
        let a = sorted_angles(&g, inters[0]);
        assert_eq!(a.len(), 4, "{a:?}");
        for (got, want) in a.iter().zip([-90.0, 0.0, 90.0, 180.0]) {
            assert!(angle_diff(*got, want) < 5.0, "{a:?}");
        }
    }

    #[test]
    fn t_junction_splits_the_bar() {
        // A full row y = 20 and a stem x = 40 from the bottom up to y = 22.
        let mut cells: Vec<_> = (0..79).map(|x| (x, 20)).collect();
        cells.extend((22..52).map(|y| (40, y)));
        let g = graph_of(&cells);
        let inters = alive_inters(&g);
        assert_eq!(inters.len(), 1, "{g:?}");
        let a = sorted_angles(&g, inters[0]);
        assert_eq!(a.len(), 3, "{a:?}");
        for (got, want) in a.iter().zip([-90.0, 90.0, 180.0]) {
            assert!(angle_diff(*got, want) < 5.0, "{a:?}");
        }
    }

    #[test]
    fn a_broken_straight_line_is_merged_back() {
        let cells: Vec<_> = (0..52)
            .filter(|y| !(24..=26).contains(y))
            .map(|y| (30, y))
            .collect();
        let g = graph_of(&cells);
        assert!(alive_inters(&g).is_empty());
        let alive: Vec<_> = g.lines.iter().filter(|l| l.alive).collect();
        assert_eq!(alive.len(), 1, "{g:?}");
        assert!(alive[0].length() > 50.0);
    }

    #[test]
    fn short_free_lines_are_dropped() {
        let cells: Vec<_> = (10..18).map(|y| (30, y)).collect();
        let g = graph_of(&cells);
        assert!(g.lines.iter().all(|l| !l.alive));
    }
}

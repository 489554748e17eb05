//! The floor picture on the CPU, tiled, for sampling it straight through the floor
//! homography (the sensor pass of the camera models without a pass-1 raster).
//!
//! Each mip level of each colour channel is cut into [`TILE`] x [`TILE`] texel tiles. A tile
//! whose texels, together with the column to its right and the row below it (the apron that a
//! bilinear sample starting in the tile reads; clamped at the image edge), all hold one value
//! is stored as that value; any other tile stores its `(TILE + 1)^2` texels. Most of a floor is
//! uniform paint, so a 4 m floor of 1 mm texels takes a few megabytes instead of 64 MB, and a
//! sample that lands in a uniform tile needs no texel loads: the bilinear blend of four equal
//! values is that value exactly, as is the sum of `n` of them (`n <= 16`, integers below 2^24).
//!
//! Levels above 0 are the 2 x 2 box filter of [`super::build_mips`] (the mip chain the GPU
//! samples), made when a sample first needs them.

use image::RgbaImage;
use rayon::prelude::*;

use super::floor::{next_mip, FloorImage, TexelRect};

/// Tile side, texels.
pub const TILE: usize = 16;
/// Stored side of a mixed tile: the tile and its apron.
const SIDE: usize = TILE + 1;
/// Bytes of a mixed tile.
const TILE_BYTES: usize = SIDE * SIDE;
/// Entry flag of a uniform tile (the value in the low 8 bits).
const UNIFORM: u32 = 1 << 31;

/// One colour channel of one level: per tile an entry (a uniform value, or the offset of the
/// tile's texels in `data`), and the uniformity pyramid over the tiles.
#[derive(Debug, Clone, Default)]
struct ChannelTiles {
    entries: Vec<u32>,
    data: Vec<u8>,
    /// Per pyramid step p (cells of `TILE << p` texels, with their apron): the cells' common
    /// value, or [`MIXED`]; step 0 is the tiles themselves. Row-major, `cells(p)` a row.
    pyramid: Vec<Vec<u16>>,
}

/// A pyramid cell whose texels are not all one value.
const MIXED: u16 = u16::MAX;

impl ChannelTiles {
    /// Makes the pyramid from the entries of a level of `tiles` tiles.
    fn build_pyramid(&mut self, tiles: [usize; 2]) {
        let mut cur: Vec<u16> = self
            .entries
            .iter()
            .map(|&e| {
                if e & UNIFORM != 0 {
                    (e & 0xFF) as u16
                } else {
                    MIXED
                }
            })
            .collect();
        let mut dims = tiles;
        self.pyramid.clear();
        loop {
            let next_dims = [dims[0].div_ceil(2), dims[1].div_ceil(2)];
            let done = dims[0] <= 1 && dims[1] <= 1;
            let mut next = vec![MIXED; next_dims[0] * next_dims[1]];
            if !done {
                for (cy, row) in next.chunks_mut(next_dims[0]).enumerate() {
                    for (cx, o) in row.iter_mut().enumerate() {
                        // The children that exist (a cell at the far edge has fewer).
                        let mut v: Option<u16> = None;
                        let mut same = true;
                        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            let (x, y) = (2 * cx + dx, 2 * cy + dy);
                            if x < dims[0] && y < dims[1] {
                                let c = cur[y * dims[0] + x];
                                same &= c != MIXED && v.is_none_or(|v| v == c);
                                v = Some(c);
                            }
                        }
                        if same {
                            *o = v.unwrap_or(MIXED);
                        }
                    }
                }
            }
            self.pyramid.push(std::mem::replace(&mut cur, next));
            if done {
                break;
            }
            dims = next_dims;
        }
    }
}

/// One mip level: its size and its three colour channels (red, green, blue).
#[derive(Debug, Clone)]
pub struct MapLevel {
    size: [usize; 2],
    tiles: [usize; 2],
    channels: [ChannelTiles; 3],
}

/// Pyramid cells per row at step `p` of a level of `tiles` tiles.
#[inline(always)]
fn cells_row(tiles: [usize; 2], p: usize) -> usize {
    // ceil(n / 2^p), as repeated halving rounding up gives.
    (tiles[0] + (1 << p) - 1) >> p
}

/// Where a bilinear sample reads its four texels: a uniform value, or the index of the
/// top-left texel in a mixed tile's data (the others at +1, +17 and +18: a stored tile row
/// is `TILE + 1` texels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quad {
    /// All four texels hold this value.
    Uniform(u8),
    /// Offset of the top-left texel in [`MapLevel::data`].
    Mixed(usize),
}

impl MapLevel {
    /// Tiles `picture` (RGBA8; alpha is not kept).
    fn new(picture: &RgbaImage) -> Self {
        let (w, h) = picture.dimensions();
        let size = [w as usize, h as usize];
        let tiles = [size[0].div_ceil(TILE), size[1].div_ceil(TILE)];
        let mut level = Self {
            size,
            tiles,
            channels: Default::default(),
        };
        // Tile rows in parallel, the three channels of a tile in one pass over its texels,
        // each channel's row into its own data; joined in order (the bytes of tiling one
        // channel after the other).
        let rows: Vec<[(Vec<u32>, Vec<u8>); 3]> = (0..tiles[1])
            .into_par_iter()
            .map(|ty| {
                let mut out: [(Vec<u32>, Vec<u8>); 3] =
                    std::array::from_fn(|_| (Vec::with_capacity(tiles[0]), Vec::new()));
                let mut bufs = [[0u8; TILE_BYTES]; 3];
                for tx in 0..tiles[0] {
                    // Most of a floor is one paint: such a tile is uniform in every channel.
                    if let Some(rgb) = uniform_rgb(picture, tx, ty) {
                        for ((entries, _), v) in out.iter_mut().zip(rgb) {
                            entries.push(UNIFORM | u32::from(v));
                        }
                        continue;
                    }
                    fill_tiles(picture, tx, ty, &mut bufs);
                    for ((entries, data), buf) in out.iter_mut().zip(&bufs) {
                        entries.push(tile_entry_of(buf, data));
                    }
                }
                out
            })
            .collect();
        for (c, ch) in level.channels.iter_mut().enumerate() {
            ch.entries = Vec::with_capacity(tiles[0] * tiles[1]);
            let total: usize = rows.iter().map(|r| r[c].1.len()).sum();
            ch.data = Vec::with_capacity(total);
            for row in &rows {
                let (entries, data) = &row[c];
                let base = ch.data.len() as u32;
                ch.entries.extend(
                    entries
                        .iter()
                        .map(|&e| if e & UNIFORM != 0 { e } else { e + base }),
                );
                ch.data.extend_from_slice(data);
            }
            ch.build_pyramid(tiles);
        }
        level
    }

    /// The value every bilinear sample takes whose top-left texel lies in the box
    /// `x0`..=`x1`, `y0`..=`y1` (texel indices of this level, inside it) of channel `ch`,
    /// when all the texels those samples read hold one value; `None` otherwise (or not
    /// known from the pyramid: the box straddles cells of different or mixed values).
    #[inline]
    pub fn uniform_over(
        &self,
        ch: usize,
        x0: usize,
        x1: usize,
        y0: usize,
        y1: usize,
    ) -> Option<u8> {
        let (tx0, tx1, ty0, ty1) = (x0 / TILE, x1 / TILE, y0 / TILE, y1 / TILE);
        let pyramid = &self.channels[ch].pyramid;
        // The finest step at which the box spans at most 4 x 4 cells (few look-ups, and a
        // box that comes near other paint is still told uniform).
        let mut p = 0;
        while p + 1 < pyramid.len() && ((tx1 >> p) - (tx0 >> p) > 3 || (ty1 >> p) - (ty0 >> p) > 3)
        {
            p += 1;
        }
        let cells = &pyramid[p];
        let row = cells_row(self.tiles, p);
        let first = cells.get((ty0 >> p) * row + (tx0 >> p)).copied()?;
        if first == MIXED {
            return None;
        }
        for cy in (ty0 >> p)..=(ty1 >> p) {
            for cx in (tx0 >> p)..=(tx1 >> p) {
                if cells.get(cy * row + cx).copied()? != first {
                    return None;
                }
            }
        }
        Some(first as u8)
    }

    /// [`Self::uniform_over`] told from the texels themselves where the pyramid cannot tell
    /// (a box in mixed tiles): the value every bilinear sample whose top-left texel lies in
    /// the box takes, when all the texels they read hold one value; `None` otherwise. Reads
    /// up to `(x1 - x0 + 2) (y1 - y0 + 2)` texels: for small boxes.
    pub fn uniform_texels(
        &self,
        ch: usize,
        x0: usize,
        x1: usize,
        y0: usize,
        y1: usize,
    ) -> Option<u8> {
        let tiles = &self.channels[ch];
        let mut value: Option<u8> = None;
        for ty in y0 / TILE..=y1 / TILE {
            let (ly0, ly1) = (
                y0.max(ty * TILE) - ty * TILE,
                y1.min(ty * TILE + TILE - 1) - ty * TILE,
            );
            for tx in x0 / TILE..=x1 / TILE {
                let e = *tiles.entries.get(ty * self.tiles[0] + tx)?;
                if e & UNIFORM != 0 {
                    let v = e as u8;
                    if value.is_some_and(|w| w != v) {
                        return None;
                    }
                    value = Some(v);
                    continue;
                }
                let (lx0, lx1) = (
                    x0.max(tx * TILE) - tx * TILE,
                    x1.min(tx * TILE + TILE - 1) - tx * TILE,
                );
                // The samples with top-left texels (lx0..=lx1, ly0..=ly1) of the tile read its
                // stored texels up to one further right and down (the apron).
                let base = e as usize;
                let v = *value.get_or_insert(tiles.data[base + ly0 * SIDE + lx0]);
                for ly in ly0..=ly1 + 1 {
                    let row = &tiles.data[base + ly * SIDE + lx0..=base + ly * SIDE + lx1 + 1];
                    if row.iter().any(|&t| t != v) {
                        return None;
                    }
                }
            }
        }
        value
    }

    /// Size, texels (columns, rows).
    #[inline(always)]
    pub fn size(&self) -> [usize; 2] {
        self.size
    }

    /// The texel data of channel `ch`'s mixed tiles.
    #[inline(always)]
    pub fn data(&self, ch: usize) -> &[u8] {
        &self.channels[ch].data
    }

    /// Where the bilinear sample whose top-left texel is (`x0`, `y0`) reads channel `ch`.
    #[inline(always)]
    pub fn quad(&self, ch: usize, x0: usize, y0: usize) -> Quad {
        let e = self.channels[ch].entries[(y0 / TILE) * self.tiles[0] + x0 / TILE];
        if e & UNIFORM != 0 {
            Quad::Uniform(e as u8)
        } else {
            Quad::Mixed(e as usize + (y0 % TILE) * SIDE + x0 % TILE)
        }
    }

    /// Texel (`x`, `y`) of channel `ch`.
    pub fn texel(&self, ch: usize, x: usize, y: usize) -> u8 {
        match self.quad(ch, x, y) {
            Quad::Uniform(v) => v,
            Quad::Mixed(i) => self.channels[ch].data[i],
        }
    }

    /// The level as a picture (alpha 255).
    fn to_picture(&self) -> RgbaImage {
        RgbaImage::from_fn(self.size[0] as u32, self.size[1] as u32, |x, y| {
            let (x, y) = (x as usize, y as usize);
            image::Rgba([
                self.texel(0, x, y),
                self.texel(1, x, y),
                self.texel(2, x, y),
                255,
            ])
        })
    }

    /// Re-tiles the tiles that read texels of `rect` of `picture` (the level's new texels).
    fn update(&mut self, picture: &RgbaImage, rect: TexelRect) {
        if rect.is_empty() {
            return;
        }
        // A tile reads one column and one row past its own: those to the left of and above
        // `rect` read its first column and row.
        let tx0 = (rect.x0 as usize).saturating_sub(1) / TILE;
        let ty0 = (rect.y0 as usize).saturating_sub(1) / TILE;
        let tx1 = (rect.x1 as usize).div_ceil(TILE).min(self.tiles[0]);
        let ty1 = (rect.y1 as usize).div_ceil(TILE).min(self.tiles[1]);
        let mut buf = [0u8; TILE_BYTES];
        let tiles = self.tiles;
        for (c, ch) in self.channels.iter_mut().enumerate() {
            for ty in ty0..ty1 {
                for tx in tx0..tx1 {
                    let k = ty * self.tiles[0] + tx;
                    let old = ch.entries[k];
                    fill_tile(picture, c, tx, ty, &mut buf);
                    ch.entries[k] = if buf.iter().all(|&v| v == buf[0]) {
                        UNIFORM | u32::from(buf[0])
                    } else if old & UNIFORM == 0 {
                        // Mixed before and after: in place.
                        let o = old as usize;
                        ch.data[o..o + TILE_BYTES].copy_from_slice(&buf);
                        old
                    } else {
                        let o = ch.data.len() as u32;
                        ch.data.extend_from_slice(&buf);
                        o
                    };
                }
            }
            ch.build_pyramid(tiles);
        }
    }

    /// Bytes held.
    fn bytes(&self) -> usize {
        self.channels
            .iter()
            .map(|c| {
                4 * c.entries.len()
                    + c.data.len()
                    + 2 * c.pyramid.iter().map(Vec::len).sum::<usize>()
            })
            .sum()
    }
}

/// Copies tile (`tx`, `ty`) of channel `c` with its apron into `buf` (clamped at the edge).
fn fill_tile(picture: &RgbaImage, c: usize, tx: usize, ty: usize, buf: &mut [u8; TILE_BYTES]) {
    let (w, h) = (picture.width() as usize, picture.height() as usize);
    let px = picture.as_raw();
    for j in 0..SIDE {
        let y = (ty * TILE + j).min(h - 1);
        for i in 0..SIDE {
            let x = (tx * TILE + i).min(w - 1);
            buf[j * SIDE + i] = px[(y * w + x) * 4 + c];
        }
    }
}

/// The colour of tile (`tx`, `ty`) with its apron when all its texels (clamped at the edge,
/// as [`fill_tile`] reads them) hold it; `None` otherwise.
fn uniform_rgb(picture: &RgbaImage, tx: usize, ty: usize) -> Option<[u8; 3]> {
    let (w, h) = (picture.width() as usize, picture.height() as usize);
    let px = picture.as_raw();
    let (x0, y0) = (tx * TILE, ty * TILE);
    // The columns fill_tile reads: x0 ..= min(x0 + TILE, w - 1) (x0 < w for every tile).
    let x1 = (x0 + TILE).min(w - 1);
    let first: [u8; 4] = px[(y0 * w + x0) * 4..][..4]
        .try_into()
        .expect("four bytes a texel");
    // The first texel repeated: a row of one paint (alpha too, as painted floors are) is one
    // comparison of bytes; any other row is looked at texel by texel, alpha left out.
    let pattern: [u8; SIDE * 4] = std::array::from_fn(|k| first[k % 4]);
    for j in 0..SIDE {
        let y = (y0 + j).min(h - 1);
        let row = &px[(y * w + x0) * 4..(y * w + x1 + 1) * 4];
        if row != &pattern[..row.len()] && !row.chunks_exact(4).all(|t| t[..3] == first[..3]) {
            return None;
        }
    }
    Some([first[0], first[1], first[2]])
}

/// [`fill_tile`] of the three colour channels at once (one read of each texel).
fn fill_tiles(picture: &RgbaImage, tx: usize, ty: usize, bufs: &mut [[u8; TILE_BYTES]; 3]) {
    let (w, h) = (picture.width() as usize, picture.height() as usize);
    let px = picture.as_raw();
    let [r, g, b] = bufs;
    for j in 0..SIDE {
        let y = (ty * TILE + j).min(h - 1);
        let row = &px[y * w * 4..(y + 1) * w * 4];
        for i in 0..SIDE {
            let x = (tx * TILE + i).min(w - 1);
            let t = &row[x * 4..x * 4 + 3];
            let k = j * SIDE + i;
            r[k] = t[0];
            g[k] = t[1];
            b[k] = t[2];
        }
    }
}

/// The entry of a tile whose texels (with their apron) are `buf`; a mixed tile's texels are
/// appended to `data` (its entry is their offset there).
fn tile_entry_of(buf: &[u8; TILE_BYTES], data: &mut Vec<u8>) -> u32 {
    if buf.iter().all(|&v| v == buf[0]) {
        UNIFORM | u32::from(buf[0])
    } else {
        let o = data.len() as u32;
        data.extend_from_slice(buf);
        o
    }
}

/// The floor picture's mip chain, tiled, with the floor's extent and the colour beyond it.
#[derive(Debug, Clone)]
pub struct FloorMap {
    /// Floor extent, m (x, y): the picture covers [0, x] x [0, y] of {G}, row 0 at y.
    extent: [f64; 2],
    /// Level 0 first; `None` for levels not made yet.
    levels: Vec<Option<MapLevel>>,
    /// Colour beyond the floor's edge (8-bit RGB).
    background: [u8; 3],
}

impl FloorMap {
    /// The tiled floor of `floor` (level 0 now, the coarser levels when first asked for) with
    /// `background` beyond its edge.
    pub fn new(floor: &FloorImage, background: [u8; 3]) -> Self {
        let [w, h] = floor.dimensions();
        let n = super::floor::mip_level_count(w, h) as usize;
        let mut levels = vec![None; n];
        levels[0] = Some(MapLevel::new(&floor.rgba));
        Self {
            extent: floor.extent(),
            levels,
            background,
        }
    }

    /// Floor extent, m.
    pub fn extent(&self) -> [f64; 2] {
        self.extent
    }

    /// Colour beyond the floor's edge.
    pub fn background(&self) -> [u8; 3] {
        self.background
    }

    /// Sets the colour beyond the floor's edge.
    pub fn set_background(&mut self, rgb: [u8; 3]) {
        self.background = rgb;
    }

    /// Number of mip levels.
    pub fn level_count(&self) -> usize {
        self.levels.len()
    }

    /// Edge of a level-0 texel, m (x).
    pub fn metres_per_texel(&self) -> f64 {
        self.extent[0] / self.level0().size[0] as f64
    }

    fn level0(&self) -> &MapLevel {
        self.levels[0]
            .as_ref()
            .expect("level 0 is made with the map")
    }

    /// Makes levels `0..=k` (k clamped to the chain).
    pub fn ensure_level(&mut self, k: usize) {
        let k = k.min(self.levels.len() - 1);
        for l in 1..=k {
            if self.levels[l].is_none() {
                let below = self.levels[l - 1].as_ref().expect("made in order");
                let next = next_mip(&below.to_picture());
                self.levels[l] = Some(MapLevel::new(&next));
            }
        }
    }

    /// Level `k`, if made.
    pub fn level(&self, k: usize) -> Option<&MapLevel> {
        self.levels.get(k).and_then(Option::as_ref)
    }

    /// Takes the texels of `rect` of `floor` (the floor's new picture, same size) into level
    /// 0; coarser levels are dropped and made again when next asked for.
    pub fn update(&mut self, floor: &FloorImage, rect: TexelRect) {
        let size = floor.dimensions().map(|v| v as usize);
        if size != self.level0().size {
            *self = Self::new(floor, self.background);
            return;
        }
        if let Some(l0) = self.levels[0].as_mut() {
            l0.update(&floor.rgba, rect.clamped(size[0] as u32, size[1] as u32));
        }
        for l in self.levels.iter_mut().skip(1) {
            *l = None;
        }
    }

    /// Bytes held by the made levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().flatten().map(MapLevel::bytes).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn picture(w: u32, h: u32) -> RgbaImage {
        RgbaImage::from_fn(w, h, |x, y| {
            // A uniform field with a diagonal stripe and a few speckles.
            let stripe = (x as i64 - y as i64).abs() < 5;
            let speck = (x * 7 + y * 13) % 97 == 0;
            let v = if stripe {
                30
            } else if speck {
                140
            } else {
                200
            };
            // Alpha varies (the map does not keep it): a tile is uniform by its colour.
            image::Rgba([v, v / 2 + 1, 255 - v, ((x * 31 + y * 17) % 256) as u8])
        })
    }

    #[test]
    fn uniform_texels_agrees_with_reading_every_texel() {
        let img = picture(100, 70);
        let level = MapLevel::new(&img);
        let (w, h) = (100usize, 70usize);
        let mut told = [0usize; 2];
        for (x0, y0) in [
            (0, 0),
            (3, 9),
            (14, 14),
            (15, 31),
            (40, 2),
            (60, 50),
            (97, 66),
            (99, 69),
        ] {
            for (dx, dy) in [(0, 0), (1, 0), (3, 2), (6, 6), (17, 4), (2, 20)] {
                let (x1, y1) = ((x0 + dx).min(w - 1), (y0 + dy).min(h - 1));
                for c in 0..3 {
                    // The texels the bilinear samples with these top-left texels read.
                    let mut vals = Vec::new();
                    for y in y0..=(y1 + 1).min(h - 1) {
                        for x in x0..=(x1 + 1).min(w - 1) {
                            vals.push(img.get_pixel(x as u32, y as u32).0[c]);
                        }
                    }
                    let want = vals.iter().all(|&v| v == vals[0]).then_some(vals[0]);
                    let got = level.uniform_texels(c, x0, x1, y0, y1);
                    assert_eq!(got, want, "box ({x0}..={x1}, {y0}..={y1}) channel {c}");
                    told[usize::from(got.is_some())] += 1;
                    // The pyramid never tells a value the texels do not hold.
                    if let Some(v) = level.uniform_over(c, x0, x1, y0, y1) {
                        assert_eq!(Some(v), want);
                    }
                }
            }
        }
        assert!(told[0] > 0 && told[1] > 0, "both outcomes seen: {told:?}");
    }

    #[test]
    fn tiles_hold_every_texel_and_uniform_tiles_are_flagged() {
        for (w, h) in [(100u32, 70u32), (64, 64), (17, 33), (1, 1)] {
            let img = picture(w, h);
            let level = MapLevel::new(&img);
            for y in 0..h as usize {
                for x in 0..w as usize {
                    for c in 0..3 {
                        assert_eq!(
                            level.texel(c, x, y),
                            img.get_pixel(x as u32, y as u32).0[c],
                            "{w}x{h} texel ({x}, {y}) channel {c}"
                        );
                        // The quad's four texels are the clamped neighbours.
                        let (x1, y1) = ((x + 1).min(w as usize - 1), (y + 1).min(h as usize - 1));
                        let want = [(x, y), (x1, y), (x, y1), (x1, y1)]
                            .map(|(i, j)| img.get_pixel(i as u32, j as u32).0[c]);
                        let got = match level.quad(c, x, y) {
                            Quad::Uniform(v) => [v; 4],
                            Quad::Mixed(i) => {
                                let d = level.data(c);
                                [d[i], d[i + 1], d[i + SIDE], d[i + SIDE + 1]]
                            }
                        };
                        assert_eq!(got, want, "{w}x{h} quad at ({x}, {y}) channel {c}");
                    }
                }
            }
        }
        // A uniform picture is all uniform tiles: no texel data at all.
        let flat = RgbaImage::from_pixel(300, 200, image::Rgba([9, 8, 7, 255]));
        let level = MapLevel::new(&flat);
        assert!(level.channels.iter().all(|c| c.data.is_empty()));
        assert_eq!(level.quad(1, 299, 199), Quad::Uniform(8));
        // So is one colour under an alpha that varies.
        let veiled = RgbaImage::from_fn(300, 200, |x, y| image::Rgba([9, 8, 7, (x ^ y) as u8]));
        let level = MapLevel::new(&veiled);
        assert!(level.channels.iter().all(|c| c.data.is_empty()));
        assert_eq!(level.quad(2, 150, 100), Quad::Uniform(7));
    }

    #[test]
    fn updates_give_the_tiles_of_a_fresh_map() {
        let img = picture(90, 61);
        let floor = FloorImage {
            rgba: img.clone(),
            metres_per_texel: 0.01,
        };
        let mut map = FloorMap::new(&floor, [1, 2, 3]);
        map.ensure_level(3);
        let mut painted = floor.clone();
        for (x, y) in [(16u32, 16u32), (31, 47), (0, 0), (89, 60)] {
            painted.rgba.put_pixel(x, y, image::Rgba([1, 2, 3, 255]));
        }
        // A block that makes uniform tiles mixed and back.
        for y in 20..40 {
            for x in 30..70 {
                painted.rgba.put_pixel(x, y, image::Rgba([77, 77, 77, 255]));
            }
        }
        map.update(
            &painted,
            TexelRect {
                x0: 0,
                y0: 0,
                x1: 90,
                y1: 61,
            },
        );
        assert!(map.level(1).is_none(), "coarser levels are made again");
        map.ensure_level(3);
        let fresh = {
            let mut m = FloorMap::new(&painted, [1, 2, 3]);
            m.ensure_level(3);
            m
        };
        for k in 0..=3 {
            let (a, b) = (map.level(k).unwrap(), fresh.level(k).unwrap());
            assert_eq!(a.size, b.size);
            for y in 0..a.size[1] {
                for x in 0..a.size[0] {
                    for c in 0..3 {
                        assert_eq!(a.texel(c, x, y), b.texel(c, x, y), "level {k} ({x}, {y})");
                    }
                }
            }
        }
        // Level 1 is the box filter the GPU's chain uses.
        let want = next_mip(&painted.rgba);
        let l1 = map.level(1).unwrap();
        for (x, y, p) in want.enumerate_pixels() {
            assert_eq!(l1.texel(1, x as usize, y as usize), p.0[1]);
        }
    }
}

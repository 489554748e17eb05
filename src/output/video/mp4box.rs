//! ISO BMFF box patching: the duration fields of the init segment and the duration of a
//! fragment's lone sample.

/// Child boxes of `data[range]`: (offset of the box, type, offset of the payload, end).
fn boxes(data: &[u8], start: usize, end: usize) -> Vec<(usize, [u8; 4], usize, usize)> {
    let mut out = Vec::new();
    let mut pos = start;
    while pos + 8 <= end {
        let size =
            u32::from_be_bytes([data[pos], data[pos + 1], data[pos + 2], data[pos + 3]]) as usize;
        if size < 8 || pos + size > end {
            break;
        }
        let typ = [data[pos + 4], data[pos + 5], data[pos + 6], data[pos + 7]];
        out.push((pos, typ, pos + 8, pos + size));
        pos += size;
    }
    out
}

/// Payload offset of the first box along `path` (each a child of the previous).
fn find_box(data: &[u8], path: &[&[u8; 4]]) -> Option<(usize, usize)> {
    let (mut start, mut end) = (0, data.len());
    for typ in path {
        let (_, _, p, e) = boxes(data, start, end).into_iter().find(|b| &b.1 == *typ)?;
        start = p;
        end = e;
    }
    Some((start, end))
}

/// File offsets of the 32-bit duration fields of `mvhd`, `tkhd` and `mdhd` (version 0
/// boxes only) in the init segment.
pub(super) fn duration_offsets(init: &[u8]) -> Vec<usize> {
    let mut out = Vec::new();
    // (path, offset of duration within the payload: version/flags, times, [timescale|id])
    let fields: [(&[&[u8; 4]], usize); 3] = [
        (&[b"moov", b"mvhd"], 16),
        (&[b"moov", b"trak", b"tkhd"], 20),
        (&[b"moov", b"trak", b"mdia", b"mdhd"], 16),
    ];
    for (path, off) in fields {
        if let Some((p, e)) = find_box(init, path) {
            if p < e && init[p] == 0 && p + off + 4 <= e {
                out.push(p + off);
            }
        }
    }
    out
}

/// Sets the duration of the first sample of the first `trun` in a media segment.
pub(super) fn set_lone_sample_duration(segment: &mut [u8], ticks: u32) {
    let Some((p, e)) = find_box(segment, &[b"moof", b"traf", b"trun"]) else {
        return;
    };
    if p + 8 > e {
        return;
    }
    let flags = u32::from_be_bytes([0, segment[p + 1], segment[p + 2], segment[p + 3]]);
    if flags & 0x100 == 0 {
        return; // durations come from defaults, not per sample
    }
    let mut at = p + 8; // version/flags, sample count
    if flags & 0x1 != 0 {
        at += 4; // data offset
    }
    if flags & 0x4 != 0 {
        at += 4; // first sample flags
    }
    if at + 4 <= e {
        segment[at..at + 4].copy_from_slice(&ticks.to_be_bytes());
    }
}

//! MP4 output: box structure parsed here (ftyp, moov, moof/mdat), sample count and duration,
//! size, determinism, odd sizes, what a killed or dropped writer leaves, clean errors, and a
//! decode round trip with OpenH264's decoder.

use std::path::Path;

use image::{Rgba, RgbaImage};
use pixytrack::output::compose::{compose_frame, InsetOverlay};
use pixytrack::output::draw::{draw_circle, draw_line};
use pixytrack::output::video::{VideoError, VideoFormat, VideoWriter};

// ---------------------------------------------------------------------------------------------
// A small ISO-BMFF reader
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct Bx {
    typ: String,
    /// Offset of the box in the file.
    start: usize,
    /// Offset of the payload.
    payload: usize,
    end: usize,
}

fn be32(d: &[u8], at: usize) -> u32 {
    u32::from_be_bytes(d[at..at + 4].try_into().unwrap())
}

fn be16(d: &[u8], at: usize) -> u16 {
    u16::from_be_bytes(d[at..at + 2].try_into().unwrap())
}

/// Children of `d[start..end]`; panics on a malformed box (that is a test failure).
fn children(d: &[u8], start: usize, end: usize) -> Vec<Bx> {
    let mut out = vec![];
    let mut pos = start;
    while pos < end {
        assert!(pos + 8 <= end, "truncated box header at {pos}");
        let size = be32(d, pos) as usize;
        assert!(
            size >= 8 && pos + size <= end,
            "bad box size {size} at {pos}"
        );
        let typ = String::from_utf8_lossy(&d[pos + 4..pos + 8]).to_string();
        out.push(Bx {
            typ,
            start: pos,
            payload: pos + 8,
            end: pos + size,
        });
        pos += size;
    }
    out
}

fn child(d: &[u8], parent: &Bx, typ: &str) -> Bx {
    children(d, parent.payload, parent.end)
        .into_iter()
        .find(|b| b.typ == typ)
        .unwrap_or_else(|| panic!("no {typ} in {}", parent.typ))
}

#[derive(Debug)]
struct Mp4Info {
    top: Vec<String>,
    movie_timescale: u32,
    movie_duration: u32,
    media_timescale: u32,
    tkhd_size: (u32, u32),
    avc1_size: (u16, u16),
    sps: Vec<u8>,
    pps: Vec<u8>,
    /// Per sample: (decode time, duration, is sync, data).
    samples: Vec<(u64, u32, bool, Vec<u8>)>,
    fragments: usize,
}

fn parse(d: &[u8]) -> Mp4Info {
    let top = children(d, 0, d.len());
    let names: Vec<String> = top.iter().map(|b| b.typ.clone()).collect();
    assert_eq!(names.first().map(String::as_str), Some("ftyp"));
    let moov = top.iter().find(|b| b.typ == "moov").expect("moov").clone();
    child(d, &moov, "mvex");
    let mvhd = child(d, &moov, "mvhd");
    assert_eq!(d[mvhd.payload], 0, "mvhd version 0");
    let trak = child(d, &moov, "trak");
    let tkhd = child(d, &trak, "tkhd");
    let mdia = child(d, &trak, "mdia");
    let mdhd = child(d, &mdia, "mdhd");
    let hdlr = child(d, &mdia, "hdlr");
    assert_eq!(&d[hdlr.payload + 8..hdlr.payload + 12], b"vide");
    let stbl = child(d, &child(d, &child(d, &mdia, "minf"), "stbl"), "stsd");
    // stsd: version/flags, entry count, then the avc1 sample entry.
    let avc1 = children(d, stbl.payload + 8, stbl.end)[0].clone();
    assert_eq!(avc1.typ, "avc1");
    let avcc = children(d, avc1.payload + 78, avc1.end)
        .into_iter()
        .find(|b| b.typ == "avcC")
        .expect("avcC");
    let p = avcc.payload;
    assert_eq!(d[p], 1, "avcC version");
    assert_eq!(d[p + 4] & 3, 3, "4-byte NAL lengths");
    assert_eq!(d[p + 5] & 0x1f, 1, "one SPS");
    let sps_len = be16(d, p + 6) as usize;
    let sps = d[p + 8..p + 8 + sps_len].to_vec();
    let q = p + 8 + sps_len;
    assert_eq!(d[q], 1, "one PPS");
    let pps_len = be16(d, q + 1) as usize;
    let pps = d[q + 3..q + 3 + pps_len].to_vec();

    let mut samples = vec![];
    let mut fragments = 0;
    let mut next_dts = 0u64;
    for (i, b) in top.iter().enumerate() {
        if b.typ != "moof" {
            continue;
        }
        fragments += 1;
        assert_eq!(top.get(i + 1).map(|m| m.typ.as_str()), Some("mdat"));
        let traf = child(d, b, "traf");
        let tfhd = child(d, &traf, "tfhd");
        let tfhd_flags = be32(d, tfhd.payload) & 0xff_ffff;
        assert_ne!(tfhd_flags & 0x02_0000, 0, "default-base-is-moof");
        let tfdt = child(d, &traf, "tfdt");
        let base = if d[tfdt.payload] == 1 {
            u64::from(be32(d, tfdt.payload + 4)) << 32 | u64::from(be32(d, tfdt.payload + 8))
        } else {
            u64::from(be32(d, tfdt.payload + 4))
        };
        assert_eq!(base, next_dts, "fragment decode times are contiguous");
        let trun = child(d, &traf, "trun");
        let flags = be32(d, trun.payload) & 0xff_ffff;
        assert_eq!(
            flags & 0x701,
            0x701,
            "offset, duration, size, flags per sample"
        );
        let n = be32(d, trun.payload + 4) as usize;
        let mut data_at = b.start + be32(d, trun.payload + 8) as usize;
        let mut at = trun.payload + 12;
        if flags & 0x4 != 0 {
            at += 4;
        }
        let mut dts = base;
        for _ in 0..n {
            let dur = be32(d, at);
            let size = be32(d, at + 4) as usize;
            let sflags = be32(d, at + 8);
            at += 12 + if flags & 0x800 != 0 { 4 } else { 0 };
            let sync = sflags & 0x0001_0000 == 0;
            samples.push((dts, dur, sync, d[data_at..data_at + size].to_vec()));
            data_at += size;
            dts += u64::from(dur);
        }
        assert!(data_at <= top[i + 1].end, "samples inside mdat");
        next_dts = dts;
    }
    Mp4Info {
        top: names,
        movie_timescale: be32(d, mvhd.payload + 12),
        movie_duration: be32(d, mvhd.payload + 16),
        media_timescale: be32(d, mdhd.payload + 12),
        tkhd_size: (
            be32(d, tkhd.payload + 76) >> 16,
            be32(d, tkhd.payload + 80) >> 16,
        ),
        avc1_size: (be16(d, avc1.payload + 24), be16(d, avc1.payload + 26)),
        sps,
        pps,
        samples,
        fragments,
    }
}

// ---------------------------------------------------------------------------------------------
// Synthetic frames: a floor with the circle, a robot going round, camera views with a line
// ---------------------------------------------------------------------------------------------

fn scene(k: u32, w: u32, h: u32) -> RgbaImage {
    let mut ov = RgbaImage::from_pixel(w, h, Rgba([200, 200, 190, 255]));
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let r = w.min(h) as f32 * 0.3;
    draw_circle(&mut ov, (cx, cy), r, 4.0, Rgba([20, 20, 20, 255]));
    let a = k as f32 * 0.05;
    let (rx, ry) = (cx + r * a.cos(), cy - r * a.sin());
    draw_circle(&mut ov, (rx, ry), 12.0, 6.0, Rgba([30, 90, 200, 255]));
    draw_line(
        &mut ov,
        (rx, ry),
        (rx - 20.0 * a.sin(), ry - 20.0 * a.cos()),
        3.0,
        Rgba([30, 90, 200, 255]),
    );
    let mut cam = RgbaImage::from_pixel(316, 208, Rgba([180, 180, 170, 255]));
    let off = 20.0 * (k as f32 * 0.2).sin();
    draw_line(
        &mut cam,
        (150.0 + off, 0.0),
        (165.0 + off, 207.0),
        16.0,
        Rgba([30, 30, 30, 255]),
    );
    let gx = (157.0 + off) / 4.0;
    let main = [gx + 2.0, 51.0, gx - 2.0, 1.0];
    let ovl = InsetOverlay {
        vectors: vec![main],
        main: Some(main),
        intersections: vec![],
        valid: true,
    };
    let caption = format!("t {:.2} s  e1 0.012 m  v 0.71 m/s", k as f32 / 30.0);
    compose_frame(
        &ov,
        &[cam.clone(), cam.clone(), cam],
        &[ovl.clone(), ovl.clone(), ovl],
        &caption,
    )
}

fn write_mp4(path: &Path, frames: &[RgbaImage], fps: u32) -> pixytrack::output::video::VideoStats {
    let (w, h) = frames[0].dimensions();
    let mut v = VideoWriter::create(path, VideoFormat::Mp4, w, h, fps).unwrap();
    for f in frames {
        v.push(f).unwrap();
    }
    v.finish().unwrap()
}

fn frames(n: u32, w: u32, h: u32) -> Vec<RgbaImage> {
    (0..n).map(|k| scene(k, w, h)).collect()
}

/// Decodes all samples with OpenH264 and returns RGB frames.
fn decode(info: &Mp4Info) -> Vec<Vec<u8>> {
    use openh264::decoder::Decoder;
    use openh264::formats::YUVSource;
    let mut dec = Decoder::new().unwrap();
    let mut out = vec![];
    for (i, (_, _, _, data)) in info.samples.iter().enumerate() {
        let mut annex_b = vec![];
        if i == 0 {
            for ps in [&info.sps, &info.pps] {
                annex_b.extend_from_slice(&[0, 0, 0, 1]);
                annex_b.extend_from_slice(ps);
            }
        }
        let mut at = 0;
        while at < data.len() {
            let n = be32(data, at) as usize;
            annex_b.extend_from_slice(&[0, 0, 0, 1]);
            annex_b.extend_from_slice(&data[at + 4..at + 4 + n]);
            at += 4 + n;
        }
        if let Some(yuv) = dec.decode(&annex_b).unwrap() {
            let (w, h) = yuv.dimensions();
            let mut rgb = vec![0; w * h * 3];
            yuv.write_rgb8(&mut rgb);
            out.push(rgb);
        }
    }
    out
}

/// Mean absolute RGB difference between an RGBA image and an RGB buffer of width `bw`.
fn mean_abs_diff(img: &RgbaImage, rgb: &[u8], bw: usize) -> f64 {
    let mut sum = 0u64;
    for (x, y, p) in img.enumerate_pixels() {
        let i = (y as usize * bw + x as usize) * 3;
        for k in 0..3 {
            sum += u64::from(p[k].abs_diff(rgb[i + k]));
        }
    }
    sum as f64 / (img.width() as f64 * img.height() as f64 * 3.0)
}

// ---------------------------------------------------------------------------------------------

#[test]
fn mp4_is_structurally_valid_with_exact_timing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mp4");
    let n = 75; // 2.5 s at 30 fps: two full fragments and a half one
    let fs = frames(n, 640, 480);
    let stats = write_mp4(&path, &fs, 30);
    assert_eq!(stats.frames, u64::from(n));
    assert_eq!((stats.width, stats.height), (640, 480));
    assert!((stats.duration_s - 2.5).abs() < 1e-12);
    let d = std::fs::read(&path).unwrap();
    assert_eq!(stats.bytes, d.len() as u64);

    let info = parse(&d);
    assert_eq!(info.top[..2], ["ftyp".to_string(), "moov".to_string()]);
    assert_eq!(info.fragments, 3, "one fragment per second: {:?}", info.top);
    assert_eq!(info.samples.len(), n as usize);
    assert_eq!(info.media_timescale, 30_000);
    assert_eq!(info.movie_timescale, 30_000);
    let total: u64 = info.samples.iter().map(|s| u64::from(s.1)).sum();
    assert_eq!(total * 30, u64::from(n) * u64::from(info.media_timescale));
    assert_eq!(
        u64::from(info.movie_duration),
        total,
        "duration patched in mvhd"
    );
    assert!(
        info.samples.iter().all(|s| s.1 == 1000),
        "1000 ticks per frame"
    );
    for (k, s) in info.samples.iter().enumerate() {
        assert_eq!(s.0, k as u64 * 1000, "decode time of frame {k}");
        assert_eq!(
            s.2,
            k % 30 == 0,
            "sync samples start each second (frame {k})"
        );
    }
    assert_eq!(info.tkhd_size, (640, 480));
    assert_eq!(info.avc1_size, (640, 480));
    assert_eq!(info.sps[0] & 0x1f, 7);
    assert_eq!(info.pps[0] & 0x1f, 8);

    // Decodes back to the frames, close to the input.
    let dec = decode(&info);
    assert_eq!(dec.len(), n as usize);
    for k in [0, 29, 30, 74] {
        let e = mean_abs_diff(&fs[k], &dec[k], 640);
        assert!(e < 3.0, "frame {k} mean abs error {e}");
    }
}

#[test]
fn mp4_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let fs = frames(40, 640, 480);
    write_mp4(&dir.path().join("a.mp4"), &fs, 30);
    write_mp4(&dir.path().join("b.mp4"), &fs, 30);
    let a = std::fs::read(dir.path().join("a.mp4")).unwrap();
    let b = std::fs::read(dir.path().join("b.mp4")).unwrap();
    assert!(a == b, "two encodes of the same frames differ");
}

#[test]
fn other_frame_rates_and_lone_last_frame() {
    let dir = tempfile::tempdir().unwrap();
    // 25 fps, 26 frames: the last fragment holds a single frame.
    let fs = frames(26, 320, 240);
    let path = dir.path().join("p.mp4");
    let stats = write_mp4(&path, &fs, 25);
    let info = parse(&std::fs::read(&path).unwrap());
    assert_eq!(info.samples.len(), 26);
    assert_eq!(info.fragments, 2);
    assert_eq!(info.media_timescale, 25_000);
    assert!(info.samples.iter().all(|s| s.1 == 1000));
    assert_eq!(info.movie_duration, 26_000);
    assert!((stats.duration_s - 26.0 / 25.0).abs() < 1e-12);

    // One frame at 60 fps.
    let path = dir.path().join("one.mp4");
    write_mp4(&path, &fs[..1], 60);
    let info = parse(&std::fs::read(&path).unwrap());
    assert_eq!(info.samples.len(), 1);
    assert_eq!(info.samples[0].1, 1000);
    assert_eq!(info.media_timescale, 60_000);
    assert_eq!(decode(&info).len(), 1);
}

#[test]
fn odd_sizes_are_padded_to_even() {
    let dir = tempfile::tempdir().unwrap();
    for (w, h) in [(321, 241), (17, 17), (15, 33)] {
        let path = dir.path().join(format!("odd_{w}x{h}.mp4"));
        let fs: Vec<RgbaImage> = (0..3)
            .map(|k| {
                let mut img = RgbaImage::from_pixel(w, h, Rgba([200, 200, 190, 255]));
                draw_line(
                    &mut img,
                    (0.0, k as f32),
                    (w as f32, h as f32),
                    2.0,
                    Rgba([0, 0, 0, 255]),
                );
                img
            })
            .collect();
        let stats = write_mp4(&path, &fs, 30);
        let (pw, ph) = (w + w % 2, h + h % 2);
        assert_eq!((stats.width, stats.height), (pw, ph), "{w}x{h}");
        let info = parse(&std::fs::read(&path).unwrap());
        assert_eq!(info.tkhd_size, (pw, ph));
        assert_eq!(info.avc1_size, (pw as u16, ph as u16));
        assert_eq!(info.samples.len(), 3);
        let dec = decode(&info);
        assert_eq!(dec.len(), 3);
        let e = mean_abs_diff(&fs[2], &dec[2], pw as usize);
        assert!(e < 6.0, "{w}x{h}: mean abs error {e}");
    }
}

#[test]
fn a_killed_run_leaves_the_complete_seconds() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mp4");
    let fs = frames(25, 160, 120);
    let mut v = VideoWriter::create(&path, VideoFormat::Mp4, 160, 120, 10).unwrap();
    for f in &fs {
        v.push(f).unwrap();
    }
    // No finish, no drop: as if the process died here.
    std::mem::forget(v);
    let info = parse(&std::fs::read(&path).unwrap());
    assert_eq!(info.fragments, 2);
    assert_eq!(info.samples.len(), 20, "two complete seconds at 10 fps");
    assert_eq!(info.movie_duration, 0, "duration not yet patched");
    assert_eq!(decode(&info).len(), 20);
}

#[test]
fn dropping_without_finish_completes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mp4");
    let fs = frames(7, 160, 120);
    {
        let mut v = VideoWriter::create(&path, VideoFormat::Mp4, 160, 120, 30).unwrap();
        for f in &fs {
            v.push(f).unwrap();
        }
    }
    let info = parse(&std::fs::read(&path).unwrap());
    assert_eq!(info.samples.len(), 7);
    assert_eq!(info.movie_duration, 7000);

    // Dropped with no frames: no file left behind, no panic.
    let empty = dir.path().join("empty.mp4");
    drop(VideoWriter::create(&empty, VideoFormat::Mp4, 160, 120, 30).unwrap());
    assert!(!empty.exists());
    let v = VideoWriter::create(&empty, VideoFormat::Mp4, 160, 120, 30).unwrap();
    assert!(matches!(v.finish(), Err(VideoError::NoFrames { .. })));
    assert!(!empty.exists());
}

#[test]
fn bad_input_gives_clean_errors() {
    let dir = tempfile::tempdir().unwrap();
    // A parent that is a file, and a missing directory.
    let file = dir.path().join("plain.txt");
    std::fs::write(&file, b"x").unwrap();
    for path in [file.join("x.mp4"), dir.path().join("missing/dir/x.mp4")] {
        let e = VideoWriter::create(&path, VideoFormat::Mp4, 64, 48, 30).unwrap_err();
        assert!(matches!(e, VideoError::Create { .. }), "{e}");
        assert!(e.to_string().contains("x.mp4"), "{e}");
    }
    // The path is a directory.
    let e = VideoWriter::create(dir.path(), VideoFormat::Mp4, 64, 48, 30).unwrap_err();
    assert!(matches!(e, VideoError::Create { .. }), "{e}");

    let p = dir.path().join("v.mp4");
    for (w, h) in [
        (0, 48),
        (64, 0),
        (1, 1),
        (14, 48),
        (3841, 100),
        (2200, 2200),
        (100, 4000),
    ] {
        let e = VideoWriter::create(&p, VideoFormat::Mp4, w, h, 30).unwrap_err();
        assert!(matches!(e, VideoError::InvalidSize { .. }), "{w}x{h}: {e}");
    }
    for fps in [0, 1001] {
        let e = VideoWriter::create(&p, VideoFormat::Mp4, 64, 48, fps).unwrap_err();
        assert!(matches!(e, VideoError::InvalidFps { .. }), "{e}");
    }

    // A frame of the wrong size is refused; the writer goes on.
    let mut v = VideoWriter::create(&p, VideoFormat::Mp4, 64, 48, 30).unwrap();
    let e = v.push(&RgbaImage::new(65, 48)).unwrap_err();
    assert!(matches!(e, VideoError::FrameSize { index: 0, .. }), "{e}");
    v.push(&RgbaImage::new(64, 48)).unwrap();
    assert_eq!(v.finish().unwrap().frames, 1);
}

#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_an_error_not_a_panic() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        crate::skip::cannot_run("a_full_disk_is_an_error_not_a_panic", "no /dev/full");
        return;
    }
    let fs = frames(2, 64, 48);
    let mut v = VideoWriter::create(full, VideoFormat::Mp4, 64, 48, 30).unwrap();
    let mut failed = false;
    for f in fs.iter().cycle().take(40) {
        if let Err(e) = v.push(f) {
            assert!(matches!(e, VideoError::Io { .. }), "{e}");
            failed = true;
            break;
        }
    }
    let finished = v.finish();
    assert!(failed || finished.is_err());
}

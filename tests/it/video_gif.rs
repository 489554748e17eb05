//! GIF output: decodes back with the image crate to N frames of the right size and timing,
//! loops forever, is deterministic, takes odd sizes, and fails cleanly.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use image::codecs::gif::GifDecoder;
use image::{AnimationDecoder, Rgba, RgbaImage};
use pixytrack::output::draw::{draw_circle, draw_line};
use pixytrack::output::video::{VideoError, VideoFormat, VideoWriter};

/// Frames with few colours (so the GIF palette is exact) and some with many.
fn frame(k: u32, w: u32, h: u32, many_colours: bool) -> RgbaImage {
    let mut img = RgbaImage::from_pixel(w, h, Rgba([200, 200, 190, 255]));
    if many_colours {
        for (x, y, p) in img.enumerate_pixels_mut() {
            // A smooth two-way gradient: thousands of colours.
            let r = (x * 255 / w.max(1)) as u8;
            let g = (y * 255 / h.max(1)) as u8;
            *p = Rgba([r, g, (k * 20) as u8 + 60, 255]);
        }
    }
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    draw_circle(
        &mut img,
        (cx, cy),
        w.min(h) as f32 * 0.3,
        3.0,
        Rgba([20, 20, 20, 255]),
    );
    draw_line(
        &mut img,
        (k as f32 * 3.0, 0.0),
        (k as f32 * 3.0, h as f32),
        2.0,
        Rgba([255, 40, 40, 255]),
    );
    img
}

fn write_gif(path: &Path, frames: &[RgbaImage], fps: u32) -> pixytrack::output::video::VideoStats {
    let (w, h) = frames[0].dimensions();
    let mut v = VideoWriter::create(path, VideoFormat::Gif, w, h, fps).unwrap();
    for f in frames {
        v.push(f).unwrap();
    }
    v.finish().unwrap()
}

/// Decoded frames and their delays in ms.
fn read_gif(path: &Path) -> Vec<(RgbaImage, u32)> {
    let dec = GifDecoder::new(BufReader::new(File::open(path).unwrap())).unwrap();
    dec.into_frames()
        .collect_frames()
        .unwrap()
        .into_iter()
        .map(|f| {
            let (n, d) = f.delay().numer_denom_ms();
            (f.into_buffer(), n / d)
        })
        .collect()
}

#[test]
fn gif_decodes_to_the_frames_pushed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.gif");
    let n = 30;
    let fs: Vec<RgbaImage> = (0..n).map(|k| frame(k, 160, 120, false)).collect();
    let stats = write_gif(&path, &fs, 30);
    assert_eq!(stats.frames, u64::from(n));
    assert_eq!((stats.width, stats.height), (160, 120));
    assert_eq!(stats.bytes, std::fs::metadata(&path).unwrap().len());

    let got = read_gif(&path);
    assert_eq!(got.len(), n as usize);
    for (k, (img, _)) in got.iter().enumerate() {
        assert_eq!(img.dimensions(), (160, 120));
        // Few colours: the palette is exact, so the frame comes back unchanged.
        assert!(*img == fs[k], "frame {k} differs");
    }
    // Delays of 3 or 4 cs that add up to exactly n / fps = 1 s.
    let total: u32 = got.iter().map(|g| g.1).sum();
    assert_eq!(total, 1000);
    assert!(got.iter().all(|g| g.1 == 30 || g.1 == 40));

    // Loops forever: the NETSCAPE2.0 application extension with loop count 0.
    let bytes = std::fs::read(&path).unwrap();
    let at = bytes
        .windows(11)
        .position(|w| w == b"NETSCAPE2.0")
        .expect("loop extension");
    assert_eq!(&bytes[at + 11..at + 15], &[3, 1, 0, 0]);
    assert_eq!(bytes.last(), Some(&0x3b), "GIF trailer");
}

#[test]
fn many_colour_frames_are_quantised_close_to_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.gif");
    let fs: Vec<RgbaImage> = (0..4).map(|k| frame(k, 200, 150, true)).collect();
    write_gif(&path, &fs, 10);
    let got = read_gif(&path);
    assert_eq!(got.len(), 4);
    for (k, (img, delay)) in got.iter().enumerate() {
        assert_eq!(*delay, 100);
        let mut sum = 0u64;
        for (a, b) in img.pixels().zip(fs[k].pixels()) {
            for c in 0..3 {
                sum += u64::from(a[c].abs_diff(b[c]));
            }
        }
        let mean = sum as f64 / (200.0 * 150.0 * 3.0);
        assert!(mean < 8.0, "frame {k}: mean abs error {mean}");
        assert!(img.pixels().all(|p| p[3] == 255), "opaque");
    }
}

#[test]
fn gif_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let fs: Vec<RgbaImage> = (0..6).map(|k| frame(k, 120, 90, k % 2 == 0)).collect();
    write_gif(&dir.path().join("a.gif"), &fs, 25);
    write_gif(&dir.path().join("b.gif"), &fs, 25);
    let a = std::fs::read(dir.path().join("a.gif")).unwrap();
    let b = std::fs::read(dir.path().join("b.gif")).unwrap();
    assert!(a == b, "two encodes of the same frames differ");
}

#[test]
fn odd_and_tiny_sizes() {
    let dir = tempfile::tempdir().unwrap();
    for (w, h) in [(33, 17), (1, 1), (7, 300)] {
        let path = dir.path().join(format!("odd_{w}x{h}.gif"));
        let fs: Vec<RgbaImage> = (0..3).map(|k| frame(k, w, h, false)).collect();
        let stats = write_gif(&path, &fs, 20);
        assert_eq!((stats.width, stats.height), (w, h));
        let got = read_gif(&path);
        assert_eq!(got.len(), 3);
        assert!(got.iter().all(|g| g.0.dimensions() == (w, h)));
    }
}

#[test]
fn transparent_pixels_come_out_opaque() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("alpha.gif");
    let mut img = RgbaImage::from_pixel(20, 10, Rgba([10, 20, 30, 0]));
    img.put_pixel(3, 3, Rgba([200, 0, 0, 255]));
    write_gif(&path, &[img], 10);
    let got = read_gif(&path);
    assert_eq!(*got[0].0.get_pixel(0, 0), Rgba([10, 20, 30, 255]));
    assert_eq!(*got[0].0.get_pixel(3, 3), Rgba([200, 0, 0, 255]));
}

#[test]
fn gif_errors_and_drop() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain.txt");
    std::fs::write(&file, b"x").unwrap();
    let e = VideoWriter::create(file.join("x.gif"), VideoFormat::Gif, 64, 48, 10).unwrap_err();
    assert!(matches!(e, VideoError::Create { .. }), "{e}");
    let p = dir.path().join("v.gif");
    for (w, h) in [(0, 1), (1, 0), (65536, 10)] {
        let e = VideoWriter::create(&p, VideoFormat::Gif, w, h, 10).unwrap_err();
        assert!(matches!(e, VideoError::InvalidSize { .. }), "{e}");
    }
    for fps in [0, 101] {
        let e = VideoWriter::create(&p, VideoFormat::Gif, 8, 8, fps).unwrap_err();
        assert!(matches!(e, VideoError::InvalidFps { .. }), "{e}");
    }
    let mut v = VideoWriter::create(&p, VideoFormat::Gif, 8, 8, 10).unwrap();
    assert!(matches!(
        v.push(&RgbaImage::new(8, 9)),
        Err(VideoError::FrameSize { .. })
    ));

    // Dropped without finish: a complete GIF all the same.
    let dropped = dir.path().join("dropped.gif");
    {
        let mut v = VideoWriter::create(&dropped, VideoFormat::Gif, 40, 30, 10).unwrap();
        for k in 0..3 {
            v.push(&frame(k, 40, 30, false)).unwrap();
        }
    }
    assert_eq!(read_gif(&dropped).len(), 3);

    #[cfg(target_os = "linux")]
    if Path::new("/dev/full").exists() {
        let mut v = VideoWriter::create("/dev/full", VideoFormat::Gif, 300, 200, 10).unwrap();
        let f = frame(0, 300, 200, true);
        let mut failed = false;
        for _ in 0..20 {
            if let Err(e) = v.push(&f) {
                assert!(matches!(e, VideoError::Io { .. }), "{e}");
                failed = true;
                break;
            }
        }
        assert!(failed || v.finish().is_err());
    } else {
        crate::skip::cannot_run("gif full-disk case", "no /dev/full");
    }
}

//! Video output speed: compose one 640 x 480 frame, encode one frame to MP4 (H.264) and to GIF.
//!
//! `cargo bench --bench video`. Also prints the MP4 and GIF size of one second of the
//! synthetic scene at 640 x 480, 30 fps.

// criterion_group! defines an undocumented public function.
#![allow(missing_docs)]

use std::time::Duration;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use image::{Rgba, RgbaImage};
use pixytrack::output::compose::{compose_frame, InsetOverlay};
use pixytrack::output::draw::{draw_circle, draw_line};
use pixytrack::output::video::{VideoFormat, VideoWriter};

const W: u32 = 640;
const H: u32 = 480;
const FPS: u32 = 30;

/// Inputs of one frame: overview with the circle and the robot, three camera views with a
/// line, their overlays, a caption.
fn inputs(k: u32) -> (RgbaImage, [RgbaImage; 3], [InsetOverlay; 3], String) {
    let mut ov = RgbaImage::from_pixel(W, H, Rgba([200, 200, 190, 255]));
    let (cx, cy, r) = (W as f32 / 2.0, H as f32 / 2.0, H as f32 * 0.3);
    draw_circle(&mut ov, (cx, cy), r, 4.0, Rgba([20, 20, 20, 255]));
    let a = k as f32 * 0.05;
    draw_circle(
        &mut ov,
        (cx + r * a.cos(), cy - r * a.sin()),
        12.0,
        6.0,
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
        vectors: vec![main, [10.0, 10.0, 20.0, 40.0]],
        main: Some(main),
        intersections: vec![[gx, 26.0]],
        valid: true,
    };
    let caption = format!(
        "t {:.2} s  e1 0.012 m  e2 -0.034 m  e3 0.021 rad  v 0.71 m/s  w 1.02 rad/s",
        k as f32 / FPS as f32
    );
    (
        ov,
        [cam.clone(), cam.clone(), cam],
        [ovl.clone(), ovl.clone(), ovl],
        caption,
    )
}

fn frames(n: u32) -> Vec<RgbaImage> {
    (0..n)
        .map(|k| {
            let (ov, cams, ovl, cap) = inputs(k);
            compose_frame(&ov, &cams, &ovl, &cap)
        })
        .collect()
}

fn bytes_per_second(format: VideoFormat, fs: &[RgbaImage]) -> f64 {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join(format!("size.{format}"));
    let mut v = VideoWriter::create(&path, format, W, H, FPS).expect("create");
    for f in fs {
        v.push(f).expect("push");
    }
    let s = v.finish().expect("finish");
    s.bytes as f64 / s.duration_s
}

fn bench(c: &mut Criterion) {
    let fs = frames(2 * FPS);
    for format in [VideoFormat::Mp4, VideoFormat::Gif] {
        eprintln!(
            "{format} {W}x{H} at {FPS} fps: {:.1} KiB per second of video",
            bytes_per_second(format, &fs) / 1024.0
        );
    }

    let (ov, cams, ovl, cap) = inputs(7);
    c.bench_function("compose_frame 640x480", |b| {
        b.iter(|| compose_frame(black_box(&ov), &cams, &ovl, &cap))
    });

    for format in [VideoFormat::Mp4, VideoFormat::Gif] {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join(format!("bench.{format}"));
        let mut v = VideoWriter::create(&path, format, W, H, FPS).expect("create");
        let mut k = 0usize;
        c.bench_function(&format!("{format} push 640x480"), |b| {
            b.iter(|| {
                v.push(&fs[k % fs.len()]).expect("push");
                k += 1;
            })
        });
        let _ = v.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5));
    targets = bench
}
criterion_main!(benches);

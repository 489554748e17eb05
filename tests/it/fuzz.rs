//! A deterministic fuzz test of what users feed the simulator: mutated scenario files through
//! loading and validation (what `check` does), the accepted ones through a short run, and
//! mutated or random images through the extractor. Nothing may panic, hang or write outside
//! a temporary folder, and every refusal is one line. A controller arm runs 200 misbehaving
//! programs of both controller kinds (silence, floods, forks, bad replies, early exits):
//! each run ends `ok` or `controller_failed` in bounded time, leaves no process behind and
//! keeps `controller.log` under its limit.
//!
//! Every case derives its input from `SEED` and its index, so a failure names the case and
//! reproduces exactly: rerun with the same seed and look at case N.

use std::collections::BTreeSet;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use pixytrack::config::{PlantModel, Scenario, SensorModel};
use pixytrack::run::{run, RunOptions};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SEED: u64 = 0x5eed_f022;
const SCENARIO_CASES: u64 = 2400;
const RUNS: usize = 200;
/// Of the runs, how many keep their own plant and sensing (rapier, rendered cameras).
const FULL_PIPELINE_RUNS: usize = 6;
const IMAGE_CASES: u64 = 600;

fn rng(phase: u64, case: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(SEED ^ (phase << 56) ^ case)
}

/// The shipped scenario files, the texts mutations start from.
fn bases() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .chain(std::fs::read_dir(root.join("robustness")).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    let mut texts: Vec<String> = files
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    texts.push(String::new());
    texts.push("duration = 2.0\n".into());
    texts
}

const BAD_VALUES: &[&str] = &[
    "nan",
    "+nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e-300",
    "5e-324",
    "-1",
    "-0.0",
    "0",
    "0.0",
    "1",
    "2",
    "3",
    "7",
    "255",
    "256",
    "65536",
    "-9223372036854775808",
    "9223372036854775807",
    "18446744073709551616",
    "\"\"",
    "\"text\"",
    "\"../../outside\"",
    "true",
    "[]",
    "[1]",
    "[1, 2]",
    "[1, 2, 3, 4]",
    "[nan, nan]",
    "[1e308, 1e308]",
    "[-1, -1]",
    "[0, 0]",
    "[8192, 8192]",
    "[0.5, \"x\"]",
    "{}",
    "{ a = 1 }",
    "[[1], [2]]",
    "1979-05-27T07:32:00Z",
    "'''multi\nline'''",
    "\"camera_dead\"",
    "\"disc\"",
    "\"rect\"",
    "\"all\"",
];

const SETS: &[&str] = &[
    "duration=1e308",
    "duration=-1",
    "duration=nan",
    "duration=0.5",
    "seed=-1",
    "controller.gains=[1e308,1e308,1e308]",
    "controller.gains=[0,0,0]",
    "controller.gains[3]=1",
    "controller.gains[0]=nan",
    "controller.rate=0",
    "controller.rate=1e308",
    "sensors.model=camera",
    "sensors.model=truth",
    "sensors.model=nonsense",
    "sensors.resolution=[0,0]",
    "plant.model=kinematic",
    "plant.dt=1e-300",
    "plant.dt=nan",
    "floor.zones[0].mu=0.1",
    "floor.zones=[]",
    "faults[0].kind=glare",
    "chassis.mass=1e308",
    "chassis.mass=1e-300",
    "robot.start.theta_deg=1e308",
    "track.radius=1e308",
    "name=\"x\"",
    "nonexistent.key=1",
    "=1",
    "noequals",
    "a.b.c.d.e.f=1",
];

const FAULTS: &[&str] = &[
    "[[faults]]\nkind = \"camera_dead\"\nsensor = 2\nfrom = 1.0\nto = 3.0\n",
    "[[faults]]\nkind = \"lens_occlusion\"\nsensor = 1\ncoverage = 0.5\n",
    "[[faults]]\nkind = \"line_gap\"\nangle_deg = 90.0\nlength = 0.2\n",
    "[[faults]]\nkind = \"line_fade\"\ncontrast = 0.3\n",
    "[[faults]]\nkind = \"camera_noise\"\nsensor = \"all\"\nsigma = 0.1\n",
    "[[faults]]\nkind = \"glare\"\nsensor = 3\nradius = 0.2\n",
    "[[faults]]\nkind = \"light_level\"\nlevel = 0.3\n",
    "[[faults]]\nkind = \"floor_object\"\ncenter = [1.0, 1.0]\nradius = 0.05\n",
    "[[floor.zones]]\nshape = \"disc\"\ncenter = [2.0, 1.0]\nsize = [0.4]\nmu = 0.1\n",
    "[[floor.zones]]\nshape = \"rect\"\ncenter = [2.0, 3.0]\nsize = [0.5, 0.3]\nmu = 0.2\n",
];

/// One mutation of `text`.
fn mutate(text: &str, r: &mut ChaCha8Rng) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let value_lines: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            !l.starts_with('#') && !l.starts_with('[') && l.contains('=')
        })
        .collect();
    match r.gen_range(0..10) {
        // Delete a key (or any line).
        0 if !lines.is_empty() => {
            let i = r.gen_range(0..lines.len());
            let mut l = lines.clone();
            l.remove(i);
            l.join("\n") + "\n"
        }
        // A bad value for a key.
        1..=3 if !value_lines.is_empty() => {
            let i = *value_lines.choose(r).unwrap();
            let key = lines[i].split('=').next().unwrap();
            let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            l[i] = format!("{key}= {}", BAD_VALUES.choose(r).unwrap());
            l.join("\n") + "\n"
        }
        // Truncated.
        4 if !text.is_empty() => {
            let mut n = r.gen_range(0..text.len());
            while !text.is_char_boundary(n) {
                n -= 1;
            }
            text[..n].to_string()
        }
        // Random bytes spliced in (valid UTF-8 is kept so the TOML parser sees them).
        5 => {
            let mut b = text.as_bytes().to_vec();
            for _ in 0..r.gen_range(1..8) {
                let at = r.gen_range(0..=b.len());
                let c = [
                    b'[', b']', b'=', b'"', b'\n', b'{', b'.', b'-', b'e', 0, 0xff, b'#',
                ]
                .choose(r)
                .copied()
                .unwrap();
                b.insert(at, c);
            }
            String::from_utf8_lossy(&b).into_owned()
        }
        // A section duplicated.
        6 => {
            let sections: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].starts_with('['))
                .collect();
            match sections.choose(r) {
                Some(&i) => {
                    let end = (i + 1..lines.len())
                        .find(|&j| lines[j].starts_with('['))
                        .unwrap_or(lines.len());
                    format!("{text}\n{}\n", lines[i..end].join("\n"))
                }
                None => format!("{text}\n[robot]\n[robot]\n"),
            }
        }
        // A fault or zone, with one value out of range.
        7 => {
            let block = FAULTS.choose(r).unwrap();
            let bl: Vec<&str> = block.lines().collect();
            let mut bl: Vec<String> = bl.iter().map(|s| s.to_string()).collect();
            if r.gen_bool(0.7) {
                let i = r.gen_range(1..bl.len());
                let key = bl[i].split('=').next().unwrap().to_string();
                bl[i] = format!("{key}= {}", BAD_VALUES.choose(r).unwrap());
            }
            format!("{text}\n{}\n", bl.join("\n"))
        }
        // Deep nesting.
        8 => {
            let depth = r.gen_range(1..400);
            format!(
                "{text}\nnested = {}1{}\n",
                "[".repeat(depth),
                "]".repeat(depth)
            )
        }
        // Random bytes only.
        _ => {
            let n = r.gen_range(0..300);
            let b: Vec<u8> = (0..n).map(|_| r.gen()).collect();
            String::from_utf8_lossy(&b).into_owned()
        }
    }
}

/// A scenario case: its file text (maybe not UTF-8) and `--set` overrides.
fn scenario_case(bases: &[String], case: u64) -> (Vec<u8>, Vec<String>) {
    let mut r = rng(1, case);
    let mut text = bases.choose(&mut r).unwrap().clone();
    for _ in 0..r.gen_range(1..4) {
        text = mutate(&text, &mut r);
    }
    let sets = if r.gen_bool(0.15) {
        (0..r.gen_range(1..3))
            .map(|_| SETS.choose(&mut r).unwrap().to_string())
            .collect()
    } else {
        Vec::new()
    };
    let mut bytes = text.into_bytes();
    if r.gen_bool(0.02) {
        // Not UTF-8 at all.
        bytes.push(0xff);
    }
    (bytes, sets)
}

/// The top-level entries of the crate folder and of its `out/`, to see that nothing was
/// written there.
fn snapshot() -> BTreeSet<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut s = BTreeSet::new();
    for d in [root.to_path_buf(), root.join("out")] {
        if let Ok(rd) = std::fs::read_dir(&d) {
            for e in rd.flatten() {
                s.insert(e.path().display().to_string());
            }
        }
    }
    s
}

fn is_one_line(msg: &str) -> bool {
    !msg.contains('\n') && !msg.contains('\r')
}

#[derive(Default)]
struct Tally {
    accepted: usize,
    refused: usize,
    failures: Vec<String>,
}

#[test]
fn fuzz_scenarios_runs_and_images() {
    let started = Instant::now();
    let before = snapshot();
    let tmp = tempfile::tempdir().unwrap();
    let bases = bases();
    let mut t = Tally::default();
    let mut accepted: Vec<(u64, Scenario)> = Vec::new();

    // 1. Load and validate, as `check` does.
    for case in 0..SCENARIO_CASES {
        let (bytes, sets) = scenario_case(&bases, case);
        let path = tmp.path().join(format!("case{case}.toml"));
        std::fs::write(&path, &bytes).unwrap();
        let t0 = Instant::now();
        let res = catch_unwind(|| {
            pixytrack::input::check_scenario_file(&path)
                .map_err(|e| e.to_string())
                .and_then(|()| Scenario::load(&path, &sets).map_err(|e| e.to_string()))
        });
        let took = t0.elapsed();
        match res {
            Err(_) => t.failures.push(format!("scenario case {case}: panicked")),
            Ok(Ok(sc)) => {
                t.accepted += 1;
                accepted.push((case, sc));
            }
            Ok(Err(msg)) => {
                t.refused += 1;
                if !is_one_line(&msg) {
                    t.failures.push(format!(
                        "scenario case {case}: a multi-line refusal {msg:?}"
                    ));
                }
                if msg.len() > 2000 {
                    t.failures.push(format!(
                        "scenario case {case}: a {} byte message",
                        msg.len()
                    ));
                }
            }
        }
        if took > Duration::from_secs(2) {
            t.failures
                .push(format!("scenario case {case}: took {took:?}"));
        }
    }

    // 2. Short runs of accepted scenarios.
    let mut runs = 0;
    let mut full = 0;
    let mut skipped_long = 0;
    let mut outcomes = std::collections::BTreeMap::<String, usize>::new();
    for (case, sc) in &accepted {
        if runs >= RUNS {
            break;
        }
        let mut sc = sc.clone();
        sc.duration = sc.duration.min(0.5);
        let light_camera = sc.sensors.resolution[0] <= 316
            && sc.sensors.resolution[1] <= 208
            && sc.floor.size[0] * sc.floor.size[1] <= 25.0
            && sc.floor.image.is_none();
        let keep_own = full < FULL_PIPELINE_RUNS
            && runs % 25 == 0
            && sc.sensors.model == SensorModel::Camera
            && light_camera;
        if keep_own {
            full += 1;
        } else {
            if runs % 10 != 5 {
                sc.plant.model = PlantModel::Kinematic;
            }
            sc.sensors.model = SensorModel::Truth;
        }
        if sc.validate().is_err() {
            continue;
        }
        // Runs asked to make millions of steps or rows are long by request, not hangs.
        let steps = sc.duration / sc.plant.dt;
        let ticks = sc.duration * sc.controller.rate.max(sc.sensors.rate);
        if steps > 2e5 || ticks > 2e4 {
            skipped_long += 1;
            continue;
        }
        runs += 1;
        let stop = Arc::new(AtomicBool::new(false));
        let opts = RunOptions {
            out_dir: (runs % 8 == 0).then(|| tmp.path().join(format!("run{case}"))),
            plots: runs % 16 == 0,
            stop: Some(stop.clone()),
            ..RunOptions::in_memory()
        };
        let watchdog = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let t0 = Instant::now();
                while t0.elapsed() < Duration::from_secs(30) {
                    std::thread::sleep(Duration::from_millis(20));
                    if stop.load(Ordering::Relaxed) {
                        return false;
                    }
                }
                stop.store(true, Ordering::Relaxed);
                true
            })
        };
        let t0 = Instant::now();
        let res = catch_unwind(AssertUnwindSafe(|| run(&sc, &opts, |_| {})));
        let took = t0.elapsed();
        let fired = !stop.swap(true, Ordering::Relaxed) && watchdog.join().unwrap_or(false);
        match res {
            Err(_) => t.failures.push(format!("run of case {case}: panicked")),
            Ok(Ok(r)) => *outcomes.entry(r.summary.outcome).or_default() += 1,
            Ok(Err(e)) => {
                let msg = e.to_string();
                *outcomes.entry("error".into()).or_default() += 1;
                if !is_one_line(&msg) {
                    t.failures
                        .push(format!("run of case {case}: a multi-line error {msg:?}"));
                }
            }
        }
        if fired || took > Duration::from_secs(30) {
            t.failures
                .push(format!("run of case {case}: took {took:?} (hang?)"));
        }
    }

    // 3. Images through the extractor.
    let mut frames_ok = 0;
    let mut frames_refused = 0;
    let base_png = frame_png(&mut rng(3, 0), 316, 208);
    for case in 0..IMAGE_CASES {
        let mut r = rng(2, case);
        let (bytes, resize) = image_case(&mut r, &base_png);
        let path = PathBuf::from(format!("image{case}.png"));
        let t0 = Instant::now();
        let res = catch_unwind(|| {
            let f =
                pixytrack::input::decode_frame(&path, &bytes, resize).map_err(|e| e.to_string())?;
            let params = pixytrack::vision::PixyParams::default();
            pixytrack::vision::extract_images(&[f.image.clone(), f.image], &params, 60.0)
                .map_err(|e| e.to_string())
        });
        let took = t0.elapsed();
        match res {
            Err(_) => t.failures.push(format!("image case {case}: panicked")),
            Ok(Ok(_)) => frames_ok += 1,
            Ok(Err(msg)) => {
                frames_refused += 1;
                if !is_one_line(&msg) {
                    t.failures
                        .push(format!("image case {case}: a multi-line refusal {msg:?}"));
                }
            }
        }
        if took > Duration::from_secs(5) {
            t.failures.push(format!("image case {case}: took {took:?}"));
        }
    }

    drop(tmp);
    let after = snapshot();
    eprintln!(
        "fuzz (seed {SEED:#x}): {SCENARIO_CASES} scenario files, {} accepted, {} refused \
         {runs} runs ({full} with the \
         full pipeline; {skipped_long} long-by-request skipped), outcomes {outcomes:?}; \
         {IMAGE_CASES} images, {frames_ok} extracted, {frames_refused} refused; {:.1} s",
        t.accepted,
        t.refused,
        started.elapsed().as_secs_f64()
    );
    assert!(t.failures.is_empty(), "{:#?}", t.failures);
    assert_eq!(
        before, after,
        "something was written outside the temporary folder"
    );
    assert!(
        t.accepted >= RUNS,
        "only {} scenario files accepted",
        t.accepted
    );
    assert_eq!(runs, RUNS, "{skipped_long} skipped as long");
    assert!(full >= 3, "only {full} full-pipeline runs");
    assert!(
        frames_ok >= 100 && frames_refused >= 100,
        "{frames_ok} / {frames_refused}"
    );
}

/// A Pixy2-sized frame: a bright floor with a dark line at a random place and angle.
fn frame_png(r: &mut ChaCha8Rng, w: u32, h: u32) -> Vec<u8> {
    let (a, b, c) = (
        r.gen_range(-1.0..1.0),
        r.gen_range(-1.0..1.0),
        r.gen_range(-100.0..100.0),
    );
    let img = image::RgbaImage::from_fn(w, h, |x, y| {
        let d = (a * f64::from(x) + b * f64::from(y) + c).abs() / (a * a + b * b).sqrt().max(1e-9);
        let v = if d < 6.0 { 30 } else { 210 };
        image::Rgba([v, v, v, 255])
    });
    encode(
        &image::DynamicImage::ImageRgba8(img),
        image::ImageFormat::Png,
    )
}

fn encode(img: &image::DynamicImage, fmt: image::ImageFormat) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, fmt).unwrap();
    out.into_inner()
}

/// One image case: its bytes and whether `--resize` is given.
fn image_case(r: &mut ChaCha8Rng, base: &[u8]) -> (Vec<u8>, bool) {
    let resize = r.gen_bool(0.5);
    let bytes = match r.gen_range(0..8) {
        // A well-formed frame.
        0 => frame_png(r, 316, 208),
        // Another size, format or colour type.
        1 => {
            let (w, h) = (r.gen_range(1..700), r.gen_range(1..500));
            let img = image::DynamicImage::ImageRgb8(image::RgbImage::from_fn(w, h, |x, y| {
                image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x ^ y) % 256) as u8])
            }));
            let fmt = *[
                image::ImageFormat::Png,
                image::ImageFormat::Jpeg,
                image::ImageFormat::Gif,
            ]
            .choose(r)
            .unwrap();
            let img = if r.gen_bool(0.3) && fmt != image::ImageFormat::Gif {
                image::DynamicImage::ImageLuma8(img.to_luma8())
            } else {
                img
            };
            encode(&img, fmt)
        }
        // Bits flipped in a valid frame.
        2 | 3 => {
            let mut b = base.to_vec();
            for _ in 0..r.gen_range(1..20) {
                let i = r.gen_range(0..b.len());
                b[i] ^= 1 << r.gen_range(0..8);
            }
            b
        }
        // Truncated.
        4 => base[..r.gen_range(0..base.len())].to_vec(),
        // A header that claims a huge image.
        5 => {
            let mut b = base.to_vec();
            // IHDR width and height are at bytes 16..24 of a PNG.
            let (w, h): (u32, u32) = (r.gen_range(1..u32::MAX / 2), r.gen_range(1..u32::MAX / 2));
            b[16..20].copy_from_slice(&w.to_be_bytes());
            b[20..24].copy_from_slice(&h.to_be_bytes());
            b
        }
        // Random bytes, some with an image signature in front.
        6 => {
            let n = r.gen_range(0..4000);
            let mut b: Vec<u8> = match r.gen_range(0..3) {
                0 => b"\x89PNG\r\n\x1a\n".to_vec(),
                1 => vec![0xff, 0xd8, 0xff],
                _ => b"GIF89a".to_vec(),
            };
            b.extend((0..n).map(|_| r.gen::<u8>()));
            b
        }
        _ => (0..r.gen_range(0..2000)).map(|_| r.gen::<u8>()).collect(),
    };
    (bytes, resize)
}

/// Misbehaving controller programs, both kinds, from a seeded generator.
const CONTROLLER_CASES: u64 = 200;

/// A reply that drives the robot straight on at 10 rad/s per wheel.
const REPLY: &str = r#"{"w_left": 10, "w_right": 10}"#;

/// One generated program: (kind, command, whether it must end `ok`, whether it must end
/// `controller_failed`, a name for messages). The marker is in every process's command line.
fn controller_case(
    r: &mut ChaCha8Rng,
    case: u64,
    marker: &str,
    python: bool,
) -> (String, Vec<String>, Option<&'static str>, String) {
    let k = r.gen_range(1..6);
    let loop_sh = format!("while read t; do echo '{REPLY}'; done");
    let counted = |body: &str| {
        format!("read h; i=0; while read t; do i=$((i+1)); if [ $i -gt {k} ]; then {body}; fi; echo '{REPLY}'; done")
    };
    let setsid = "if command -v setsid >/dev/null; then S=setsid; else S=; fi; ";
    let forks = [
        "(while :; do sleep 1; done) &".to_string(),
        "(exec </dev/null >/dev/null 2>&1; while :; do sleep 1; done) &".to_string(),
        format!("{setsid}$S sh -c 'while :; do sleep 1; done' {marker} &"),
        format!(
            "{setsid}$S sh -c 'while :; do sleep 1; done' {marker} </dev/null >/dev/null 2>&1 &"
        ),
        format!("sh -c 'sh -c \"while :; do sleep 1; done\" {marker} & exit 0' {marker}"),
    ];
    let sh = |script: String| {
        vec![
            "sh".to_string(),
            "-c".to_string(),
            script,
            marker.to_string(),
        ]
    };
    if case.is_multiple_of(2) || !python {
        let bad = [
            "[1, 2]".to_string(),
            r#"{"w_left": NaN, "w_right": 0}"#.to_string(),
            r#"{"w_left": 1}"#.to_string(),
            r#"{"w_left": 1e999, "w_right": 0}"#.to_string(),
            "not json".to_string(),
            r#"{"w_left": 1, "w_right": 1, "x": 2}"#.to_string(),
            format!(
                r#"{{"w_left": 1, "w_right": 1, "log": {{{}}}}}"#,
                (0..300)
                    .map(|i| format!(r#""n{i}": 1"#))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ];
        let (name, script, want) = match r.gen_range(0..10) {
            0 => ("ok".into(), format!("read h; {loop_sh}"), Some("ok")),
            1 => (
                "ignores end".into(),
                format!(
                    r#"read h; while read t; do case "$t" in *'"end"'*) sleep 1000;; esac; echo '{REPLY}'; done"#
                ),
                Some("ok"),
            ),
            2 => (
                format!("silent after {k}"),
                counted("sleep 1000"),
                Some("controller_failed"),
            ),
            3 => {
                let n = r.gen_range(1_000..300_000);
                (
                    format!("{n} bytes of stderr a tick"),
                    // The flood is made once, then written by the shell's own printf each
                    // tick: two processes spawned per tick made the reply miss a short
                    // timeout on a loaded machine, with the drain working.
                    format!("s=$(head -c {n} /dev/zero | tr '\\0' x); read h; while read t; do printf '%s' \"$s\" >&2; echo '{REPLY}'; done"),
                    Some("ok"),
                )
            }
            4 => (
                "floods stdout".into(),
                "read h; yes".into(),
                Some("controller_failed"),
            ),
            5 => {
                let f = forks.choose(r).unwrap().clone();
                let exit = r.gen_bool(0.5);
                let tail = if exit {
                    counted("exit 3")
                } else {
                    format!("read h; {loop_sh}")
                };
                (
                    format!("forks `{f}`, exits: {exit}"),
                    format!("{f}\n{tail}"),
                    Some(if exit { "controller_failed" } else { "ok" }),
                )
            }
            6 => {
                let b = bad.choose(r).unwrap().clone();
                let mut bb = b.replace('\'', "'\\''");
                bb.truncate(bb.len().min(5000));
                (
                    format!("replies {}", &b[..b.len().min(40)]),
                    counted(&format!("echo '{bb}'; continue")),
                    Some("controller_failed"),
                )
            }
            7 => {
                let how = ["exit 3", "kill -SEGV $$", "exit 0"]
                    .choose(r)
                    .unwrap()
                    .to_string();
                (
                    format!("{how} after {k}"),
                    counted(&how),
                    Some("controller_failed"),
                )
            }
            8 => (
                "closes stdout".into(),
                "read h; exec 1>&-; sleep 1000".into(),
                Some("controller_failed"),
            ),
            _ => (
                "a line over 1 MiB".into(),
                counted("head -c 1100000 /dev/zero | tr '\\0' x; echo; continue"),
                Some("controller_failed"),
            ),
        };
        return ("external".into(), sh(script), want, name);
    }
    let py_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("python");
    let prelude = format!(
        "import sys, os, time, socket, subprocess\nsys.path.insert(0, {:?})\nimport pixy, motors\nM = sys.argv[1]\n",
        py_dir.display().to_string()
    );
    let drive = "c = pixy.Pixy2(1)\nc.init()\nwhile True:\n    c.line_get_main_features()\n    motors.set_wheels(10, 10)\n";
    let (name, body, want): (String, String, Option<&'static str>) = match r.gen_range(0..10) {
        0 => ("ok".into(), drive.into(), Some("ok")),
        1 => ("never synchronises after its first tick".into(), "c = pixy.Pixy2(1)\nc.init()\nmotors.set_wheels(10, 10)\nwhile True:\n    c.get_version()\n".into(), Some("controller_failed")),
        2 => (format!("silent after {k}"), format!("for i in range({k}):\n    motors.set_wheels(10, 10)\ntime.sleep(1000)\n"), Some("controller_failed")),
        3 => ("malformed motor line".into(), "motors.set_wheels(10, 10)\nmotors._send({'w_left': 1})\n".into(), Some("controller_failed")),
        4 => (
            "a motor line over 64 KiB".into(),
            "k = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)\nk.connect(os.environ['PIXYTRACK_MOTORS'])\nk.sendall(b'{\"pad\": \"' + b'x' * 70000 + b'\"}\\n')\ntime.sleep(1000)\n".into(),
            Some("controller_failed"),
        ),
        5 => (
            "40 connections".into(),
            "ks = []\nfor i in range(40):\n    k = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)\n    k.connect(os.environ['PIXYTRACK_MOTORS'])\n    ks.append(k)\nwhile True:\n    motors.set_wheels(10, 10)\n".into(),
            Some("controller_failed"),
        ),
        6 => (format!("exits after {k}"), format!("for i in range({k}):\n    motors.set_wheels(10, 10)\nsys.exit(3)\n"), Some("controller_failed")),
        7 => (
            "its child drives on".into(),
            "motors.set_wheels(10, 10)\nif os.fork() == 0:\n    time.sleep(0.1)\n    while True:\n        motors.set_wheels(10, 10)\nos._exit(0)\n".into(),
            Some("controller_failed"),
        ),
        8 => {
            let setsid = r.gen_bool(0.5);
            let closed = r.gen_bool(0.5);
            let io = if closed { ", stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL" } else { "" };
            (
                format!("forks (setsid {setsid}, pipes closed {closed})"),
                format!("subprocess.Popen([sys.executable, '-c', 'import time\\nwhile True: time.sleep(1)', M], start_new_session={}{io})\n{drive}", if setsid { "True" } else { "False" }),
                Some("ok"),
            )
        }
        _ => {
            let n = r.gen_range(1_000..100_000);
            (format!("{n} bytes of stdout a tick"), format!("c = pixy.Pixy2(1)\nc.init()\nwhile True:\n    sys.stdout.write('y' * {n} + '\\n')\n    c.line_get_main_features()\n    motors.set_wheels(10, 10)\n"), Some("ok"))
        }
    };
    (
        "pixy2".into(),
        vec![
            "python3".into(),
            "-c".into(),
            format!("{prelude}{body}"),
            marker.to_string(),
        ],
        want,
        name,
    )
}

#[test]
fn fuzz_controller_programs() {
    let python = std::process::Command::new("python3")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !python {
        crate::skip::cannot_run(
            "fuzz_controller_programs (pixy2 half)",
            "python3 is not installed",
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let next = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let failures = Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let worst = Arc::new(std::sync::Mutex::new(0.0f64));
    let workers: Vec<_> = (0..3)
        .map(|_| {
            let (next, failures, worst) = (next.clone(), failures.clone(), worst.clone());
            let root = dir.path().to_path_buf();
            std::thread::spawn(move || loop {
                let case = next.fetch_add(1, Ordering::SeqCst);
                if case >= CONTROLLER_CASES {
                    return;
                }
                let mut r = rng(7, case);
                let marker = format!("pixytrack-fuzz-{}-{case}-x", std::process::id());
                let (kind, cmd, want, name) = controller_case(&mut r, case, &marker, python);
                // A short timeout where the program must fail by it; a longer one where it
                // must keep up, so that a loaded machine does not turn an `ok` into a timeout.
                let timeout_ms = if want == Some("ok") {
                    r.gen_range(1000..2000)
                } else {
                    r.gen_range(100..400)
                };
                let log_limit = r.gen_range(1_000..200_000u64);
                let sets = vec![
                    format!(
                        "sensors.model={}",
                        if kind == "external" {
                            "truth"
                        } else {
                            "geometric"
                        }
                    ),
                    "plant.model=kinematic".to_string(),
                    "duration=0.2".to_string(),
                    format!("controller.kind={kind}"),
                    format!("controller.timeout_ms={timeout_ms}"),
                    format!("controller.log_limit={log_limit}"),
                    format!(
                        "controller.command={}",
                        serde_json::to_string(&cmd).unwrap()
                    ),
                ];
                let fail = |msg: String| {
                    failures
                        .lock()
                        .unwrap()
                        .push(format!("case {case} ({kind}, {name}): {msg}"))
                };
                let sc = match Scenario::builtin("paper-fig5", &sets) {
                    Ok(sc) => sc,
                    Err(e) => {
                        fail(format!("refused: {e}"));
                        continue;
                    }
                };
                let out = root.join(format!("c{case}"));
                let opts = RunOptions {
                    out_dir: Some(out.clone()),
                    plots: false,
                    video: None,
                    ..RunOptions::in_memory()
                };
                let t0 = Instant::now();
                let res = run(&sc, &opts, |_| {});
                let took = t0.elapsed().as_secs_f64();
                match res {
                    Err(e) => fail(format!("the run failed: {e}")),
                    Ok(rep) => {
                        let o = rep.summary.outcome.as_str();
                        if o != "ok" && o != "controller_failed" {
                            fail(format!("outcome {o}"));
                        } else if want.is_some_and(|w| w != o) {
                            fail(format!(
                                "outcome {o}, wanted {want:?}: {:?}",
                                rep.summary.controller_failure
                            ));
                        }
                    }
                }
                // The timeout once, the 2 s a program may take to exit (after `end`, or
                // after closing its stdout), 1 s, and 4 s for an interpreter's start on a
                // loaded machine (the first reply may take 10 s: no case is silent then).
                let bound = f64::from(timeout_ms) / 1000.0 + 2.0 + 1.0 + 4.0;
                {
                    let mut w = worst.lock().unwrap();
                    *w = w.max(took - f64::from(timeout_ms) / 1000.0);
                }
                if took > bound {
                    fail(format!("took {took:.2} s (timeout_ms = {timeout_ms})"));
                }
                let log_len = std::fs::metadata(out.join("controller.log")).map_or(0, |m| m.len());
                if log_len > log_limit + 400 {
                    fail(format!(
                        "controller.log has {log_len} bytes, the limit is {log_limit}"
                    ));
                }
                let t1 = Instant::now();
                let mut left = crate::skip::marked_processes(&marker);
                while !left.is_empty() && t1.elapsed() < Duration::from_secs(5) {
                    std::thread::sleep(Duration::from_millis(50));
                    left = crate::skip::marked_processes(&marker);
                }
                if !left.is_empty() {
                    for p in &left {
                        let _ = std::process::Command::new("kill")
                            .args(["-KILL", &p.to_string()])
                            .status();
                    }
                    fail(format!("processes survived: {left:?}"));
                }
                let _ = std::fs::remove_dir_all(&out);
            })
        })
        .collect();
    for w in workers {
        w.join().unwrap();
    }
    let f = failures.lock().unwrap();
    eprintln!(
        "fuzz_controller_programs: {CONTROLLER_CASES} programs, the slowest ended {:.2} s after its timeout",
        *worst.lock().unwrap()
    );
    assert!(
        f.is_empty(),
        "{} of {CONTROLLER_CASES} cases failed:\n{}",
        f.len(),
        f.join("\n")
    );
}

//! `run.mcap`, read back with the `mcap` crate: every channel and schema, one message per
//! camera frame and per control tick, simulated log times, the images the extractor saw, the
//! vectors drawn where the features put them, a killed run readable up to its last chunk, and
//! the same run giving the same bytes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use foxglove::messages::{ImageAnnotations, RawImage, SceneUpdate};
use foxglove::Decode;
use pixytrack::config::Scenario;
use pixytrack::output::folder::STAGING_DIR;
use pixytrack::output::mcap::messages::{grid_to_image, nanos};
use pixytrack::output::mcap::FILE_NAME;
use pixytrack::render::AdapterPreference;
use pixytrack::run::{run, RunOptions, RunReport};
use pixytrack::sim::Simulation;

/// One message as read back: topic, log time (ns), sequence, bytes.
struct Msg {
    topic: String,
    log_time: u64,
    sequence: u32,
    data: Vec<u8>,
}

/// Schema name and encoding, and message encoding, per topic.
type Channels = BTreeMap<String, (String, String, String)>;

/// Reads every message of an MCAP file from the start, up to the end or to the first record
/// that cannot be read (a file cut off by a kill); says whether it stopped early.
fn read(bytes: &[u8]) -> (Vec<Msg>, Channels, bool) {
    let mut msgs = Vec::new();
    let mut channels = Channels::new();
    let mut cut = false;
    let stream = ::mcap::MessageStream::new_with_options(
        bytes,
        ::mcap::read::Options::IgnoreEndMagic.into(),
    )
    .expect("the file starts with the MCAP magic");
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(_) => {
                cut = true;
                break;
            }
        };
        let s = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        channels.insert(
            m.channel.topic.clone(),
            (
                s.name.clone(),
                s.encoding.clone(),
                m.channel.message_encoding.clone(),
            ),
        );
        msgs.push(Msg {
            topic: m.channel.topic.clone(),
            log_time: m.log_time,
            sequence: m.sequence,
            data: m.data.into_owned(),
        });
    }
    (msgs, channels, cut)
}

fn on<'a>(msgs: &'a [Msg], topic: &str) -> impl Iterator<Item = &'a Msg> + 'a {
    let topic = topic.to_string();
    msgs.iter().filter(move |m| m.topic == topic)
}

fn json(m: &Msg) -> serde_json::Value {
    serde_json::from_slice(&m.data).expect("a JSON message")
}

/// The number `key` of a flat JSON message, parsed from its text with Rust's exact parser
/// (the JSON reader's float parsing may be one unit in the last place off).
fn number(m: &Msg, key: &str) -> f64 {
    let text = std::str::from_utf8(&m.data).unwrap();
    let at = text.find(&format!("\"{key}\":")).unwrap() + key.len() + 3;
    let end = text[at..].find([',', '}']).unwrap();
    text[at..at + end].parse().unwrap()
}

/// paper-fig5 for `duration` s with the kinematic plant and `sensors` sensing, MCAP on.
fn scenario(sensors: &str, duration: f64, extra: &[&str]) -> Scenario {
    let mut sets = vec![
        format!("sensors.model={sensors}"),
        "plant.model=kinematic".to_string(),
        format!("duration={duration}"),
        "output.mcap=true".to_string(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    Scenario::builtin("paper-fig5", &sets).unwrap()
}

/// Runs `sc` into `out` (no plots, no video), every row kept.
fn run_into(sc: &Scenario, out: &Path) -> RunReport {
    run(
        sc,
        &RunOptions {
            out_dir: Some(out.to_path_buf()),
            plots: false,
            ..RunOptions::with_rows()
        },
        |_| {},
    )
    .unwrap()
}

const CAMERA_TOPICS: [&str; 4] = ["image", "calibration", "annotations", "features"];

/// The channels of a run, with the default (`CompressedImage`) camera images.
fn expected_channels(cameras: bool) -> Channels {
    expected_channels_with(cameras, "foxglove.CompressedImage")
}

/// The channels of a run whose `/pixyN/image` schema is `image`.
fn expected_channels_with(cameras: bool, image: &str) -> Channels {
    let mut c = Channels::new();
    let p = |s: &str| {
        (
            s.to_string(),
            "protobuf".to_string(),
            "protobuf".to_string(),
        )
    };
    let j = |s: &str| (s.to_string(), "jsonschema".to_string(), "json".to_string());
    c.insert("/tf".into(), p("foxglove.FrameTransforms"));
    c.insert("/scene".into(), p("foxglove.SceneUpdate"));
    c.insert("/log".into(), p("foxglove.Log"));
    c.insert("/errors".into(), j("pixytrack.Errors"));
    c.insert("/wheels".into(), j("pixytrack.Wheels"));
    c.insert("/odometry".into(), j("pixytrack.Odometry"));
    if cameras {
        for n in 1..=3 {
            c.insert(format!("/pixy{n}/image"), p(image));
            c.insert(
                format!("/pixy{n}/calibration"),
                p("foxglove.CameraCalibration"),
            );
            c.insert(
                format!("/pixy{n}/annotations"),
                p("foxglove.ImageAnnotations"),
            );
            c.insert(format!("/pixy{n}/features"), j("pixytrack.Features"));
        }
    }
    c
}

/// Per channel: sequence numbers 0, 1, 2, ... and log times that never go back.
fn assert_ordered(msgs: &[Msg]) {
    let mut last: BTreeMap<&str, (u32, u64)> = BTreeMap::new();
    for m in msgs {
        if let Some(&(seq, t)) = last.get(m.topic.as_str()) {
            assert_eq!(m.sequence, seq + 1, "{}", m.topic);
            assert!(m.log_time >= t, "{}: {} after {}", m.topic, m.log_time, t);
        } else {
            assert_eq!(m.sequence, 0, "{}", m.topic);
        }
        last.insert(&m.topic, (m.sequence, m.log_time));
    }
}

/// The camera frames of a run of `sc` (no MCAP: its own simulation), as the extractor saw
/// them: (time, images, features) per frame. The cameras run at the control rate here, so
/// each row follows one frame.
fn frames_of(sc: &Scenario) -> Vec<pixytrack::sensing::CameraFrame> {
    let mut sim = Simulation::new(sc, AdapterPreference::Auto).unwrap();
    let mut out = Vec::new();
    while sim.next_row().unwrap().is_some() {
        let f = sim
            .sensing()
            .camera_frame()
            .expect("camera sensing renders");
        if out
            .last()
            .is_none_or(|l: &pixytrack::sensing::CameraFrame| l.t < f.t)
        {
            out.push(f.clone());
        }
    }
    out
}

/// The full pipeline: every channel and schema; one image, calibration, annotation and
/// feature message per camera and frame, one `/tf`, `/errors`, `/wheels`, `/odometry` per
/// control tick, at the row's simulated time; the images are the frames the extractor saw
/// (the same pixels, as `[output] images = "raw"` keeps them), the annotations draw the
/// extractor's vectors.
#[test]
fn camera_run_has_every_channel_frame_and_tick() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("camera", 1.5, &["output.images=raw"]);
    let out = tmp.path().join("run");
    let report = run_into(&sc, &out);
    let bytes = std::fs::read(out.join(FILE_NAME)).unwrap();
    let (msgs, channels, cut) = read(&bytes);
    assert!(!cut);
    assert_eq!(channels, expected_channels_with(true, "foxglove.RawImage"));
    assert_ordered(&msgs);
    // The summary section and its statistics are there.
    let summary = ::mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.stats.unwrap().message_count, msgs.len() as u64);

    let rows = &report.rows;
    assert_eq!(rows.len(), 91);
    for topic in ["/tf", "/errors", "/wheels", "/odometry"] {
        let times: Vec<u64> = on(&msgs, topic).map(|m| m.log_time).collect();
        let want: Vec<u64> = rows.iter().map(|r| nanos(r.t)).collect();
        assert_eq!(times, want, "{topic}");
    }
    for (m, r) in on(&msgs, "/errors").zip(rows) {
        let v = json(m);
        assert_eq!(number(m, "e1").to_bits(), r.e[0].to_bits());
        assert_eq!(number(m, "e2_true").to_bits(), r.e_true[1].to_bits());
        assert_eq!(number(m, "s3").to_bits(), r.s[2].to_bits());
        assert_eq!(number(m, "w").to_bits(), r.w.to_bits());
        assert_eq!(v["estimate_mode"], r.estimate_mode);
    }
    for (m, r) in on(&msgs, "/wheels").zip(rows) {
        assert_eq!(json(m)["enc_left"].as_i64().unwrap(), r.encoder[1]);
    }
    // /tf: world -> robot is the row's pose; the cameras hang below the robot.
    for (m, r) in on(&msgs, "/tf").zip(rows) {
        let tf = foxglove::messages::FrameTransforms::decode(&m.data[..]).unwrap();
        let frames: Vec<(&str, &str)> = tf
            .transforms
            .iter()
            .map(|t| (t.parent_frame_id.as_str(), t.child_frame_id.as_str()))
            .collect();
        assert_eq!(
            frames,
            [
                ("world", "robot"),
                ("robot", "pixy1"),
                ("robot", "pixy2"),
                ("robot", "pixy3")
            ]
        );
        // The chassis' logged height and attitude (Rz(theta) Ry(pitch) Rx(roll)).
        let p = tf.transforms[0].translation.unwrap();
        assert_eq!((p.x, p.y, p.z), (r.x, r.y, r.z));
        let q = tf.transforms[0].rotation.unwrap();
        let want = nalgebra::UnitQuaternion::from_euler_angles(r.roll, r.pitch, r.theta);
        let d = (q.w - want.w).abs()
            + (q.x - want.i).abs()
            + (q.y - want.j).abs()
            + (q.z - want.k).abs();
        assert!(d < 1e-12, "{q:?} vs {want:?}");
        assert_eq!(tf.transforms[1].translation.unwrap().z, sc.sensors.height);
    }

    // One message per camera frame (91 frames at 60 Hz over 1.5 s, from t = 0).
    let frames = frames_of(&sc);
    assert_eq!(frames.len(), 91);
    for i in 0..3 {
        for name in CAMERA_TOPICS {
            let topic = format!("/pixy{}/{name}", i + 1);
            let times: Vec<u64> = on(&msgs, &topic).map(|m| m.log_time).collect();
            let want: Vec<u64> = frames.iter().map(|f| nanos(f.t)).collect();
            assert_eq!(times, want, "{topic}");
        }
        let images: Vec<&Msg> = on(&msgs, &format!("/pixy{}/image", i + 1)).collect();
        let anns: Vec<&Msg> = on(&msgs, &format!("/pixy{}/annotations", i + 1)).collect();
        let feats: Vec<&Msg> = on(&msgs, &format!("/pixy{}/features", i + 1)).collect();
        let mut mains = 0;
        for (k, f) in frames.iter().enumerate() {
            // The same pixels as the frame the extractor saw (alpha dropped).
            let img = RawImage::decode(&images[k].data[..]).unwrap();
            let want = &f.images[i];
            assert_eq!((img.width, img.height), want.dimensions());
            assert_eq!(
                (img.encoding.as_str(), img.step),
                ("rgb8", 3 * want.width())
            );
            let rgb: Vec<u8> = want
                .as_raw()
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect();
            assert!(img.data[..] == rgb[..], "pixy{} frame {k}", i + 1);
            // The features are the extractor's.
            assert_eq!(
                json(feats[k]),
                serde_json::to_value(&f.features[i]).unwrap()
            );
            // The main vector's line runs from its tail to its head.
            let a = ImageAnnotations::decode(&anns[k].data[..]).unwrap();
            if let Some(v) = &f.features[i].main {
                mains += 1;
                let size = [want.width(), want.height()];
                let tail = grid_to_image(f64::from(v.x0), f64::from(v.y0), size);
                let head = grid_to_image(f64::from(v.x1), f64::from(v.y1), size);
                assert_eq!(a.points[0].points, vec![tail, head]);
                assert_eq!(a.points[1].points[1], head, "the arrow head is at the head");
            } else {
                assert_eq!(a.texts[0].text, "no line");
            }
            assert_eq!(a.circles.len(), f.features[i].intersections.len());
        }
        assert!(mains > 60, "pixy{} saw the line in {mains} frames", i + 1);
    }

    // The scene, once; the log opens and closes the run.
    let scene: Vec<&Msg> = on(&msgs, "/scene").collect();
    assert_eq!(scene.len(), 1);
    let s = SceneUpdate::decode(&scene[0].data[..]).unwrap();
    let ids: Vec<&str> = s.entities.iter().map(|e| e.id.as_str()).collect();
    assert_eq!(ids, ["floor", "line", "robot", "footprints"]);
    let logs: Vec<String> = on(&msgs, "/log")
        .map(|m| {
            foxglove::messages::Log::decode(&m.data[..])
                .unwrap()
                .message
        })
        .collect();
    assert!(logs[0].starts_with("run of paper-fig5"), "{logs:?}");
    assert_eq!(logs.last().unwrap(), "run ended: outcome ok");
    assert!(
        logs.iter().any(|l| l.starts_with("estimator mode")),
        "{logs:?}"
    );

    let per_s = bytes.len() as f64 / sc.duration;
    let (size, time) = report.mcap.unwrap();
    assert_eq!(size, bytes.len() as u64);
    eprintln!(
        "run.mcap: {} bytes, {:.0} bytes per simulated second, {:.2} ms per camera frame",
        bytes.len(),
        per_s,
        1e3 * time / frames.len() as f64
    );
    // Three 316 x 208 rgb8 views at 60 Hz are 35.5 MB/s before compression. The ideal camera's
    // noiseless views compress about 55 times (0.64 MB/s); the default pixy2 camera's sensor
    // noise leaves little to compress (measured 25.6 MB/s), so the bound is only that chunk
    // compression never makes the images larger.
    assert!(per_s < 35.5e6, "{per_s} bytes per simulated second");
}

/// The default `run.mcap` stores the views as JPEG `foxglove.CompressedImage`s that decode
/// to the frames the extractor saw (within JPEG's loss) at a fifth of the raw file's size or
/// less; `images = "png"` decodes to the same pixels exactly.
#[test]
fn default_images_are_jpeg_and_png_is_lossless() {
    use foxglove::messages::CompressedImage;
    let tmp = tempfile::tempdir().unwrap();
    for (format, duration) in [("jpeg", 1.0), ("png", 0.25)] {
        let extra: &[&str] = if format == "png" {
            &["output.images=png"]
        } else {
            &[]
        };
        let sc = scenario("camera", duration, extra);
        let out = tmp.path().join(format);
        run_into(&sc, &out);
        let bytes = std::fs::read(out.join(FILE_NAME)).unwrap();
        let (msgs, channels, _) = read(&bytes);
        assert_eq!(channels, expected_channels(true), "{format}");
        let frames = frames_of(&sc);
        let mut worst = 0.0f64;
        for i in 0..3 {
            let images: Vec<&Msg> = on(&msgs, &format!("/pixy{}/image", i + 1)).collect();
            assert_eq!(images.len(), frames.len(), "{format}");
            for (k, f) in frames.iter().enumerate() {
                let m = CompressedImage::decode(&images[k].data[..]).unwrap();
                assert_eq!(m.format, format);
                assert_eq!(m.frame_id, format!("pixy{}", i + 1));
                let got = image::load_from_memory(&m.data).unwrap().to_rgb8();
                let want = &f.images[i];
                assert_eq!(got.dimensions(), want.dimensions(), "{format} frame {k}");
                let rgb: Vec<u8> = want
                    .as_raw()
                    .chunks_exact(4)
                    .flat_map(|p| [p[0], p[1], p[2]])
                    .collect();
                if format == "png" {
                    assert!(got.as_raw()[..] == rgb[..], "png pixy{} frame {k}", i + 1);
                } else {
                    let diff: f64 = got
                        .as_raw()
                        .iter()
                        .zip(&rgb)
                        .map(|(a, b)| f64::from(a.abs_diff(*b)))
                        .sum();
                    worst = worst.max(diff / rgb.len() as f64);
                }
            }
        }
        let per_s = bytes.len() as f64 / sc.duration;
        eprintln!("run.mcap with {format} images: {per_s:.0} bytes per simulated second, mean error {worst:.2}");
        if format == "jpeg" {
            assert!(worst < 6.0, "JPEG's mean error per sample {worst}");
            assert!(per_s < 5.0e6, "{per_s} bytes per simulated second");
        }
    }
}

/// Cameras faster than the controller: every frame is written, not only the one each
/// control tick sees.
#[test]
fn every_frame_is_written_when_the_cameras_outrun_the_controller() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("camera", 0.5, &["sensors.rate=120"]);
    let out = tmp.path().join("run");
    let report = run_into(&sc, &out);
    let (msgs, _, _) = read(&std::fs::read(out.join(FILE_NAME)).unwrap());
    assert_eq!(report.rows.len(), 31);
    assert_eq!(on(&msgs, "/pixy2/image").count(), 61);
    assert_eq!(on(&msgs, "/errors").count(), 31);
}

/// Without cameras (ideal sensing) there are no camera channels; faults starting and ending
/// and sensors losing the line are logged.
#[test]
fn geometric_run_logs_faults_and_has_no_camera_channels() {
    let tmp = tempfile::tempdir().unwrap();
    let mut sc = scenario("geometric", 3.0, &[]);
    sc.faults = toml::from_str::<BTreeMap<String, Vec<pixytrack::config::Fault>>>(
        "faults = [{ kind = \"camera_dead\", sensor = 2, from = 1.0, to = 2.0 }]",
    )
    .unwrap()
    .remove("faults")
    .unwrap();
    let out = tmp.path().join("run");
    run_into(&sc, &out);
    let (msgs, channels, _) = read(&std::fs::read(out.join(FILE_NAME)).unwrap());
    assert_eq!(channels, expected_channels(false));
    let logs: Vec<(u64, String)> = on(&msgs, "/log")
        .map(|m| {
            let l = foxglove::messages::Log::decode(&m.data[..]).unwrap();
            (m.log_time, l.message)
        })
        .collect();
    let at = |s: &str| logs.iter().find(|(_, m)| m == s).map(|(t, _)| *t);
    assert_eq!(
        at("fault 1 (camera_dead) starts"),
        Some(1_000_000_000),
        "{logs:?}"
    );
    assert_eq!(
        at("fault 1 (camera_dead) ends"),
        Some(2_000_000_000),
        "{logs:?}"
    );
}

/// A run that is killed (SIGKILL: no clean-up at all) leaves a file that the `mcap` crate
/// reads from the start up to its last whole chunk: at least every control tick up to the
/// last whole simulated second, the same rows as `log.csv`.
#[cfg(unix)]
#[test]
fn killed_run_is_readable_up_to_the_kill() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args([
            "run",
            "--mcap",
            "--no-video",
            "--no-plots",
            "--quiet",
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=geometric",
            "--set",
            "duration=3600",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let staged: PathBuf = out.join(STAGING_DIR);
    let log = staged.join("log.csv");
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(&log).map_or(0, |s| s.lines().count());
        if n > 200 {
            break;
        }
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended early: {st}");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no rows after 120 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let bytes = std::fs::read(staged.join(FILE_NAME)).unwrap();
    let csv = std::fs::read_to_string(&log).unwrap();
    let (msgs, channels, _) = read(&bytes);
    assert_eq!(channels, expected_channels(false));
    assert!(
        ::mcap::Summary::read(&bytes).is_err() || ::mcap::Summary::read(&bytes).unwrap().is_none()
    );
    assert_ordered(&msgs);
    let errors: Vec<&Msg> = on(&msgs, "/errors").collect();
    // The log had more than 3 s of rows: chunks were closed at 1 and 2 s at least.
    assert!(errors.len() > 2 * 60, "{} ticks", errors.len());
    let rows: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    for (m, t) in errors.iter().zip(&rows) {
        assert_eq!(number(m, "t"), *t);
        assert_eq!(m.log_time, nanos(*t));
    }
    // Everything read is whole: /tf and /odometry have one message per /errors tick, give or
    // take the tick being written when the chunk closed.
    assert!(on(&msgs, "/tf").count().abs_diff(errors.len()) <= 1);
}

/// An interrupted run (Ctrl-C) ends its file with the summary and index; its chunks close
/// once a simulated second, and a file cut anywhere reads up to the last chunk closed
/// before the cut, never a broken message.
#[test]
fn interrupted_and_cut_files_read_up_to_the_end() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("geometric", 60.0, &[]);
    let out = tmp.path().join("run");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    let report = run(
        &sc,
        &RunOptions {
            out_dir: Some(out.clone()),
            plots: false,
            stop: Some(stop),
            ..RunOptions::with_rows()
        },
        |r| {
            if r.t >= 4.5 {
                flag.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        },
    )
    .unwrap();
    assert_eq!(report.summary.outcome, "interrupted");
    let bytes = std::fs::read(out.join(FILE_NAME)).unwrap();
    assert!(::mcap::Summary::read(&bytes).unwrap().is_some());
    let (all, _, cut) = read(&bytes);
    assert!(!cut);
    assert_eq!(on(&all, "/errors").count(), report.rows.len());
    let logs: Vec<String> = on(&all, "/log")
        .map(|m| {
            foxglove::messages::Log::decode(&m.data[..])
                .unwrap()
                .message
        })
        .collect();
    assert_eq!(logs.last().unwrap(), "run ended: outcome interrupted");
    // One chunk a simulated second (4.5 s: closed at 1, 2, 3 and 4 s, and at the end).
    let summary = ::mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunks = &summary.chunk_indexes;
    let ends: Vec<u64> = chunks.iter().map(|c| c.message_end_time).collect();
    assert_eq!(chunks.len(), 5, "{ends:?}");
    // Cut inside a chunk: every message of the chunks before it is read, and nothing of
    // it. Cut just past a chunk: its messages are read too.
    let mut before = 0;
    for (k, c) in chunks.iter().enumerate() {
        if k < 4 {
            assert_eq!(c.message_end_time, (k as u64 + 1) * 1_000_000_000);
        }
        let mid = (c.chunk_start_offset + c.chunk_length / 2) as usize;
        let (part, _, cut) = read(&bytes[..mid]);
        assert!(cut);
        assert_eq!(part.len(), before, "cut inside chunk {k}");
        let end = (c.chunk_start_offset + c.chunk_length) as usize + 1;
        let (part, _, _) = read(&bytes[..end]);
        assert!(part.len() > before);
        for (a, b) in part.iter().zip(&all) {
            assert_eq!(
                (&a.topic, a.log_time, &a.data),
                (&b.topic, b.log_time, &b.data)
            );
        }
        assert_eq!(
            part.iter().map(|m| m.log_time).max(),
            Some(c.message_end_time)
        );
        before = part.len();
    }
    assert_eq!(before, all.len());
}

/// The same run gives the same file, byte for byte (images, compression and all).
#[test]
fn same_run_gives_a_byte_identical_file() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("camera", 1.0, &[]);
    let files: Vec<Vec<u8>> = (0..2)
        .map(|k| {
            let out = tmp.path().join(format!("r{k}"));
            run_into(&sc, &out);
            std::fs::read(out.join(FILE_NAME)).unwrap()
        })
        .collect();
    assert!(files[0].len() > 100_000);
    assert!(files[0] == files[1], "two runs of the same scenario differ");
}

/// A picture of a run drawn only from its `run.mcap`, as a player shows it: the scene from
/// above (`/scene`: floor, line, robot body and camera footprints, placed by `/tf`; the path
/// of `world -> robot`), and the three camera views of the last frame (`/pixyN/image`) with
/// their annotations (`/pixyN/annotations`). Saved under the test scratch folder; with
/// `UPDATE_DOCS=1` also as the book's picture (`docs/src/pictures/run-mcap.png`).
#[test]
fn picture_of_the_scene_from_the_file() {
    use foxglove::messages::{FrameTransforms, Point3};
    use image::{Rgba, RgbaImage};
    use pixytrack::output::draw::{draw_circle, draw_line, draw_text};
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("camera", 10.0, &["output.images=raw"]);
    let out = tmp.path().join("run");
    run_into(&sc, &out);
    let (msgs, _, _) = read(&std::fs::read(out.join(FILE_NAME)).unwrap());
    let scene = SceneUpdate::decode(&on(&msgs, "/scene").next().unwrap().data[..]).unwrap();
    let tfs: Vec<FrameTransforms> = on(&msgs, "/tf")
        .map(|m| FrameTransforms::decode(&m.data[..]).unwrap())
        .collect();
    let iso = |t: &foxglove::messages::FrameTransform| {
        let p = t.translation.unwrap();
        let q = t.rotation.unwrap();
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(p.x, p.y, p.z),
            nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q.w, q.x, q.y, q.z)),
        )
    };
    // Top view of the floor: 4 m over 640 px (the height of the three views).
    let (size, s) = (640u32, 160.0f64);
    let px = |p: nalgebra::Point3<f64>| ((p.x * s) as f32, (f64::from(size) - p.y * s) as f32);
    let mut top = RgbaImage::new(size, size);
    let entity = |id: &str| scene.entities.iter().find(|e| e.id == id).unwrap();
    let c = entity("floor").cubes[0].color.unwrap();
    let rgba = |c: foxglove::messages::Color| {
        Rgba([
            (c.r * 255.0) as u8,
            (c.g * 255.0) as u8,
            (c.b * 255.0) as u8,
            255,
        ])
    };
    for p in top.pixels_mut() {
        *p = rgba(c);
    }
    let world = nalgebra::Isometry3::identity();
    let polyline =
        |img: &mut RgbaImage, frame: &nalgebra::Isometry3<f64>, pts: &[Point3], w: f32, col| {
            for seg in pts.windows(2) {
                let a = px(frame * nalgebra::Point3::new(seg[0].x, seg[0].y, seg[0].z));
                let b = px(frame * nalgebra::Point3::new(seg[1].x, seg[1].y, seg[1].z));
                draw_line(img, a, b, w, col);
            }
        };
    let line = &entity("line").lines[0];
    polyline(
        &mut top,
        &world,
        &line.points,
        (line.thickness * s) as f32,
        rgba(line.color.unwrap()),
    );
    // The robot's path, then the robot and its footprints at a few times.
    let path: Vec<(f32, f32)> = tfs
        .iter()
        .map(|t| px(iso(&t.transforms[0]) * nalgebra::Point3::origin()))
        .collect();
    for w in path.windows(2) {
        draw_line(&mut top, w[0], w[1], 2.0, Rgba([40, 90, 200, 255]));
    }
    let n = tfs.len();
    for k in [0, n / 2, n - 1] {
        let robot = iso(&tfs[k].transforms[0]);
        let body = &entity("robot").cubes[0];
        let (pos, sz) = (body.pose.unwrap().position.unwrap(), body.size.unwrap());
        let (hx, hy) = (0.5 * sz.x, 0.5 * sz.y);
        let corners: Vec<Point3> = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)]
            .iter()
            .map(|(x, y)| Point3 {
                x: pos.x + x,
                y: pos.y + y,
                z: 0.0,
            })
            .collect();
        polyline(&mut top, &robot, &corners, 2.0, Rgba([60, 80, 150, 255]));
        for f in &entity("footprints").lines {
            polyline(&mut top, &robot, &f.points, 2.0, rgba(f.color.unwrap()));
        }
    }
    draw_text(
        &mut top,
        8,
        6,
        16.0,
        "/scene + /tf (top view)",
        Rgba([0, 0, 0, 255]),
    );
    // The last frame of each camera with its annotations, in a column beside the top view.
    let mut pic = RgbaImage::from_pixel(size + 316 + 12, size, Rgba([40, 40, 44, 255]));
    image::imageops::replace(&mut pic, &top, 0, 0);
    for i in 0..3 {
        let img = RawImage::decode(
            &on(&msgs, &format!("/pixy{}/image", i + 1))
                .last()
                .unwrap()
                .data[..],
        )
        .unwrap();
        let ann = ImageAnnotations::decode(
            &on(&msgs, &format!("/pixy{}/annotations", i + 1))
                .last()
                .unwrap()
                .data[..],
        )
        .unwrap();
        let mut view = RgbaImage::from_fn(img.width, img.height, |x, y| {
            let o = (y * img.step + 3 * x) as usize;
            Rgba([img.data[o], img.data[o + 1], img.data[o + 2], 255])
        });
        for p in &ann.points {
            for w in p.points.windows(2) {
                let col = rgba(p.outline_color.unwrap());
                let f = |q: &foxglove::messages::Point2| (q.x as f32 - 0.5, q.y as f32 - 0.5);
                draw_line(&mut view, f(&w[0]), f(&w[1]), p.thickness as f32, col);
            }
        }
        for c in &ann.circles {
            let q = c.position.unwrap();
            let r = 0.5 * c.diameter as f32;
            draw_circle(
                &mut view,
                (q.x as f32, q.y as f32),
                r,
                1.5,
                rgba(c.outline_color.unwrap()),
            );
        }
        for t in &ann.texts {
            let q = t.position.unwrap();
            draw_text(
                &mut view,
                q.x as i32,
                q.y as i32,
                14.0,
                &t.text,
                rgba(t.text_color.unwrap()),
            );
        }
        draw_text(
            &mut view,
            4,
            2,
            13.0,
            &format!("/pixy{}/image + annotations", i + 1),
            Rgba([255, 255, 255, 255]),
        );
        image::imageops::replace(&mut pic, &view, i64::from(size) + 6, 6 + i64::from(i) * 212);
    }
    // The picture shows something: the line's colour and the main vector's red are in it.
    let red = pic
        .pixels()
        .filter(|p| p.0[0] > 200 && p.0[1] < 80 && p.0[2] < 80)
        .count();
    assert!(red > 100, "{red} red pixels");
    let file = Path::new(env!("CARGO_TARGET_TMPDIR")).join("run-mcap.png");
    pic.save(&file).unwrap();
    if std::env::var("UPDATE_DOCS").as_deref() == Ok("1") {
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/src/pictures/run-mcap.png");
        std::fs::create_dir_all(docs.parent().unwrap()).unwrap();
        pic.save(&docs).unwrap();
    }
}

/// `run --mcap` writes `run.mcap` into the run folder; a rerun without it removes the old
/// file with the rest of the earlier run's outputs.
#[test]
fn cli_flag_writes_the_file_and_a_rerun_without_it_removes_it() {
    use std::process::Command;
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let pixytrack = |mcap: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_pixytrack"));
        c.args(["run", "--no-video", "--no-plots", "--quiet"]);
        c.args([
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=geometric",
        ]);
        c.args(["--set", "duration=1", "--out"]).arg(&out);
        if mcap {
            c.arg("--mcap");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    pixytrack(true);
    let (msgs, _, cut) = read(&std::fs::read(out.join(FILE_NAME)).unwrap());
    assert!(!cut);
    assert_eq!(on(&msgs, "/errors").count(), 61);
    pixytrack(false);
    assert!(!out.join(FILE_NAME).exists());
    assert!(out.join("log.csv").exists());
}

/// The `rerun` command line (from PyPI's `rerun-sdk`): on `PATH`, or in the venv `.ci/run`
/// makes (`target/python-venv`).
fn rerun_cli() -> Option<PathBuf> {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/python-venv/bin");
    std::env::var_os("PATH")
        .map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .chain(std::iter::once(venv))
        .map(|d| d.join("rerun"))
        .find(|r| {
            std::process::Command::new(r)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

/// Rerun reads a default `run.mcap` headless: `rerun mcap check` finds no structural or
/// timeline issue, `rerun mcap convert` makes an `.rrd` without a warning, `rerun rrd verify`
/// accepts it, and every JPEG camera frame arrives as a Rerun `EncodedImage` of type
/// `image/jpeg` (with `/tf` as transforms, the calibrations as pinholes, `/log` as text
/// logs). Rerun is optional (a large package CI does not install): without it the test says
/// so and passes.
#[test]
fn rerun_reads_the_default_file() {
    use std::process::Command;
    let Some(rerun) = rerun_cli() else {
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr().lock(),
            "SKIPPED mcap::rerun_reads_the_default_file: no `rerun` on PATH or in \
             target/python-venv (pip install rerun-sdk)"
        );
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let sc = scenario("camera", 1.0, &["sensors.camera.model=ideal"]);
    assert_eq!(sc.output.images, pixytrack::config::ImageFormat::Jpeg);
    let out = tmp.path().join("run");
    run_into(&sc, &out);
    let mcap = out.join(FILE_NAME);
    let (msgs, _, _) = read(&std::fs::read(&mcap).unwrap());
    let frames = on(&msgs, "/pixy1/image").count();
    let ticks = on(&msgs, "/tf").count();
    assert!(frames > 50 && ticks > 50);
    let rrd = tmp.path().join("run.rrd");
    // Rerun keeps its settings (analytics) under the user's folders: a scratch home here.
    let cmd = |args: &[&std::ffi::OsStr]| {
        let o = Command::new(&rerun)
            .args(args)
            .env("HOME", tmp.path())
            .env("XDG_CONFIG_HOME", tmp.path().join("config"))
            .env("XDG_DATA_HOME", tmp.path().join("data"))
            .env("XDG_CACHE_HOME", tmp.path().join("cache"))
            .output()
            .unwrap();
        let (out, err) = (
            String::from_utf8_lossy(&o.stdout).to_string(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        );
        assert!(o.status.success(), "rerun {args:?}: {out}\n{err}");
        (out, err)
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    let (check, _) = cmd(&[os("mcap").as_ref(), os("check").as_ref(), mcap.as_os_str()]);
    let topics: Vec<&str> = check
        .lines()
        .filter_map(|l| l.strip_prefix("ok"))
        .filter_map(|l| l.split_whitespace().nth(2))
        .collect();
    assert_eq!(topics.len(), 18, "every channel checks ok: {check}");
    let (_, err) = cmd(&[
        os("mcap").as_ref(),
        os("convert").as_ref(),
        os("--application-id").as_ref(),
        os("pixytrack").as_ref(),
        mcap.as_os_str(),
        os("-o").as_ref(),
        rrd.as_os_str(),
    ]);
    assert!(
        !err.contains("WARN") && !err.contains("ERROR"),
        "rerun mcap convert warned: {err}"
    );
    let (out, err) = cmd(&[os("rrd").as_ref(), os("verify").as_ref(), rrd.as_os_str()]);
    assert!(
        (out.clone() + &err).contains("1 file verified without error"),
        "{out}\n{err}"
    );
    // The archetypes Rerun made of each topic.
    let (print, _) = cmd(&[os("rrd").as_ref(), os("print").as_ref(), rrd.as_os_str()]);
    for (topic, columns) in [
        ("/pixy1/image", "EncodedImage:blob EncodedImage:media_type"),
        ("/pixy2/image", "EncodedImage:blob EncodedImage:media_type"),
        ("/pixy3/image", "EncodedImage:blob EncodedImage:media_type"),
        ("/pixy1/calibration", "Pinhole:"),
        ("/tf", "Transform3D:"),
    ] {
        let rows: usize = print
            .lines()
            .filter(|l| l.contains(&format!("- {topic} - ")) && l.contains(columns))
            .map(|l| {
                let at = l.find(" with ").unwrap() + 6;
                l[at..]
                    .split_whitespace()
                    .next()
                    .unwrap()
                    .parse::<usize>()
                    .unwrap()
            })
            .sum();
        // /tf: world -> robot and robot -> pixy1..3 in each message.
        let want = if topic == "/tf" { 4 * ticks } else { frames };
        assert_eq!(rows, want, "{topic} as {columns}: {print}");
    }
    assert!(
        print.contains("- /log - data columns: [TextLog:"),
        "{print}"
    );
    let (full, _) = cmd(&[
        os("rrd").as_ref(),
        os("print").as_ref(),
        os("-vvv").as_ref(),
        rrd.as_os_str(),
    ]);
    assert_eq!(full.matches("[image/jpeg]").count(), 3 * frames);
}

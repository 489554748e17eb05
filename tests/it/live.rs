//! `pixytrack run --live`: the run served over the Foxglove WebSocket protocol, checked on
//! loopback with a WebSocket client (`tungstenite`) speaking the protocol as the `foxglove`
//! crate's server negotiates it (subprotocol `foxglove.sdk.v1`, the protocol once named
//! `foxglove.websocket.v1`, with the channels' schemas inline in each advertisement): the
//! channels advertised are those of `run.mcap` with the same schemas, a subscriber gets the
//! file's messages byte for byte at the simulated times, a client that never reads or
//! vanishes neither hangs nor slows the run, a stop still ends it, and an address other than
//! loopback warns.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Stdio};
use std::time::{Duration, Instant};

use foxglove::messages::{CompressedImage, FrameTransforms};
use foxglove::Decode;
use pixytrack::output::mcap::FILE_NAME;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// The subprotocol of the Foxglove WebSocket protocol with inline schemas, as the `foxglove`
/// crate 0.30 names it.
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// Starts `pixytrack run` on paper-fig5 with the kinematic plant and three ideal cameras for
/// `duration` s into `out` (no video, no plots), with `args` (the `--live` flag among them);
/// stderr piped.
fn spawn_run(out: &Path, duration: f64, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["run", "--no-video", "--no-plots"])
        .args([
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=camera",
        ])
        .args(["--set", "sensors.camera.model=ideal"])
        .args(["--set", &format!("duration={duration}")])
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Reads the run's stderr up to the `live view: ws://...` line; returns the `host:port` and
/// every line read so far. The rest of stderr is collected on a thread (returned by
/// [`finish`]), so the run never blocks on a full pipe.
fn live_addr(child: &mut Child) -> (String, Vec<String>, std::thread::JoinHandle<Vec<String>>) {
    let stderr: ChildStderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines();
    let mut seen = Vec::new();
    let addr = loop {
        let Some(Ok(line)) = lines.next() else {
            panic!("the run ended before it served: {seen:?}");
        };
        seen.push(line.clone());
        if let Some(rest) = line.strip_prefix("live view: ws://") {
            break rest.split_whitespace().next().unwrap().to_string();
        }
    };
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).collect());
    (addr, seen, rest)
}

/// Waits at most `limit` for the run to end; returns its exit status and how long it took
/// from `since`. A run still going at the limit is killed and the test fails.
fn wait_within(child: &mut Child, since: Instant, limit: Duration) -> (i32, Duration) {
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return (st.code().unwrap_or(-1), since.elapsed());
        }
        if since.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the run did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The WebSocket handshake on `addr` offering `subprotocol`.
#[allow(clippy::result_large_err)]
fn handshake(
    addr: &str,
    subprotocol: &str,
) -> Result<
    (
        WebSocket<TcpStream>,
        tungstenite::handshake::client::Response,
    ),
    tungstenite::HandshakeError<tungstenite::ClientHandshake<TcpStream>>,
> {
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut req = format!("ws://{addr}").into_client_request().unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", subprotocol.parse().unwrap());
    tungstenite::client(req, stream)
}

/// A Foxglove WebSocket client on `addr`: connects with the subprotocol and checks that the
/// server agreed to it.
fn connect(addr: &str) -> WebSocket<TcpStream> {
    let (ws, resp) = handshake(addr, SUBPROTOCOL).unwrap();
    assert_eq!(
        resp.headers()
            .get("Sec-WebSocket-Protocol")
            .map(|v| v.to_str().unwrap()),
        Some(SUBPROTOCOL)
    );
    ws
}

/// A channel as advertised: id, and (schema name, schema encoding, message encoding, schema).
type Advertised = BTreeMap<String, (u64, (String, String, String, Vec<u8>))>;

/// Standard base64 (the protocol's encoding of binary schemas), decoded.
fn base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let digits: Vec<u8> = s.bytes().filter(|&c| c != b'=').map(val).collect();
    let mut out = Vec::new();
    for chunk in digits.chunks(4) {
        let mut n = 0u32;
        for (k, &d) in chunk.iter().enumerate() {
            n |= u32::from(d) << (18 - 6 * k);
        }
        let bytes = n.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    out
}

/// Adds the channels of one `advertise` message to `channels`.
fn add_advertised(msg: &serde_json::Value, channels: &mut Advertised) {
    for c in msg["channels"].as_array().unwrap() {
        let enc = c["schemaEncoding"].as_str().unwrap_or_default().to_string();
        let schema = c["schema"].as_str().unwrap();
        let schema = if enc == "protobuf" {
            base64(schema)
        } else {
            schema.as_bytes().to_vec()
        };
        channels.insert(
            c["topic"].as_str().unwrap().to_string(),
            (
                c["id"].as_u64().unwrap(),
                (
                    c["schemaName"].as_str().unwrap().to_string(),
                    enc,
                    c["encoding"].as_str().unwrap().to_string(),
                    schema,
                ),
            ),
        );
    }
}

/// Reads until every topic in `want` is advertised; returns the channels.
fn advertised(ws: &mut WebSocket<TcpStream>, want: &[&str]) -> Advertised {
    let mut channels = Advertised::new();
    let mut ops = Vec::new();
    while !want.iter().all(|t| channels.contains_key(*t)) {
        match ws.read().unwrap() {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                let op = v["op"].as_str().unwrap().to_string();
                if op == "advertise" {
                    add_advertised(&v, &mut channels);
                }
                ops.push(op);
            }
            Message::Binary(_) => panic!("data before any subscription"),
            _ => {}
        }
    }
    assert_eq!(ops[0], "serverInfo", "{ops:?}");
    channels
}

/// Subscribes to `topics` (subscription id k + 1 for topic k).
fn subscribe(ws: &mut WebSocket<TcpStream>, channels: &Advertised, topics: &[&str]) {
    let subs: Vec<serde_json::Value> = topics
        .iter()
        .enumerate()
        .map(|(k, t)| serde_json::json!({"id": k + 1, "channelId": channels[*t].0}))
        .collect();
    let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
    ws.send(Message::text(msg.to_string())).unwrap();
}

/// The file's channels as [`Advertised`] has them (ids left 0).
fn file_channels(bytes: &[u8]) -> Advertised {
    let summary = ::mcap::Summary::read(bytes).unwrap().unwrap();
    summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                (
                    0,
                    (
                        s.name.clone(),
                        s.encoding.clone(),
                        c.message_encoding.clone(),
                        s.data.to_vec(),
                    ),
                ),
            )
        })
        .collect()
}

/// A client sees the channels of `run.mcap` advertised with the file's schemas, subscribes to
/// a camera image and `/tf`, and gets messages whose times are the simulated time and whose
/// bytes are the file's message at that time; `--realtime` holds the run to the wall clock.
#[test]
fn client_sees_the_files_channels_and_gets_its_messages_at_simulated_times() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let duration = 2.0;
    let mut child = spawn_run(
        &out,
        duration,
        &["--live=127.0.0.1:0", "--realtime", "--mcap"],
    );
    let (addr, head, rest) = live_addr(&mut child);
    assert!(
        addr.starts_with("127.0.0.1:") && !addr.ends_with(":0"),
        "{addr}"
    );
    // A client that offers only the protocol's old name is refused by the crate's server.
    assert!(handshake(&addr, "foxglove.websocket.v1").is_err());
    let mut ws = connect(&addr);
    let image = "/pixy1/image";
    let channels = advertised(&mut ws, &[image, "/tf", "/log"]);
    subscribe(&mut ws, &channels, &[image, "/tf"]);
    // (subscription id, log time in ns, payload) of the first image and the first /tf.
    let mut got: BTreeMap<u32, (u64, Vec<u8>)> = BTreeMap::new();
    while got.len() < 2 {
        match ws.read().unwrap() {
            Message::Binary(b) => {
                assert_eq!(b[0], 1, "opcode messageData");
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let ns = u64::from_le_bytes(b[5..13].try_into().unwrap());
                got.entry(sub).or_insert((ns, b[13..].to_vec()));
            }
            Message::Text(_) => {}
            m => panic!("unexpected {m:?}"),
        }
    }
    drop(ws);
    let (code, _) = wait_within(&mut child, Instant::now(), Duration::from_secs(120));
    let tail: Vec<String> = rest.join().unwrap();
    assert_eq!(code, 0, "{head:?} {tail:?}");
    assert!(
        !head
            .iter()
            .chain(&tail)
            .any(|l| l.contains("unauthenticated")),
        "a loopback address gives no warning: {head:?} {tail:?}"
    );

    // The same channels, schemas and encodings as the file.
    let bytes = std::fs::read(out.join(FILE_NAME)).unwrap();
    let file = file_channels(&bytes);
    let strip = |a: &Advertised| -> BTreeMap<String, (String, String, String, Vec<u8>)> {
        a.iter().map(|(t, (_, c))| (t.clone(), c.clone())).collect()
    };
    assert_eq!(file.len(), 18, "{:?}", file.keys());
    assert_eq!(strip(&channels), strip(&file));

    // Serving the run changes nothing in the file: the same run without --live writes the
    // same bytes.
    let sets: Vec<String> = [
        "plant.model=kinematic",
        "sensors.model=camera",
        "sensors.camera.model=ideal",
        "duration=2",
        "output.mcap=true",
    ]
    .map(String::from)
    .to_vec();
    let sc = pixytrack::config::Scenario::builtin("paper-fig5", &sets).unwrap();
    let plain = tmp.path().join("plain");
    let opts = pixytrack::run::RunOptions {
        out_dir: Some(plain.clone()),
        plots: false,
        ..pixytrack::run::RunOptions::in_memory()
    };
    pixytrack::run::run(&sc, &opts, |_| {}).unwrap();
    assert!(
        std::fs::read(plain.join(FILE_NAME)).unwrap() == bytes,
        "run.mcap differs with --live"
    );

    // Each message is the file's message on that topic at that simulated time.
    let file_msgs: Vec<(String, u64, Vec<u8>)> = ::mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect();
    let limit = (duration * 1e9) as u64;
    for (sub, topic) in [(1u32, image), (2, "/tf")] {
        let (ns, data) = &got[&sub];
        assert!(
            *ns <= limit,
            "{topic} at {ns} ns, after the run's {duration} s"
        );
        assert!(
            file_msgs
                .iter()
                .any(|(t, n, d)| t == topic && n == ns && d == data),
            "{topic} at {ns} ns is not the file's message"
        );
    }
    let img = CompressedImage::decode(&got[&1].1[..]).unwrap();
    assert_eq!(img.format, "jpeg");
    assert_eq!(&img.data[..2], &[0xff, 0xd8]);
    let ts = img.timestamp.unwrap();
    assert_eq!(
        u64::from(ts.sec()) * 1_000_000_000 + u64::from(ts.nsec()),
        got[&1].0
    );
    let tf = FrameTransforms::decode(&got[&2].1[..]).unwrap();
    assert_eq!(tf.transforms[0].child_frame_id, "robot");

    // --realtime: a 2 s run takes about 2 s of wall time.
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let wall = summary["wall_time"].as_f64().unwrap();
    assert!(wall >= duration * 0.95, "--realtime ran 2 s in {wall} s");
}

/// A client that subscribes to every channel and then never reads, and one that subscribes
/// and vanishes, neither hang the run nor hold it back: with raw images (about 35 MB per
/// simulated second, far more than the socket buffers and the server's queue hold) the run
/// still keeps to the wall clock and ends, and the process exits.
#[test]
fn a_client_that_never_reads_or_vanishes_does_not_hold_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let duration = 3.0;
    let mut child = spawn_run(
        &out,
        duration,
        &[
            "--live=127.0.0.1:0",
            "--realtime",
            "--set",
            "output.images=raw",
        ],
    );
    let (addr, head, rest) = live_addr(&mut child);
    let mut stuck = connect(&addr);
    let channels = advertised(&mut stuck, &["/pixy1/image", "/pixy2/image", "/tf", "/log"]);
    let all: Vec<&str> = channels.keys().map(String::as_str).collect();
    subscribe(&mut stuck, &channels, &all);
    let mut gone = connect(&addr);
    let channels = advertised(&mut gone, &["/pixy1/image", "/tf", "/log"]);
    subscribe(&mut gone, &channels, &all);
    let _ = gone.get_mut().shutdown(std::net::Shutdown::Both);
    drop(gone);
    let since = Instant::now();
    // `stuck` is held, unread, until the run has ended.
    let (code, took) = wait_within(&mut child, since, Duration::from_secs(120));
    drop(stuck);
    let tail = rest.join().unwrap();
    assert_eq!(code, 0, "{head:?} {tail:?}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["ticks"].as_u64(), Some(181), "{summary}");
    // Paced to 3 s; a loaded machine may be slower than real time, so the bound is loose: a
    // run that waited on the client would not end at all (the client never reads).
    let wall = summary["wall_time"].as_f64().unwrap();
    assert!(
        wall < duration + 60.0,
        "the run took {wall} s for {duration} s with --realtime"
    );
    // The server's shutdown does not wait on the unread client for long.
    assert!(took < Duration::from_secs_f64(wall + 30.0), "{took:?}");
}

/// SIGTERM still ends a run that serves a live view (with a client connected): outcome
/// `interrupted`, exit status 143, the server shut down with it.
#[test]
fn a_stop_ends_a_live_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let mut child = spawn_run(&out, 60.0, &["--live=127.0.0.1:0", "--realtime"]);
    let (addr, head, rest) = live_addr(&mut child);
    let mut ws = connect(&addr);
    let channels = advertised(&mut ws, &["/tf", "/log"]);
    subscribe(&mut ws, &channels, &["/tf"]);
    // One /tf message: the run is in its loop.
    while !matches!(ws.read().unwrap(), Message::Binary(_)) {}
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let since = Instant::now();
    let (code, _) = wait_within(&mut child, since, Duration::from_secs(60));
    let tail = rest.join().unwrap();
    assert_eq!(code, 143, "{head:?} {tail:?}");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outcome"], "interrupted");
    // The server is gone with the process.
    assert!(TcpStream::connect(&addr).is_err());
}

/// An address other than loopback serves (here on every interface, a free port) and warns
/// that the stream is unauthenticated.
#[test]
fn a_non_loopback_address_warns() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["run", "--no-video", "--no-plots", "--live=0.0.0.0:0"])
        .args([
            "--set",
            "plant.model=kinematic",
            "--set",
            "sensors.model=geometric",
        ])
        .args(["--set", "duration=0.5", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with("warning: the live view on 0.0.0.0:")
                && l.contains("unauthenticated")),
        "{err}"
    );
    assert!(err.contains("live view: ws://0.0.0.0:"), "{err}");
}

/// A taken address fails at once, naming the flag and the address.
#[test]
fn a_taken_address_is_a_clear_error() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["run", "--no-video", "--no-plots", &format!("--live={addr}")])
        .args(["--set", "sensors.model=geometric", "--out"])
        .arg(tmp.path().join("run"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("--live") && err.contains(&addr.to_string()),
        "{err}"
    );
    let o = Command::new(env!("CARGO_BIN_EXE_pixytrack"))
        .args(["run", "--live=localhost:x"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("--live") && err.contains("HOST:PORT"), "{err}");
}

//! The endpoints of a `pixy2` program: one Unix-domain socket or pseudo-terminal per camera,
//! and the motor socket, each served by a thread that frames what it reads and hands it to the
//! controller, one request at a time, waiting for the answer before reading on.
//!
//! The sockets live in a fresh private folder, `$TMPDIR/pixytrack-<pid>-<random>`: created
//! exclusively with a random name (never one that exists), mode 0700, removed at the end.
//! Folders of that pattern left by a simulator that was killed (its pid no longer runs) are
//! removed when the next one opens its endpoints. A socket endpoint serves at most
//! [`MAX_CONNECTIONS`] connections at once; one more ends the run with that reason.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::fd::OwnedFd;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Sender};
use std::sync::Arc;

use super::protocol::Decoder;
use super::Event;
use crate::config::Pixy2Link;

/// Longest motor line, bytes (without its newline); a longer one is a malformed line.
pub const MAX_MOTOR_LINE: usize = 1 << 16;

/// Most connections one socket endpoint serves at once (a program may open an endpoint more
/// than once; each connection is a thread).
pub const MAX_CONNECTIONS: usize = 16;

/// The folder name's prefix; the pid and a random part follow.
const DIR_PREFIX: &str = "pixytrack-";

/// The open endpoints.
pub(crate) struct Endpoints {
    dir: Option<tempfile::TempDir>,
    cameras: Vec<String>,
    sockets: Vec<PathBuf>,
    /// The terminal side of each pseudo-terminal, held open so that the simulator's side
    /// keeps working while the program has not opened it yet (or has closed it).
    ptys: Vec<OwnedFd>,
    stop: Arc<AtomicBool>,
    closed: bool,
}

/// Reads packets from a byte stream and answers each one.
fn serve_packets(mut io: impl Read + Write, ep: usize, tx: &Sender<Event>) -> bool {
    let mut dec = Decoder::new();
    let mut buf = [0u8; 512];
    loop {
        let n = match io.read(&mut buf) {
            Ok(0) | Err(_) => return true,
            Ok(n) => n,
        };
        for packet in dec.push(&buf[..n]) {
            let (rtx, rrx) = mpsc::channel();
            if tx
                .send(Event::Packet {
                    ep,
                    packet,
                    reply: rtx,
                })
                .is_err()
            {
                return false;
            }
            let Ok(bytes) = rrx.recv() else {
                return false;
            };
            if io.write_all(&bytes).and_then(|_| io.flush()).is_err() {
                return true;
            }
        }
    }
}

/// Reads motor lines and answers each one.
fn serve_lines(s: UnixStream, tx: &Sender<Event>) -> bool {
    let Ok(mut w) = s.try_clone() else {
        return true;
    };
    let mut rd = BufReader::new(s);
    loop {
        let mut buf = Vec::new();
        match (&mut rd)
            .take(MAX_MOTOR_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
        {
            Ok(0) | Err(_) => return true,
            Ok(_) => {}
        }
        if buf.len() > MAX_MOTOR_LINE && buf.last() != Some(&b'\n') {
            let start = String::from_utf8_lossy(&buf[..200]).into_owned();
            let _ = tx.send(Event::MotorTooLong { start });
            return false;
        }
        let line = String::from_utf8_lossy(&buf).into_owned();
        let (rtx, rrx) = mpsc::channel();
        if tx.send(Event::Motor { line, reply: rtx }).is_err() {
            return false;
        }
        let Ok(bytes) = rrx.recv() else {
            return false;
        };
        if w.write_all(&bytes).is_err() {
            return true;
        }
    }
}

/// Accepts connections until `stop`, each served by its own thread (a program may open an
/// endpoint more than once; it asks one request at a time whichever connection it uses), at
/// most [`MAX_CONNECTIONS`] at once. A connection over the cap, or an endpoint that cannot
/// go on, is reported to the controller (`name` says which endpoint), which ends the run.
fn accept_loop(
    l: UnixListener,
    name: String,
    stop: Arc<AtomicBool>,
    tx: Sender<Event>,
    serve: impl Fn(UnixStream) -> bool + Send + Sync + 'static,
) {
    let serve = Arc::new(serve);
    let live = Arc::new(AtomicUsize::new(0));
    std::thread::spawn(move || {
        let mut reported = false;
        let mut report = |why: String| {
            if !reported {
                reported = true;
                let _ = tx.send(Event::Refused(why));
            }
        };
        for conn in l.incoming() {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let s = match conn {
                Ok(s) => s,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionAborted => continue,
                Err(e) => {
                    report(format!("{name} cannot accept a connection: {e}"));
                    break;
                }
            };
            if live.load(Ordering::SeqCst) >= MAX_CONNECTIONS {
                report(format!(
                    "the program opened more than {MAX_CONNECTIONS} connections at once to \
                     {name}; an endpoint serves at most {MAX_CONNECTIONS}"
                ));
                continue;
            }
            live.fetch_add(1, Ordering::SeqCst);
            let (serve, live2) = (serve.clone(), live.clone());
            let started = std::thread::Builder::new().spawn(move || {
                serve(s);
                live2.fetch_sub(1, Ordering::SeqCst);
            });
            if let Err(e) = started {
                live.fetch_sub(1, Ordering::SeqCst);
                report(format!(
                    "{name}: cannot start a thread for a connection: {e}"
                ));
            }
        }
    });
}

/// Removes the endpoint folders of simulators that no longer run: folders in `tmp` named
/// `pixytrack-<pid>-<anything>` that belong to this user and whose pid is not a live
/// process. Nothing else is touched (a link of that name is not followed).
fn remove_stale(tmp: &Path) {
    let Ok(entries) = std::fs::read_dir(tmp) else {
        return;
    };
    let me = rustix::process::geteuid().as_raw();
    let own = std::process::id();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(DIR_PREFIX))
            .and_then(|rest| rest.split_once('-'))
            .filter(|(p, tail)| {
                !p.is_empty()
                    && p.bytes().all(|b| b.is_ascii_digit())
                    && !tail.is_empty()
                    && tail.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_')
            })
            .and_then(|(p, _)| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid == own {
            continue;
        }
        let Ok(meta) = std::fs::symlink_metadata(e.path()) else {
            continue;
        };
        if !meta.is_dir() || meta.uid() != me {
            continue;
        }
        let alive = i32::try_from(pid)
            .ok()
            .and_then(rustix::process::Pid::from_raw)
            .is_none_or(|p| {
                !matches!(
                    rustix::process::test_kill_process(p),
                    Err(rustix::io::Errno::SRCH)
                )
            });
        if !alive {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A fresh private folder for the sockets: a random name, created exclusively, mode 0700.
fn private_dir() -> std::io::Result<tempfile::TempDir> {
    let tmp = std::env::temp_dir();
    remove_stale(&tmp);
    tempfile::Builder::new()
        .prefix(&format!("{DIR_PREFIX}{}-", std::process::id()))
        .rand_bytes(12)
        .permissions(std::fs::Permissions::from_mode(0o700))
        .tempdir_in(&tmp)
}

/// A pseudo-terminal in raw mode: (the simulator's side, the terminal side, its path).
fn open_pty() -> std::io::Result<(File, OwnedFd, String)> {
    use rustix::pty::{grantpt, openpt, ptsname, unlockpt, OpenptFlags};
    use rustix::termios::{tcgetattr, tcsetattr, OptionalActions};
    let master = openpt(OpenptFlags::RDWR | OpenptFlags::NOCTTY)?;
    grantpt(&master)?;
    unlockpt(&master)?;
    let name = ptsname(&master, Vec::new())?;
    let path = name.to_string_lossy().into_owned();
    let slave: OwnedFd = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)?
        .into();
    let mut t = tcgetattr(&slave)?;
    t.make_raw();
    tcsetattr(&slave, OptionalActions::Now, &t)?;
    Ok((File::from(master), slave, path))
}

impl Endpoints {
    /// Opens `n` camera endpoints on `link` and the motor socket, in a fresh folder.
    pub(crate) fn open(n: usize, link: Pixy2Link, tx: Sender<Event>) -> std::io::Result<Self> {
        let tmp = private_dir()?;
        let dir = tmp.path().to_path_buf();
        let stop = Arc::new(AtomicBool::new(false));
        let mut me = Self {
            dir: Some(tmp),
            cameras: Vec::new(),
            sockets: Vec::new(),
            ptys: Vec::new(),
            stop: stop.clone(),
            closed: false,
        };
        for ep in 0..n {
            match link {
                Pixy2Link::Socket => {
                    let p = dir.join(format!("pixy2-{}.sock", ep + 1));
                    let l = UnixListener::bind(&p)?;
                    let tx2 = tx.clone();
                    let name = format!("camera endpoint {} (PIXYTRACK_PIXY2_{})", ep + 1, ep + 1);
                    accept_loop(l, name, stop.clone(), tx.clone(), move |s| {
                        serve_packets(s, ep, &tx2)
                    });
                    me.cameras.push(p.display().to_string());
                    me.sockets.push(p);
                }
                Pixy2Link::Pty => {
                    let (master, slave, path) = open_pty()?;
                    let tx = tx.clone();
                    std::thread::spawn(move || {
                        serve_packets(master, ep, &tx);
                    });
                    me.ptys.push(slave);
                    me.cameras.push(path);
                }
            }
        }
        let p = dir.join("motors.sock");
        let l = UnixListener::bind(&p)?;
        let name = "the motor endpoint (PIXYTRACK_MOTORS)".to_string();
        accept_loop(l, name, stop, tx.clone(), move |s| serve_lines(s, &tx));
        me.sockets.push(p);
        Ok(me)
    }

    /// The camera endpoints' paths, endpoint 1 first.
    pub(crate) fn camera_paths(&self) -> Vec<String> {
        self.cameras.clone()
    }

    /// The motor socket's path.
    pub(crate) fn motors_path(&self) -> String {
        self.sockets
            .last()
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    }

    /// Stops accepting, wakes the accepting threads, closes the terminals and removes the
    /// folder.
    pub(crate) fn close(&mut self) {
        if self.closed {
            return;
        }
        self.closed = true;
        self.stop.store(true, Ordering::SeqCst);
        for p in &self.sockets {
            let _ = UnixStream::connect(p);
        }
        self.ptys.clear();
        if let Some(d) = self.dir.take() {
            let _ = d.close();
        }
    }
}

impl Drop for Endpoints {
    fn drop(&mut self) {
        self.close();
    }
}

//! The endpoints of a `pixy2` program: one Unix-domain socket or pseudo-terminal per camera,
//! and the motor socket, each served by a thread that frames what it reads and hands it to the
//! controller, one request at a time, waiting for the answer before reading on.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::fd::OwnedFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Sender};
use std::sync::Arc;

use super::protocol::Decoder;
use super::Event;
use crate::config::Pixy2Link;

static NEXT: AtomicU64 = AtomicU64::new(0);

/// The open endpoints.
pub(crate) struct Endpoints {
    dir: PathBuf,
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
        let mut line = String::new();
        match (&mut rd).take(1 << 16).read_line(&mut line) {
            Ok(0) | Err(_) => return true,
            Ok(_) => {}
        }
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
/// endpoint more than once; it asks one request at a time whichever connection it uses).
fn accept_loop(
    l: UnixListener,
    stop: Arc<AtomicBool>,
    serve: impl Fn(UnixStream) -> bool + Send + Sync + 'static,
) {
    let serve = Arc::new(serve);
    std::thread::spawn(move || {
        for conn in l.incoming() {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let Ok(s) = conn else { continue };
            let serve = serve.clone();
            std::thread::spawn(move || serve(s));
        }
    });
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
        let dir = std::env::temp_dir().join(format!(
            "pixytrack-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir)?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut me = Self {
            dir: dir.clone(),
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
                    let tx = tx.clone();
                    accept_loop(l, stop.clone(), move |s| serve_packets(s, ep, &tx));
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
        accept_loop(l, stop, move |s| serve_lines(s, &tx));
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
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

impl Drop for Endpoints {
    fn drop(&mut self) {
        self.close();
    }
}

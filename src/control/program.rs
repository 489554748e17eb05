//! A controller's program as an operating-system process (`external` and `pixy2`): how it is
//! started, how what it writes reaches `controller.log`, and how it and everything it started
//! are ended with the run.
//!
//! - **Its own process group.** The program is the leader of a new process group, so the
//!   whole group (children that did not leave it, `sh -c` wrappers included) is signalled
//!   at once.
//! - **Found again.** On Linux the simulator makes itself a child subreaper
//!   (`PR_SET_CHILD_SUBREAPER`, once per process), so a grandchild that escaped with
//!   `setsid` and lost its parent is re-parented to the simulator rather than to init, and
//!   the program's environment carries [`ID_VAR`], a value unique to this program, which its
//!   descendants inherit. At the end every process of the group, every process that carries
//!   the value, and every descendant of those is ended: SIGTERM, then SIGKILL after
//!   [`TERM_GRACE`]; the ones that are the simulator's children are reaped.
//! - **A capped log.** The program's output is drained by one thread per pipe as fast as it
//!   comes (the program never blocks on a full pipe) into `controller.log`, up to
//!   `controller.log_limit` bytes; the rest is counted, and the count is said in a last line
//!   of the log and in `summary.json` (`controller_log_dropped_bytes`).
//! - **Waits that wake.** Every wait on the program wakes at least every [`POLL`] to look at
//!   the run's stop flag ([`super::ControllerEnv::stop`]).

use std::collections::{HashMap, HashSet, VecDeque};
use std::fs::File;
use std::io::{ErrorKind, Read, Write};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Once};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rustix::process::{Pid, Signal};

use super::controller::ControllerError;

/// The environment variable that marks a program and its descendants: `<simulator pid>-<n>`,
/// unique among the programs running on the machine.
pub const ID_VAR: &str = "PIXYTRACK_CONTROLLER_ID";

/// How long the processes of a program may take to end after SIGTERM before SIGKILL.
pub const TERM_GRACE: Duration = Duration::from_millis(300);

/// The longest a wait on the program sleeps before it looks at the stop flag again.
pub const POLL: Duration = Duration::from_millis(50);

/// Lines of output kept for the failure report.
const TAIL: usize = 20;

/// A line of the tail is cut to this many characters.
const TAIL_CHARS: usize = 200;

/// Bytes one pipe read takes.
const CHUNK: usize = 64 << 10;

static NEXT_ID: AtomicU64 = AtomicU64::new(0);
static SUBREAPER: Once = Once::new();

/// Pids of the programs this process started and still owns (their `Child` reaps them), so
/// that the reaping of orphans never takes one of them.
static OWNED: Mutex<Vec<i32>> = Mutex::new(Vec::new());

/// `controller.log`, written up to its limit.
pub(crate) struct LogSink {
    state: Mutex<SinkState>,
}

struct SinkState {
    file: Option<File>,
    written: u64,
    limit: u64,
    dropped: u64,
    /// The count said in the log's last line, once the log is closed.
    closed: Option<u64>,
}

impl LogSink {
    fn new(file: Option<File>, limit: u64) -> Self {
        Self {
            state: Mutex::new(SinkState {
                file,
                written: 0,
                limit,
                dropped: 0,
                closed: None,
            }),
        }
    }

    /// Writes what fits under the limit and counts the rest. Without a file (a run that
    /// keeps no folder) nothing is written or counted; once the log is closed, nothing more.
    fn write(&self, bytes: &[u8]) {
        let Ok(mut s) = self.state.lock() else {
            return;
        };
        if s.closed.is_some() || s.file.is_none() {
            return;
        }
        let room = s.limit.saturating_sub(s.written);
        let n = (bytes.len() as u64).min(room) as usize;
        if let (Some(f), true) = (s.file.as_mut(), n > 0) {
            // A full disk is not the program's failure: the bytes are counted as written.
            let _ = f.write_all(&bytes[..n]);
        }
        s.written += n as u64;
        s.dropped += (bytes.len() - n) as u64;
    }

    /// Closes the log: a last line says how many bytes the limit kept out. Idempotent.
    fn close(&self) -> u64 {
        let Ok(mut s) = self.state.lock() else {
            return 0;
        };
        if let Some(d) = s.closed {
            return d;
        }
        let (dropped, limit) = (s.dropped, s.limit);
        if let (Some(f), true) = (s.file.as_mut(), dropped > 0) {
            let _ = write!(
                f,
                "\n[pixytrack] controller.log stopped at its limit of {limit} bytes \
                 (controller.log_limit): {dropped} more bytes of the program's output were \
                 discarded\n"
            );
        }
        if let Some(f) = s.file.as_mut() {
            let _ = f.flush();
        }
        s.closed = Some(dropped);
        dropped
    }

    /// Bytes kept out of the log so far (the count its last line says, once closed).
    fn dropped(&self) -> u64 {
        self.state
            .lock()
            .map(|s| s.closed.unwrap_or(s.dropped))
            .unwrap_or(0)
    }
}

/// The last lines of the program's output, for the failure report.
type Tail = Arc<Mutex<VecDeque<String>>>;

/// Cuts a line to [`TAIL_CHARS`] characters for a report.
pub(crate) fn clip(s: &str) -> String {
    let t: String = s.chars().take(TAIL_CHARS).collect();
    if t.len() < s.len() {
        format!("{t}...")
    } else {
        t
    }
}

/// One pipe's reader: the unfinished line it has seen, for the tail.
struct LineTail {
    cur: Vec<u8>,
    tail: Tail,
}

impl LineTail {
    fn push_line(&mut self) {
        let line = String::from_utf8_lossy(&self.cur);
        let line = clip(line.trim_end());
        self.cur.clear();
        if let Ok(mut t) = self.tail.lock() {
            t.push_back(line);
            while t.len() > TAIL {
                t.pop_front();
            }
        }
    }

    fn extend(&mut self, piece: &[u8]) {
        let room = (4 * TAIL_CHARS).saturating_sub(self.cur.len());
        self.cur.extend_from_slice(&piece[..piece.len().min(room)]);
    }

    /// Feeds a piece of output; only the last [`TAIL`] whole lines of it are looked at, so
    /// the cost does not grow with a flood of short lines.
    fn feed(&mut self, seg: &[u8]) {
        let pieces: Vec<&[u8]> = seg.rsplitn(TAIL + 2, |b| *b == b'\n').collect();
        let n = pieces.len();
        if n == TAIL + 2 {
            // At least TAIL + 1 line ends: whatever came before is pushed out anyway.
            self.cur.clear();
            for p in pieces[1..=TAIL].iter().rev() {
                self.extend(p);
                self.push_line();
            }
        } else {
            for (i, p) in pieces.iter().rev().enumerate() {
                self.extend(p);
                if i + 1 < n {
                    self.push_line();
                }
            }
            return;
        }
        self.extend(pieces[0]);
    }
}

/// Drains one pipe into the log and the tail until it closes. Whole lines are written
/// together (so that two pipes into one log interleave by lines), a line longer than a chunk
/// in pieces.
fn pump(mut rd: impl Read + Send + 'static, log: Arc<LogSink>, tail: Tail) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut lt = LineTail {
            cur: Vec::new(),
            tail,
        };
        let mut pending: Vec<u8> = Vec::with_capacity(CHUNK);
        let mut buf = vec![0u8; CHUNK];
        loop {
            let n = match rd.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => n,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(_) => break,
            };
            pending.extend_from_slice(&buf[..n]);
            let cut = match pending.iter().rposition(|b| *b == b'\n') {
                Some(i) => i + 1,
                None if pending.len() >= CHUNK => pending.len(),
                None => continue,
            };
            log.write(&pending[..cut]);
            lt.feed(&pending[..cut]);
            pending.drain(..cut);
        }
        if !pending.is_empty() {
            log.write(&pending);
            lt.feed(&pending);
        }
        if !lt.cur.is_empty() {
            lt.push_line();
        }
    })
}

/// How the program's standard streams are set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Streams {
    /// stdin and stdout are pipes to the simulator (the external protocol); stderr goes to
    /// the log.
    Protocol,
    /// stdin is empty; stdout and stderr go to the log (the `pixy2` link).
    LogBoth,
}

/// A running program and what it started.
pub(crate) struct Program {
    child: Child,
    pgid: Pid,
    id: String,
    log: Arc<LogSink>,
    tail: Tail,
    pumps: Vec<JoinHandle<()>>,
    stop: Option<Arc<AtomicBool>>,
    status: Option<ExitStatus>,
    ended: bool,
}

/// What the simulator knows of another process, from `/proc`.
struct ProcInfo {
    pid: i32,
    ppid: i32,
    pgid: i32,
    sid: i32,
    zombie: bool,
}

/// Reads `/proc/<pid>/stat`: (state, ppid, pgid, session).
fn stat_of(pid: i32) -> Option<ProcInfo> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name is in parentheses and may hold anything: the fields follow the last `)`.
    let rest = &s[s.rfind(')')? + 1..];
    let mut f = rest.split_whitespace();
    let state = f.next()?;
    let ppid = f.next()?.parse().ok()?;
    let pgid = f.next()?.parse().ok()?;
    let sid = f.next()?.parse().ok()?;
    Some(ProcInfo {
        pid,
        ppid,
        pgid,
        sid,
        zombie: state == "Z" || state == "X",
    })
}

/// Every process `/proc` lists.
fn all_processes() -> Vec<ProcInfo> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok())
        .filter_map(|e| e.file_name().to_str().and_then(|n| n.parse::<i32>().ok()))
        .filter_map(stat_of)
        .collect()
}

/// Whether a process's environment holds `needle` (`NAME=value\0`); false where it cannot be
/// read (another user's process, a zombie).
fn environ_has(pid: i32, needle: &[u8]) -> bool {
    std::fs::read(format!("/proc/{pid}/environ"))
        .map(|env| {
            env.split(|b| *b == 0)
                .any(|kv| kv == &needle[..needle.len() - 1])
        })
        .unwrap_or(false)
}

fn pid(raw: i32) -> Option<Pid> {
    Pid::from_raw(raw)
}

impl Program {
    /// Starts `cmd` (program and arguments set, `dir` its folder) with `streams`, its output
    /// into `log` (none: only the tail is kept) capped at `limit` bytes.
    pub(crate) fn spawn(
        mut cmd: Command,
        program: &str,
        dir: &Path,
        streams: Streams,
        log: Option<&Path>,
        limit: u64,
        stop: Option<Arc<AtomicBool>>,
    ) -> Result<(Self, Option<ChildStdin>, Option<ChildStdout>), ControllerError> {
        #[cfg(any(target_os = "linux", target_os = "android"))]
        SUBREAPER.call_once(|| {
            // Not fatal: without it an escaped grandchild is still found by its marker while
            // it lives; it is only not re-parented here.
            let _ = rustix::process::set_child_subreaper(Some(rustix::process::getpid()));
        });
        let file = match log {
            Some(p) => Some(File::create(p).map_err(|source| ControllerError::Log {
                file: p.display().to_string(),
                source,
            })?),
            None => None,
        };
        let id = format!(
            "{}-{}",
            std::process::id(),
            NEXT_ID.fetch_add(1, Ordering::SeqCst)
        );
        cmd.current_dir(dir)
            .env(ID_VAR, &id)
            .process_group(0)
            .stderr(Stdio::piped());
        match streams {
            Streams::Protocol => cmd.stdin(Stdio::piped()).stdout(Stdio::piped()),
            Streams::LogBoth => cmd.stdin(Stdio::null()).stdout(Stdio::piped()),
        };
        let mut owned = OWNED.lock().unwrap_or_else(|e| e.into_inner());
        let mut child = cmd.spawn().map_err(|source| ControllerError::Spawn {
            program: program.to_string(),
            dir: dir.display().to_string(),
            source,
        })?;
        let raw = child.id() as i32;
        owned.push(raw);
        drop(owned);
        let sink = Arc::new(LogSink::new(file, limit));
        let tail: Tail = Arc::new(Mutex::new(VecDeque::new()));
        let mut pumps = Vec::new();
        if let Some(e) = child.stderr.take() {
            pumps.push(pump(e, sink.clone(), tail.clone()));
        }
        let mut stdout = child.stdout.take();
        if streams == Streams::LogBoth {
            if let Some(o) = stdout.take() {
                pumps.push(pump(o, sink.clone(), tail.clone()));
            }
        }
        let stdin = child.stdin.take();
        let me = Self {
            pgid: pid(raw).expect("a child's pid is positive"),
            child,
            id,
            log: sink,
            tail,
            pumps,
            stop,
            status: None,
            ended: false,
        };
        Ok((me, stdin, stdout))
    }

    /// Whether the run has been asked to stop.
    pub(crate) fn stopped(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }

    /// The run's stop flag, if it has one.
    pub(crate) fn stop_flag(&self) -> Option<Arc<AtomicBool>> {
        self.stop.clone()
    }

    /// The program's exit status, if it has exited (the program itself, not its children).
    /// The program is not reaped before [`Self::end`]: while it is a zombie its pid, the
    /// group's id, cannot be taken by another process, so the group signalled at the end is
    /// the program's.
    pub(crate) fn try_status(&mut self) -> Option<ExitStatus> {
        use rustix::process::{waitid, WaitId, WaitIdOptions};
        use std::os::unix::process::ExitStatusExt;
        if self.status.is_none() {
            let opts = WaitIdOptions::EXITED | WaitIdOptions::NOHANG | WaitIdOptions::NOWAIT;
            if let Ok(Some(st)) = waitid(WaitId::Pid(self.pgid), opts) {
                let raw = match (st.exit_status(), st.terminating_signal()) {
                    (Some(code), _) => (code & 0xff) << 8,
                    (None, Some(sig)) => sig | if st.dumped() { 0x80 } else { 0 },
                    _ => return None,
                };
                self.status = Some(ExitStatus::from_raw(raw));
            }
        }
        self.status
    }

    /// Waits up to `grace` for the program to exit (sooner when the run is stopped).
    pub(crate) fn wait_exit(&mut self, grace: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + grace;
        loop {
            if let Some(s) = self.try_status() {
                return Some(s);
            }
            if Instant::now() >= deadline || self.stopped() {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The last lines of the program's output, after giving the readers up to `wait` to
    /// reach the end of the pipes (a grandchild that keeps a pipe open must not hang the run).
    pub(crate) fn tail(&mut self, wait: Duration) -> Vec<String> {
        let deadline = Instant::now() + wait;
        while self.pumps.iter().any(|h| !h.is_finished()) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
        }
        self.tail
            .lock()
            .map(|t| t.iter().cloned().collect())
            .unwrap_or_default()
    }

    /// Bytes of output kept out of `controller.log` by its limit.
    pub(crate) fn log_dropped(&self) -> u64 {
        self.log.dropped()
    }

    /// The processes that belong to the program: its group, those that carry its marker,
    /// and their descendants (never this process).
    fn members(&self) -> Vec<ProcInfo> {
        let me = std::process::id() as i32;
        let pgid = self.pgid.as_raw_nonzero().get();
        let needle = format!("{ID_VAR}={}\0", self.id).into_bytes();
        let procs = all_processes();
        let mut mine: HashSet<i32> = procs
            .iter()
            .filter(|p| p.pid != me)
            .filter(|p| p.pgid == pgid || (!p.zombie && environ_has(p.pid, &needle)))
            .map(|p| p.pid)
            .collect();
        mine.insert(pgid);
        // Descendants, by parent links (a child that left the group and cleared its
        // environment is still a child).
        let mut children: HashMap<i32, Vec<i32>> = HashMap::new();
        for p in &procs {
            children.entry(p.ppid).or_default().push(p.pid);
        }
        let mut todo: Vec<i32> = mine.iter().copied().collect();
        while let Some(p) = todo.pop() {
            for &c in children.get(&p).map(Vec::as_slice).unwrap_or(&[]) {
                if c != me && mine.insert(c) {
                    todo.push(c);
                }
            }
        }
        procs
            .into_iter()
            .filter(|p| mine.contains(&p.pid))
            .collect()
    }

    fn signal_all(&self, members: &[ProcInfo], sig: Signal) {
        let _ = rustix::process::kill_process_group(self.pgid, sig);
        for p in members.iter().filter(|p| !p.zombie) {
            if let Some(q) = pid(p.pid) {
                let _ = rustix::process::kill_process(q, sig);
            }
        }
    }

    /// Ends the program and everything it started: SIGTERM to each, SIGKILL after
    /// [`TERM_GRACE`] to what is left, then reaps them (the program, and the processes
    /// re-parented to the simulator). Closes the log. Returns the program's exit status.
    pub(crate) fn end(&mut self) -> Option<ExitStatus> {
        if self.ended {
            return self.status;
        }
        self.ended = true;
        let me = std::process::id() as i32;
        let leader = self.pgid.as_raw_nonzero().get();
        let live = |m: &[ProcInfo]| m.iter().any(|p| !p.zombie);
        let mut members = self.members();
        if live(&members) {
            self.signal_all(&members, Signal::TERM);
            let deadline = Instant::now() + TERM_GRACE;
            let mut last_scan = Instant::now();
            while Instant::now() < deadline && live(&members) {
                std::thread::sleep(Duration::from_millis(10));
                if last_scan.elapsed() >= Duration::from_millis(100) {
                    members = self.members();
                    last_scan = Instant::now();
                } else {
                    for p in members.iter_mut() {
                        p.zombie = stat_of(p.pid).is_none_or(|s| s.zombie);
                    }
                }
            }
        }
        // SIGKILL what is left (again, for what it forks meanwhile) and reap what was
        // re-parented here, until nothing of the program is left; bounded, as a process in
        // uninterruptible sleep may take long to die.
        let deadline = Instant::now() + Duration::from_secs(1);
        loop {
            members = self.members();
            if live(&members) {
                self.signal_all(&members, Signal::KILL);
            }
            let mut left = false;
            for p in members.iter().filter(|p| p.pid != leader) {
                if p.zombie && p.ppid == me {
                    if let Some(q) = pid(p.pid) {
                        let _ =
                            rustix::process::waitpid(Some(q), rustix::process::WaitOptions::NOHANG);
                    }
                } else {
                    // Alive, or a zombie about to be re-parented here.
                    left = true;
                }
            }
            if !left || Instant::now() >= deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.try_status();
        if self.status.is_none() {
            let _ = self.child.kill();
        }
        // Reaped only now (see `try_status`).
        match self.child.wait() {
            Ok(st) if self.status.is_none() => self.status = Some(st),
            _ => {}
        }
        if let Ok(mut owned) = OWNED.lock() {
            owned.retain(|p| *p != leader);
        }
        reap_orphans();
        // The pipes close with the last process; the readers then reach their end.
        let _ = self.tail(Duration::from_millis(500));
        self.log.close();
        self.status
    }
}

/// Reaps the zombies re-parented to this process that no `Child` owns: processes that left
/// their session (`setsid`) and whose parent died, so that a long sweep of programs that
/// fork does not fill the process table. A process in this process's own session that is
/// not a known program is left alone (it may be another part of the program's host's
/// `Child`).
fn reap_orphans() {
    let me = std::process::id() as i32;
    let Some(my_sid) = stat_of(me).map(|s| s.sid) else {
        return;
    };
    let owned = OWNED.lock().map(|o| o.clone()).unwrap_or_default();
    for p in all_processes() {
        if p.ppid == me && p.zombie && p.sid != my_sid && !owned.contains(&p.pid) {
            if let Some(q) = pid(p.pid) {
                let _ = rustix::process::waitpid(Some(q), rustix::process::WaitOptions::NOHANG);
            }
        }
    }
}

impl Drop for Program {
    fn drop(&mut self) {
        self.end();
    }
}

/// Writes all of `bytes` to the program's stdin without ever blocking for longer than
/// [`POLL`]: `keep_waiting` is asked each time the pipe is full and says whether to go on
/// (Err: give up with that reason).
pub(crate) fn write_all_polled(
    w: &mut ChildStdin,
    bytes: &[u8],
    mut keep_waiting: impl FnMut() -> Result<(), WriteStop>,
) -> Result<(), WriteStop> {
    use rustix::event::{poll, PollFd, PollFlags, Timespec};
    let mut off = 0;
    while off < bytes.len() {
        match w.write(&bytes[off..]) {
            Ok(0) => return Err(WriteStop::Io(std::io::Error::from(ErrorKind::WriteZero))),
            Ok(n) => off += n,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                keep_waiting()?;
                let mut fds = [PollFd::new(&*w, PollFlags::OUT)];
                let t = Timespec {
                    tv_sec: 0,
                    tv_nsec: POLL.as_nanos() as _,
                };
                let _ = poll(&mut fds, Some(&t));
            }
            Err(e) => return Err(WriteStop::Io(e)),
        }
    }
    Ok(())
}

/// Makes the simulator's end of a pipe non-blocking (the program's end is its own).
pub(crate) fn set_nonblocking(w: &ChildStdin) -> std::io::Result<()> {
    use rustix::fs::{fcntl_getfl, fcntl_setfl, OFlags};
    let flags = fcntl_getfl(w)?;
    fcntl_setfl(w, flags | OFlags::NONBLOCK)?;
    Ok(())
}

/// Why a write to the program gave up.
#[derive(Debug)]
pub(crate) enum WriteStop {
    /// The pipe failed (the program closed its stdin or exited).
    Io(std::io::Error),
    /// The program did not read for too long.
    Timeout,
    /// The run was asked to stop.
    Stopped,
}

/// What `check` and `run` verify of `controller.command` before a run of an `external` or
/// `pixy2` controller: the program exists and this user may execute it. A name without a
/// `/` is looked up in `PATH`, as the run's start looks it up; a path is taken in the
/// scenario's folder, where the program runs.
pub fn check_command(sc: &crate::config::Scenario) -> Result<(), crate::config::InvalidKey> {
    use crate::config::{ControllerKind, InvalidKey};
    let c = &sc.controller;
    if !matches!(c.kind, ControllerKind::External | ControllerKind::Pixy2) {
        return Ok(());
    }
    let Some(program) = c.command.first().filter(|p| !p.trim().is_empty()) else {
        // The schema check reports a missing program.
        return Ok(());
    };
    let dir = c.workdir.0.clone().unwrap_or_else(|| ".".into());
    let bad = |msg: String| Err(InvalidKey::new("controller.command", msg));
    let candidates: Vec<std::path::PathBuf> = if program.contains('/') {
        vec![dir.join(program)]
    } else {
        std::env::var_os("PATH")
            .map(|p| {
                std::env::split_paths(&p)
                    .map(|d| {
                        if d.as_os_str().is_empty() {
                            ".".into()
                        } else {
                            d
                        }
                    })
                    .map(|d| d.join(program))
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut not_executable = None;
    for p in &candidates {
        match std::fs::metadata(p) {
            Ok(m) if m.is_file() => {
                if rustix::fs::access(p, rustix::fs::Access::EXEC_OK).is_ok() {
                    return Ok(());
                }
                not_executable.get_or_insert(p.clone());
            }
            Ok(_) if !program.contains('/') => {}
            Ok(_) => return bad(format!("`{program}` (in {}) is not a file", dir.display())),
            Err(_) => {}
        }
    }
    let hint = "run a script through its interpreter, e.g. [\"python3\", \"my_controller.py\"]";
    match not_executable {
        Some(p) => bad(format!(
            "`{program}` ({}) is not executable (no execute permission for this user); \
             set its execute bit or {hint}",
            p.display()
        )),
        None if program.contains('/') => bad(format!(
            "`{program}` does not exist (looked for in {}, the scenario's folder, where the \
             program runs)",
            dir.display()
        )),
        None => bad(format!(
            "`{program}` is not a program on PATH; give its path or {hint}"
        )),
    }
}

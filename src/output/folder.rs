//! The output folder of one run.
//!
//! - **One run at a time**: a run holds an exclusive lock on [`LOCK_FILE`] in the folder for as
//!   long as it lasts; a second run into the same folder fails at once with
//!   [`OutputError::Busy`], naming the folder and the run that holds it (its process id,
//!   start time and command line, written into the lock file).
//! - **Nothing is replaced until the run ends**: a run writes its files into [`STAGING_DIR`]
//!   inside the folder and [`OutputFolder::commit`] moves them into place when it ends (also
//!   when it was interrupted: its summary then says `interrupted`). A run that fails, or a
//!   process that is killed, leaves the previous run's files as they were; its own partial
//!   files are removed (or, after a kill, by the next run).
//! - **One run in the folder**: the commit removes every output of an earlier run that this
//!   run did not write (an old `video.mp4` after a `--no-video` rerun, old plots). Files the
//!   run does not know (a user's notes) are never touched.
//! - **All or nothing**: the commit first checks every name it will replace (nothing in the
//!   way, see below), then moves the earlier run's files aside into [`PREVIOUS_DIR`], then
//!   moves the new ones into place; if a move fails, the new files are taken out again and
//!   the earlier ones put back. A process killed during a commit leaves [`PREVIOUS_DIR`]: the
//!   next run puts those files back if the commit had not reached `summary.json`.
//! - **No links followed**: a symbolic link inside the folder where a run locks, writes or
//!   replaces a file or folder ([`LOCK_FILE`], `plots/`, every name of [`RUN_FILES`]) is
//!   refused with [`OutputError::Link`] naming it, never followed (the lock file is opened
//!   with `O_NOFOLLOW`). A link at a file's own name is replaced, as any earlier file is.

use std::fs::File;
use std::io::{Read as _, Seek as _, Write as _};
use std::path::{Path, PathBuf};

use super::OutputError;

/// Name of the lock file held by the run in progress.
pub const LOCK_FILE: &str = ".pixytrack.lock";

/// Name of the folder, inside the output folder, where a run writes its files until it ends.
pub const STAGING_DIR: &str = ".pixytrack-partial";

/// Name of the folder, inside the output folder, that holds the earlier run's files while a
/// commit replaces them.
pub const PREVIOUS_DIR: &str = ".pixytrack-previous";

/// Every file a run may write, relative to its folder; on commit, those this run did not
/// write are removed.
pub const RUN_FILES: &[&str] = &[
    "log.csv",
    "summary.json",
    "controller.log",
    "video.mp4",
    "video.gif",
    "run.mcap",
    "plots/trajectory.png",
    "plots/errors.png",
    "plots/wheels.png",
    "plots/v_over_w.png",
];

/// The summary is moved into place last: a folder whose `summary.json` is there holds a whole
/// run.
const LAST_FILE: &str = "summary.json";

/// An output folder locked for one run, with its staging folder.
#[derive(Debug)]
pub struct OutputFolder {
    dir: PathBuf,
    staging: PathBuf,
    /// Held open (and locked) until the folder is dropped.
    _lock: File,
    /// Whether this run created the folder (a run that fails then removes it again).
    created: bool,
    committed: bool,
}

impl OutputFolder {
    /// Creates `dir` if needed and locks it for this run; a staging folder left by a killed
    /// run is removed. Fails at once with [`OutputError::Busy`] if another run holds it.
    pub fn open(dir: &Path) -> Result<Self, OutputError> {
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| OutputError::io(dir, e))?;
        let lock_path = dir.join(LOCK_FILE);
        refuse_link(&lock_path)?;
        // Not truncated before the lock is held: its text names the run that holds it.
        let mut options = std::fs::OpenOptions::new();
        options.read(true).write(true).create(true).truncate(false);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt as _;
            // A link planted after the check above is not followed either.
            options.custom_flags(rustix::fs::OFlags::NOFOLLOW.bits() as i32);
        }
        let mut lock = options.open(&lock_path).map_err(|e| {
            if is_link(&lock_path) {
                OutputError::Link {
                    path: lock_path.display().to_string(),
                }
            } else {
                OutputError::io(&lock_path, e)
            }
        })?;
        match fs4::FileExt::try_lock(&lock) {
            Ok(()) => {}
            Err(fs4::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = lock.read_to_string(&mut holder);
                let holder = holder.trim();
                return Err(OutputError::Busy {
                    folder: dir.display().to_string(),
                    holder: if holder.is_empty() {
                        "a run that is starting".to_string()
                    } else {
                        holder.replace('\n', "; ")
                    },
                });
            }
            Err(fs4::TryLockError::Error(e)) => return Err(OutputError::io(&lock_path, e)),
        }
        let info = format!(
            "pid {}, started {}, command: {}\n",
            std::process::id(),
            humantime::format_rfc3339_seconds(std::time::SystemTime::now()),
            std::env::args().collect::<Vec<_>>().join(" ")
        );
        lock.set_len(0)
            .and_then(|()| lock.rewind())
            .and_then(|()| lock.write_all(info.as_bytes()))
            .and_then(|()| lock.flush())
            .map_err(|e| OutputError::io(&lock_path, e))?;
        restore_previous(dir)?;
        let staging = dir.join(STAGING_DIR);
        remove_any(&staging)?;
        std::fs::create_dir(&staging).map_err(|e| OutputError::io(&staging, e))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            staging,
            _lock: lock,
            created,
            committed: false,
        })
    }

    /// The output folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the run writes `name` (a path relative to the folder, e.g. `plots/errors.png`)
    /// until it ends.
    pub fn staged(&self, name: &str) -> PathBuf {
        self.staging.join(name)
    }

    /// Moves every staged file into place (replacing the earlier run's file of the same
    /// name), removes the earlier run's outputs this run did not write, and removes the
    /// staging folder. All or nothing: if it fails, the earlier run's files are as they were.
    /// The lock is held until `self` is dropped.
    pub fn commit(&mut self) -> Result<(), OutputError> {
        self.commit_with(&mut |_| Ok(()))
    }

    /// [`Self::commit`], with `before_move(k)` called before the `k`-th new file is moved in
    /// (a failure there is handled as a failed move: the unit tests' way to fail one).
    fn commit_with(
        &mut self,
        before_move: &mut dyn FnMut(usize) -> std::io::Result<()>,
    ) -> Result<(), OutputError> {
        let mut staged = Vec::new();
        collect_files(&self.staging, Path::new(""), &mut staged)?;
        staged.sort_by_key(|p| p == Path::new(LAST_FILE));
        // Every name this commit replaces or removes: the staged files and the earlier run's.
        let mut names: Vec<PathBuf> = staged.clone();
        for name in RUN_FILES {
            if !names.iter().any(|n| n == Path::new(name)) {
                names.push(PathBuf::from(name));
            }
        }
        // Nothing is moved unless every name can take its file: no links on the way, no
        // folder where a file goes, no file where a folder goes.
        for rel in &names {
            check_name(&self.dir, rel)?;
        }
        // The earlier run's files go aside, the summary first (a folder without one holds no
        // whole run), ...
        let previous = self.dir.join(PREVIOUS_DIR);
        remove_any(&previous)?;
        std::fs::create_dir(&previous).map_err(|e| OutputError::io(&previous, e))?;
        let mut aside: Vec<&Path> = Vec::new();
        let mut order: Vec<&PathBuf> = names.iter().collect();
        order.sort_by_key(|p| p.as_path() != Path::new(LAST_FILE));
        for rel in order {
            let from = self.dir.join(rel);
            if std::fs::symlink_metadata(&from).is_err() {
                continue;
            }
            let to = previous.join(rel);
            let moved = match to.parent() {
                Some(p) => std::fs::create_dir_all(p),
                None => Ok(()),
            }
            .and_then(|()| std::fs::rename(&from, &to));
            if let Err(e) = moved {
                self.put_back(&aside, &[]);
                return Err(OutputError::io(&from, e));
            }
            aside.push(rel);
        }
        // ... then the new ones come in, the summary last.
        let mut placed: Vec<&Path> = Vec::new();
        for (k, rel) in staged.iter().enumerate() {
            let to = self.dir.join(rel);
            let moved = before_move(k)
                .and_then(|()| match rel.parent() {
                    Some(p) if !p.as_os_str().is_empty() => create_dir_here(&self.dir.join(p)),
                    _ => Ok(()),
                })
                .and_then(|()| std::fs::rename(self.staging.join(rel), &to));
            if let Err(e) = moved {
                self.put_back(&aside, &placed);
                return Err(OutputError::io(&to, e));
            }
            placed.push(rel);
        }
        let _ = std::fs::remove_dir_all(&previous);
        // An empty plots/ folder of an earlier run goes too (a folder with other files stays).
        let _ = std::fs::remove_dir(self.dir.join("plots"));
        remove_any(&self.staging)?;
        self.committed = true;
        Ok(())
    }

    /// Undoes a commit that failed part way: the new files `placed` go back into staging
    /// (removed with it) and the earlier files `aside` come back from [`PREVIOUS_DIR`].
    fn put_back(&self, aside: &[&Path], placed: &[&Path]) {
        for rel in placed {
            let _ = std::fs::rename(self.dir.join(rel), self.staging.join(rel));
        }
        let previous = self.dir.join(PREVIOUS_DIR);
        for rel in aside {
            let _ = std::fs::rename(previous.join(rel), self.dir.join(rel));
        }
        let _ = std::fs::remove_dir_all(&previous);
    }
}

impl Drop for OutputFolder {
    /// A run that did not commit (it failed) leaves the earlier run's files untouched and
    /// removes its own partial files (and the folder, if it made it and nothing else is there).
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
            if self.created {
                let _ = std::fs::remove_file(self.dir.join(LOCK_FILE));
                let _ = std::fs::remove_dir(&self.dir);
            }
        }
    }
}

/// Whether `p` is a symbolic link (not followed).
fn is_link(p: &Path) -> bool {
    std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_symlink())
}

/// [`OutputError::Link`] if `p` is a symbolic link.
fn refuse_link(p: &Path) -> Result<(), OutputError> {
    if is_link(p) {
        return Err(OutputError::Link {
            path: p.display().to_string(),
        });
    }
    Ok(())
}

/// Whether the file `rel` can be put into `dir`: every folder on its way inside `dir` is a
/// real folder (or absent), and `rel` itself is no folder. A link at `rel` itself is fine:
/// a rename replaces the link, it does not follow it.
fn check_name(dir: &Path, rel: &Path) -> Result<(), OutputError> {
    let mut at = dir.to_path_buf();
    let parts: Vec<_> = rel.components().collect();
    for (k, part) in parts.iter().enumerate() {
        at.push(part);
        let last = k + 1 == parts.len();
        match std::fs::symlink_metadata(&at) {
            Err(_) => return Ok(()),
            Ok(m) if m.file_type().is_symlink() && !last => {
                return Err(OutputError::Link {
                    path: at.display().to_string(),
                })
            }
            Ok(m) if last && m.is_dir() => {
                return Err(OutputError::InTheWay {
                    path: at.display().to_string(),
                    found: "a folder",
                    wanted: "a file",
                })
            }
            Ok(m) if !last && !m.is_dir() => {
                return Err(OutputError::InTheWay {
                    path: at.display().to_string(),
                    found: "a file",
                    wanted: "a folder",
                })
            }
            Ok(_) => {}
        }
    }
    Ok(())
}

/// Creates the folder `p` (its parent exists) unless it is there; a link there is refused.
fn create_dir_here(p: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => Ok(()),
        Ok(_) => Err(std::io::Error::other(
            "not a folder (a link or a file took its place during the run)",
        )),
        Err(_) => std::fs::create_dir(p),
    }
}

/// After a process was killed during a commit: the earlier run's files in [`PREVIOUS_DIR`]
/// are put back if the commit had not reached `summary.json` (else the new run is whole and
/// they are removed).
fn restore_previous(dir: &Path) -> Result<(), OutputError> {
    let previous = dir.join(PREVIOUS_DIR);
    match std::fs::symlink_metadata(&previous) {
        Ok(m) if m.is_dir() => {}
        _ => return remove_any(&previous),
    }
    if std::fs::symlink_metadata(dir.join(LAST_FILE)).is_err() {
        let mut files = Vec::new();
        collect_files(&previous, Path::new(""), &mut files)?;
        for rel in files {
            if !RUN_FILES.iter().any(|n| Path::new(n) == rel) || check_name(dir, &rel).is_err() {
                continue;
            }
            if let Some(p) = rel.parent().filter(|p| !p.as_os_str().is_empty()) {
                let _ = create_dir_here(&dir.join(p));
            }
            let to = dir.join(&rel);
            std::fs::rename(previous.join(&rel), &to).map_err(|e| OutputError::io(&to, e))?;
        }
    }
    remove_any(&previous)
}

/// Removes a file or folder if it exists.
fn remove_any(p: &Path) -> Result<(), OutputError> {
    let r = match std::fs::symlink_metadata(p) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(p),
        Ok(_) => std::fs::remove_file(p),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(e),
    };
    r.map_err(|e| OutputError::io(p, e))
}

/// The files under `root/rel`, as paths relative to `root`.
fn collect_files(root: &Path, rel: &Path, out: &mut Vec<PathBuf>) -> Result<(), OutputError> {
    let dir = root.join(rel);
    let entries = std::fs::read_dir(&dir).map_err(|e| OutputError::io(&dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| OutputError::io(&dir, e))?;
        let name = rel.join(entry.file_name());
        let ty = entry.file_type().map_err(|e| OutputError::io(&dir, e))?;
        if ty.is_dir() {
            collect_files(root, &name, out)?;
        } else {
            out.push(name);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_fails_at_once_and_names_the_holder() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let first = OutputFolder::open(&dir).unwrap();
        let e = OutputFolder::open(&dir).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, OutputError::Busy { .. }), "{msg}");
        assert!(msg.contains(&dir.display().to_string()), "{msg}");
        assert!(
            msg.contains(&format!("pid {}", std::process::id())),
            "{msg}"
        );
        assert!(!msg.contains('\n'), "{msg}");
        drop(first);
        // Released with the first run, and a failed run leaves no folder it made.
        assert!(!dir.exists());
        let mut again = OutputFolder::open(&dir).unwrap();
        again.commit().unwrap();
        drop(again);
        assert!(dir.join(LOCK_FILE).exists());
    }

    /// An earlier run's files in `dir`.
    fn earlier_run(dir: &Path) {
        for (name, text) in [
            ("log.csv", "old log"),
            ("summary.json", "old summary"),
            ("plots/errors.png", "old plot"),
        ] {
            std::fs::create_dir_all(dir.join(name).parent().unwrap()).unwrap();
            std::fs::write(dir.join(name), text).unwrap();
        }
    }

    fn text(dir: &Path, name: &str) -> String {
        std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| format!("{name}: {e}"))
    }

    #[test]
    fn a_move_that_fails_part_way_puts_the_earlier_run_back() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        earlier_run(dir);
        for fail_at in 0..3 {
            let mut f = OutputFolder::open(dir).unwrap();
            std::fs::create_dir(f.staged("plots")).unwrap();
            std::fs::write(f.staged("plots/errors.png"), "new plot").unwrap();
            std::fs::write(f.staged("log.csv"), "new log").unwrap();
            std::fs::write(f.staged("summary.json"), "new summary").unwrap();
            let e = f
                .commit_with(&mut |k| {
                    if k == fail_at {
                        Err(std::io::Error::other("disk full"))
                    } else {
                        Ok(())
                    }
                })
                .unwrap_err();
            assert!(e.to_string().contains("disk full"), "{e}");
            drop(f);
            assert_eq!(text(dir, "log.csv"), "old log", "failed at {fail_at}");
            assert_eq!(text(dir, "summary.json"), "old summary");
            assert_eq!(text(dir, "plots/errors.png"), "old plot");
            assert!(!dir.join(PREVIOUS_DIR).exists());
            assert!(!dir.join(STAGING_DIR).exists());
        }
    }

    #[test]
    fn a_commit_cut_short_by_a_kill_is_undone_by_the_next_run() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        earlier_run(dir);
        // Killed after the earlier files went aside and one new file came in.
        let previous = dir.join(PREVIOUS_DIR);
        std::fs::create_dir_all(previous.join("plots")).unwrap();
        for name in ["log.csv", "summary.json", "plots/errors.png"] {
            std::fs::rename(dir.join(name), previous.join(name)).unwrap();
        }
        std::fs::write(dir.join("log.csv"), "new log").unwrap();
        drop(OutputFolder::open(dir).unwrap());
        assert_eq!(text(dir, "log.csv"), "old log");
        assert_eq!(text(dir, "summary.json"), "old summary");
        assert_eq!(text(dir, "plots/errors.png"), "old plot");
        assert!(!previous.exists());
        // Killed after the summary came in: the new run is whole, the old files go.
        std::fs::create_dir(&previous).unwrap();
        std::fs::write(previous.join("log.csv"), "older log").unwrap();
        drop(OutputFolder::open(dir).unwrap());
        assert_eq!(text(dir, "log.csv"), "old log");
        assert!(!previous.exists());
    }

    #[test]
    fn commit_replaces_the_earlier_run_and_a_failed_run_changes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        for (name, text) in [
            ("log.csv", "old log"),
            ("summary.json", "old summary"),
            ("video.mp4", "old video"),
            ("plots/errors.png", "old plot"),
            ("notes.txt", "the user's"),
        ] {
            std::fs::create_dir_all(dir.join(name).parent().unwrap()).unwrap();
            std::fs::write(dir.join(name), text).unwrap();
        }
        // A run that fails before its end.
        {
            let f = OutputFolder::open(dir).unwrap();
            std::fs::write(f.staged("log.csv"), "partial").unwrap();
        }
        assert_eq!(
            std::fs::read_to_string(dir.join("log.csv")).unwrap(),
            "old log"
        );
        assert!(dir.join("video.mp4").exists());
        assert!(!dir.join(STAGING_DIR).exists());
        // A run that ends: no video, no plots.
        let mut f = OutputFolder::open(dir).unwrap();
        std::fs::write(f.staged("log.csv"), "new log").unwrap();
        std::fs::write(f.staged("summary.json"), "new summary").unwrap();
        f.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join("log.csv")).unwrap(),
            "new log"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("summary.json")).unwrap(),
            "new summary"
        );
        assert!(!dir.join("video.mp4").exists());
        assert!(!dir.join("plots").exists());
        assert!(!dir.join(STAGING_DIR).exists());
        assert_eq!(
            std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
            "the user's"
        );
    }
}

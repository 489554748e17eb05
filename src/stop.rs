//! Stopping a run on request: the one flag that the CLI's SIGINT/SIGTERM handler (or a
//! library caller) sets, and that every long step of a run polls.
//!
//! A run ([`crate::run::run`]) takes its flag from [`crate::run::RunOptions::stop`] and makes
//! it the *current* token of its thread for as long as it lasts ([`enter`]). Code deep inside
//! a run's set-up (painting a floor, building a scene) or its waits (on a controller program)
//! needs no extra parameter to see it:
//!
//! - a long loop calls [`requested`] (or [`check`], which returns [`Stopped`]) every few
//!   milliseconds of work and ends early when it is set;
//! - a wait never blocks for longer than [`POLL`] at a time: it takes the token with
//!   [`current`] on the run's thread (before it hands the token to any helper thread; the
//!   current token is per thread) and, between bounded waits, returns as soon as
//!   [`StopToken::is_requested`] says so.
//!
//! An error that a stop caused carries [`Stopped`] in its source chain ([`is_stop`] finds
//! it), and the run then ends with outcome `interrupted` and writes its summary, whatever
//! stage it was in. A stop is asked for once and never cleared.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The longest a wait may block between two looks at the stop token, so that a run notices
/// a signal within half a second (the budget: one poll plus the time to end the run).
pub const POLL: Duration = Duration::from_millis(100);

/// The error of a step that ended early because a stop was requested.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("stopped on request (SIGINT or SIGTERM)")]
pub struct Stopped;

/// A shared stop flag: cheap to clone, set once, read from any thread.
#[derive(Debug, Clone, Default)]
pub struct StopToken(Arc<AtomicBool>);

impl StopToken {
    /// A token that no one has set yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// A token over an existing flag (e.g. the one a signal handler sets).
    pub fn from_flag(flag: Arc<AtomicBool>) -> Self {
        Self(flag)
    }

    /// The flag itself, for a signal handler to set.
    pub fn flag(&self) -> &Arc<AtomicBool> {
        &self.0
    }

    /// Asks every holder of the token to stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// Whether a stop has been asked for.
    pub fn is_requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Stopped)` once a stop has been asked for.
    pub fn check(&self) -> Result<(), Stopped> {
        if self.is_requested() {
            Err(Stopped)
        } else {
            Ok(())
        }
    }
}

thread_local! {
    static CURRENT: RefCell<Option<StopToken>> = const { RefCell::new(None) };
}

/// Makes `token` the current token of this thread until the returned guard is dropped (the
/// token before it is then current again).
#[must_use = "the token is current only while the guard lives"]
pub fn enter(token: StopToken) -> Scope {
    let previous = CURRENT.with(|c| c.replace(Some(token)));
    Scope { previous }
}

/// The guard of [`enter`].
#[derive(Debug)]
pub struct Scope {
    previous: Option<StopToken>,
}

impl Drop for Scope {
    fn drop(&mut self) {
        let previous = self.previous.take();
        CURRENT.with(|c| *c.borrow_mut() = previous);
    }
}

/// The current token of this thread (one that is never set when no run entered one).
pub fn current() -> StopToken {
    CURRENT.with(|c| c.borrow().clone()).unwrap_or_default()
}

/// Whether the current token of this thread asks for a stop.
pub fn requested() -> bool {
    CURRENT.with(|c| c.borrow().as_ref().is_some_and(StopToken::is_requested))
}

/// `Err(Stopped)` once the current token of this thread asks for a stop.
pub fn check() -> Result<(), Stopped> {
    if requested() {
        Err(Stopped)
    } else {
        Ok(())
    }
}

/// Whether [`Stopped`] is `e` or one of its causes: the error came from a step that a stop
/// ended early.
pub fn is_stop(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cause = Some(e);
    while let Some(c) = cause {
        if c.is::<Stopped>() {
            return true;
        }
        cause = c.source();
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("painting the floor")]
    struct Outer(#[source] Stopped);

    #[test]
    fn the_current_token_is_per_thread_and_scoped() {
        assert!(!requested());
        let t = StopToken::new();
        {
            let _g = enter(t.clone());
            assert!(check().is_ok());
            t.request();
            assert!(requested());
            assert_eq!(check(), Err(Stopped));
            // Another thread has its own (none).
            std::thread::spawn(|| assert!(!requested())).join().unwrap();
            // A nested scope hides it, and gives it back when it ends.
            {
                let _inner = enter(StopToken::new());
                assert!(!requested());
            }
            assert!(requested());
            assert!(current().is_requested());
        }
        assert!(!requested());
        assert!(!current().is_requested());
    }

    #[test]
    fn a_stop_is_found_in_the_source_chain() {
        assert!(is_stop(&Stopped));
        assert!(is_stop(&Outer(Stopped)));
        assert!(!is_stop(&std::io::Error::other("disk full")));
    }
}

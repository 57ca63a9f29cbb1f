//! Thread pools that survive a fork. A rayon pool's threads do not exist
//! in a process forked from the one that started them, and work handed to
//! such a pool waits forever (gymnasium's `AsyncVectorEnv` forks by
//! default on Linux). So the engine never uses rayon's global pool: every
//! parallel call runs inside a [`Pool`], which starts its threads again
//! when it finds itself in another process.
//!
//! Long calls (a search, a batch step, table building) can also be
//! interrupted: [`Pool::watched`] runs them on the pool while the calling
//! thread keeps asking its caller (the binding, which checks for Ctrl-C)
//! whether to stop, and their loops call [`check_interrupt`] between units
//! of work.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rayon::{ThreadPool, ThreadPoolBuilder};

use crate::error::{Error, Result};

/// A rayon pool of a fixed size, started lazily in each process.
#[derive(Debug)]
pub struct Pool {
    /// Threads to start; 0 for one per core.
    threads: usize,
    started: Mutex<Option<(u32, Arc<ThreadPool>)>>,
}

impl Pool {
    pub const fn new(threads: usize) -> Pool {
        Pool {
            threads,
            started: Mutex::new(None),
        }
    }

    /// This process's pool, started on first use here.
    pub fn get(&self) -> Result<Arc<ThreadPool>> {
        let pid = std::process::id();
        let mut started = self.started.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((owner, pool)) = &*started {
            if *owner == pid {
                return Ok(pool.clone());
            }
        }
        let pool = ThreadPoolBuilder::new()
            .num_threads(self.threads)
            .build()
            .map(Arc::new)
            .map_err(|e| Error::Config(format!("could not start {} threads: {e}", self.threads)))?;
        *started = Some((pid, pool.clone()));
        Ok(pool)
    }

    /// Runs `f` inside this process's pool.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> Result<R> {
        Ok(self.get()?.install(f))
    }

    /// Runs `f` on this process's pool while the calling thread asks
    /// `stop` every [`POLL`] whether to interrupt it. Once `stop` says yes,
    /// [`check_interrupt`] fails in every watched call until this one
    /// returns, so `f` ends at its next check with [`Error::Interrupted`]
    /// (or with its result, if it finished first).
    pub fn watched<R: Send>(
        &self,
        f: impl FnOnce() -> Result<R> + Send,
        mut stop: impl FnMut() -> bool,
    ) -> Result<R> {
        let pool = self.get()?;
        let caller = std::thread::current();
        let done = AtomicBool::new(false);
        let mut out = None;
        let mut asked = false;
        WATCHED.fetch_add(1, Ordering::SeqCst);
        pool.in_place_scope(|s| {
            s.spawn(|_| {
                out = Some(f());
                done.store(true, Ordering::Release);
                caller.unpark();
            });
            while !done.load(Ordering::Acquire) {
                std::thread::park_timeout(POLL);
                if !asked && !done.load(Ordering::Acquire) && stop() {
                    asked = true;
                    INTERRUPT.store(true, Ordering::SeqCst);
                }
            }
        });
        // The last watched call to end lifts the request.
        if WATCHED.fetch_sub(1, Ordering::SeqCst) == 1 {
            INTERRUPT.store(false, Ordering::SeqCst);
        }
        match out.expect("the watched job ran") {
            Ok(_) if asked => Err(Error::Interrupted),
            result => result,
        }
    }
}

/// How often a watched call's caller is asked whether to stop.
pub const POLL: Duration = Duration::from_millis(5);

/// Set while some watched call's caller has asked it to stop.
static INTERRUPT: AtomicBool = AtomicBool::new(false);
/// Watched calls running now.
static WATCHED: AtomicUsize = AtomicUsize::new(0);

/// Fails with [`Error::Interrupted`] once a watched call's caller has asked
/// it to stop: long loops call it between units of work (an iteration, an
/// env's step, a row of a table).
pub fn check_interrupt() -> Result<()> {
    if INTERRUPT.load(Ordering::Relaxed) {
        return Err(Error::Interrupted);
    }
    Ok(())
}

/// The pool of parallel work not run inside a caller's pool (map tables).
static DEFAULT: Pool = Pool::new(0);

/// Runs `f` on the pool of the calling thread when it is a pool thread
/// (a caller's pool, live in this process since this thread runs in it),
/// and on the engine's own pool otherwise.
pub fn install<R: Send>(f: impl FnOnce() -> R + Send) -> Result<R> {
    if rayon::current_thread_index().is_some() {
        return Ok(f());
    }
    DEFAULT.install(f)
}

/// [`Pool::watched`] on the engine's own pool.
pub fn watched<R: Send>(
    f: impl FnOnce() -> Result<R> + Send,
    stop: impl FnMut() -> bool,
) -> Result<R> {
    DEFAULT.watched(f, stop)
}

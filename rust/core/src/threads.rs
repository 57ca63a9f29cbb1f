//! Thread pools that survive a fork. A rayon pool's threads do not exist
//! in a process forked from the one that started them, and work handed to
//! such a pool waits forever (gymnasium's `AsyncVectorEnv` forks by
//! default on Linux). So the engine never uses rayon's global pool: every
//! parallel call runs inside a [`Pool`], which starts its threads again
//! when it finds itself in another process.

use std::sync::{Arc, Mutex};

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

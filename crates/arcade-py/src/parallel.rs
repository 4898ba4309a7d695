//! The rayon thread pool of the extension module, safe across `fork`.
//!
//! `fork` copies only the calling thread. A child of a process whose rayon pool
//! has started (a torch `DataLoader` worker, `multiprocessing` with the fork
//! start method) inherits a pool whose worker threads do not exist in it: the
//! first parallel call there waits forever. The tokenizers crate registers an
//! at-fork handler for this; here every parallel binding runs through
//! [`install`], which runs the work on a pool owned by the module and made by
//! the current process: a forked child notices that the pool belongs to its
//! parent (by the process id) and builds a fresh one. The parent's copy is
//! leaked in the child (its threads are gone, so it cannot be shut down).
//!
//! The pool has `RAYON_NUM_THREADS` threads (default: one per core), like
//! rayon's global pool. **Every binding that reaches rayon code must call it
//! through [`install`]**, or it runs on rayon's global pool and loses this
//! protection.

use std::sync::{Arc, Mutex};

use rayon::{ThreadPool, ThreadPoolBuilder};

/// The pool and the process that made it.
static POOL: Mutex<Option<(u32, Arc<ThreadPool>)>> = Mutex::new(None);

/// The pool of this process, made on first use (or first use after a fork).
fn pool() -> Option<Arc<ThreadPool>> {
    let pid = std::process::id();
    // A poisoned lock only means a panic elsewhere while it was held; the
    // state (an Option) is still consistent.
    let mut slot = POOL.lock().unwrap_or_else(|e| e.into_inner());
    match slot.as_ref() {
        Some((owner, pool)) if *owner == pid => return Some(Arc::clone(pool)),
        Some(_) => {
            // Inherited from the parent across fork: its threads are not ours.
            if let Some((_, stale)) = slot.take() {
                std::mem::forget(stale);
            }
        }
        None => {}
    }
    let pool = Arc::new(
        ThreadPoolBuilder::new()
            .thread_name(|i| format!("arcade-rayon-{i}"))
            .build()
            .ok()?,
    );
    *slot = Some((pid, Arc::clone(&pool)));
    Some(pool)
}

/// Runs `work` on this process's pool (rayon calls inside it use that pool).
///
/// If the OS refuses to start the pool's threads, `work` runs on rayon's
/// global pool instead.
pub fn install<R: Send>(work: impl FnOnce() -> R + Send) -> R {
    match pool() {
        Some(pool) => pool.install(work),
        None => work(),
    }
}

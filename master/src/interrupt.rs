//! Stopping a run on SIGINT (Ctrl-C) or SIGTERM between two communication points, so that
//! the rows recorded so far are kept as an incomplete result, like any other failed run.
//!
//! The handler only sets a flag (all a signal handler may safely do): the run stops at the
//! next row it would record and says so ([`acknowledge`]). A run can fail to get there: an
//! FMU running in this process that hangs inside one call never returns to the master. A
//! watchdog thread, started with the handler, covers that case: when the run has not
//! stopped [`GRACE`] after the signal, or at once on a second signal, it calls the
//! registered [`Rescue`] (which keeps the rows so far as an incomplete result, exactly as
//! the orderly path would, and removes the run's temporary file when there are none),
//! prints its one-line error and ends the process with 128 + the signal's number. So no
//! signal leaves a hidden temporary file behind; only SIGKILL, which nothing can handle,
//! does.
//!
//! Declared by hand rather than through a signal-handling crate: three C functions from the
//! C library std links anyway.

use std::ffi::c_int;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub const SIGINT: c_int = 2;
pub const SIGTERM: c_int = 15;

/// How long a run may take to stop after a signal before the watchdog stops it at once.
pub const GRACE: Duration = Duration::from_secs(2);

/// The signal received, or 0.
static RECEIVED: AtomicI32 = AtomicI32::new(0);
/// A second signal arrived before the run stopped.
static AGAIN: AtomicBool = AtomicBool::new(false);
/// The run has seen the signal and is stopping in order.
static ACKNOWLEDGED: AtomicBool = AtomicBool::new(false);
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// Saves what can be saved of a run that cannot be stopped in order; returns the error
/// message (without `error: `), given why the run stops.
pub trait Rescue: Send + Sync {
    fn rescue(&self, why: &str) -> String;
}

static RESCUE: Mutex<Option<Arc<dyn Rescue>>> = Mutex::new(None);

/// `SIG_ERR` as the integer `signal` returns.
const SIG_ERR: usize = usize::MAX;

extern "C" {
    // `sighandler_t signal(int, sighandler_t)`; glibc's keeps the handler installed.
    fn signal(signum: c_int, handler: usize) -> usize;
    fn write(fd: c_int, buf: *const u8, count: usize) -> isize;
    fn _exit(status: c_int) -> !;
}

extern "C" fn on_signal(signum: c_int) {
    if RECEIVED
        .compare_exchange(0, signum, Ordering::SeqCst, Ordering::SeqCst)
        .is_err()
    {
        AGAIN.store(true, Ordering::SeqCst);
    }
}

/// Installs the handler for SIGINT and SIGTERM and starts the watchdog; false if the C
/// library refused.
pub fn install() -> bool {
    if INSTALLED.swap(true, Ordering::SeqCst) {
        return true;
    }
    let handler = on_signal as extern "C" fn(c_int) as usize;
    // SAFETY: `on_signal` only touches atomics.
    let ok = [SIGINT, SIGTERM]
        .into_iter()
        .all(|s| unsafe { signal(s, handler) } != SIG_ERR);
    // Without the watchdog a signal still stops the run between two rows.
    let _ = std::thread::Builder::new()
        .name("signal-watchdog".into())
        .spawn(watchdog);
    ok
}

/// Whether [`install`] ran.
pub fn installed() -> bool {
    INSTALLED.load(Ordering::SeqCst)
}

/// The signal that interrupted the run, if one did.
pub fn received() -> Option<c_int> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Tells the watchdog the run has seen the signal and is stopping in order.
pub fn acknowledge() {
    if received().is_some() {
        ACKNOWLEDGED.store(true, Ordering::SeqCst);
    }
}

/// What the watchdog saves if it must end the process; `None` for nothing.
pub fn set_rescue(rescue: Option<Arc<dyn Rescue>>) {
    *RESCUE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner) = rescue;
}

/// Unregisters `rescue` if it is the registered one.
pub fn clear_rescue(rescue: &Arc<dyn Rescue>) {
    let mut slot = RESCUE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    if slot.as_ref().is_some_and(|r| Arc::ptr_eq(r, rescue)) {
        *slot = None;
    }
}

pub fn signal_name(signum: c_int) -> &'static str {
    match signum {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

fn watchdog() {
    const POLL: Duration = Duration::from_millis(20);
    let signum = loop {
        if let Some(s) = received() {
            break s;
        }
        std::thread::sleep(POLL);
    };
    let since = Instant::now();
    loop {
        if ACKNOWLEDGED.load(Ordering::SeqCst) {
            return;
        }
        let again = AGAIN.load(Ordering::SeqCst);
        if again || since.elapsed() >= GRACE {
            let name = signal_name(signum);
            let why = if again {
                format!("interrupted by {name} twice while the run could not stop (an FMU did not return from its call)")
            } else {
                format!(
                    "interrupted by {name}; an FMU did not return from its call within {} s, so cosim stopped at once",
                    GRACE.as_secs()
                )
            };
            let rescue = RESCUE
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .clone();
            let message = match rescue {
                Some(r) => r.rescue(&why),
                None => why,
            };
            let line = format!("error: {}\n", message.replace('\n', "; "));
            // Straight to the descriptor: the run's thread may hold stderr's lock, and
            // `exit` would run the C library's exit handlers under a hung FMU.
            // SAFETY: writing a buffer we own to descriptor 2, then ending the process.
            unsafe {
                write(2, line.as_ptr(), line.len());
                _exit(128 + signum);
            }
        }
        std::thread::sleep(POLL);
    }
}

//! Each FMU in a child process of its own, so that one that crashes or hangs takes down or
//! blocks only its process: the master sees the crash (the child's exit status) or the hang
//! (no answer within a per-call timeout), kills the child, and reports which slave, which
//! call and, through the algorithm, at what time.
//!
//! The child is the `cosim` binary itself, run as `cosim slave-host FMU_DIR NAME`
//! ([`host`]): it loads the FMU, instantiates it and answers requests. Its stderr is the
//! master's, so the FMU's log goes where it goes in-process. The protocol is small and private to one build of `cosim` (the binary talks
//! to itself): frames of a little-endian `u32` length and a payload, the payload a tag byte
//! and the call's arguments. A request is one [`Slave`] method; every `f64` crosses as its
//! bit pattern, so an isolated run is bit for bit the in-process run.
//!
//! The frames go through shared memory ([`shm`]), two rings the master maps and passes to
//! the child; the child's stdin and stdout stay, to wake a side that sleeps (one byte) and
//! to tell of the other's end: the master closes the child's stdin when it is done, and
//! the child's death closes its stdout, which ends the master's wait at once. A side that
//! waits first spins for a few microseconds, then looks between yields of its core (on
//! two cores, the master and two slaves take turns that way), and sleeps on its pipe only
//! when nothing came for longer: a wake-up through a pipe costs tens of microseconds on a
//! virtual machine, a turn a few.
//!
//! A round trip still costs process switches, far more than an FMI call, so the master
//! sends a communication step's calls on one slave together: the inputs it holds back
//! ([`Slave::hold_sets`]) and, in an adaptive run, the save or restore of its state, the
//! step, and the reads of the outputs that followed the
//! previous step, in one write. A request flagged as a continuation runs only if the one
//! before it in its batch succeeded, so the FMU sees the calls it would see in-process
//! and stops at the same failing one. The child answers each request as soon as it
//! returns, so that when the next one crashes or hangs the master knows which call it was.
//!
//! [`RemoteSlave`] is the master's side and implements [`Slave`]; the coupling algorithm
//! does not know the difference.
//!
//! By concern: `protocol` (frames, tags, encoding and decoding), `host` (the child's side),
//! `remote` (the master's side), `shm` (the shared rings) and `sys` (what is asked of POSIX
//! beyond std: descriptors, `poll`, the watch for the parent's end, exit statuses).
//!
//! [`Slave`]: crate::slave::Slave
//! [`Slave::hold_sets`]: crate::slave::Slave::hold_sets

use std::time::Duration;

mod host;
mod protocol;
mod remote;
mod shm;
mod sys;

pub use host::{answer, host, host_with, serve};
pub use protocol::{read_frame, write_frame, Reply, Request};
pub use remote::{IsolationError, RemoteSlave};
pub use sys::describe_exit;

/// The hidden `cosim` subcommand that runs [`host`].
pub const HOST_COMMAND: &str = "slave-host";

/// How long the master waits for one answer before it declares the FMU hung.
pub const DEFAULT_CALL_TIMEOUT: Duration = Duration::from_secs(10);

/// The environment variable that gives the child the descriptor of the shared memory
/// ([`shm`]) the master made for it.
const SHM_ENV: &str = "COSIM_SLAVE_SHM";

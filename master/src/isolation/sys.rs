//! What the isolation needs of POSIX beyond std: descriptors moved (`dup`), waits on a
//! pipe (`poll`), a watch for the parent's end, and exit statuses described with their
//! signal.

use std::ffi::{c_int, c_ulong};
use std::fs::File;
use std::io;
use std::os::fd::FromRawFd;
use std::os::unix::process::ExitStatusExt;
use std::process::ExitStatus;
use std::time::Duration;

extern "C" {
    // POSIX, from the C library std links anyway.
    fn dup(fd: c_int) -> c_int;
    fn dup2(from: c_int, to: c_int) -> c_int;
}

/// The protocol's output: the original stdout, moved to a new descriptor, with descriptor 1
/// pointed at stderr. An FMU that prints (many C FMUs do) then writes to the log instead of
/// into the middle of a reply.
pub(super) fn take_stdout() -> io::Result<File> {
    // SAFETY: descriptor calls on this process's own standard descriptors; nothing has been
    // written to stdout yet, so no buffered output is redirected by mistake.
    let fd = unsafe { dup(1) };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: as above.
    if unsafe { dup2(2, 1) } < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: `fd` was just created by dup and belongs to nothing else.
    Ok(unsafe { File::from_raw_fd(fd) })
}

/// Ends this process when its parent is gone. A master killed by SIGKILL cannot kill its
/// children; one that is blocked in a hung FMU would never see its stdin close, so it
/// looks for being orphaned instead.
pub(super) fn exit_with_parent() {
    let parent = std::os::unix::process::parent_id();
    let watch = move || loop {
        std::thread::sleep(Duration::from_millis(200));
        if std::os::unix::process::parent_id() != parent {
            std::process::exit(3);
        }
    };
    // Without the watchdog the host still works; only an orphan could outlive the master.
    let _ = std::thread::Builder::new()
        .name("parent-watch".into())
        .spawn(watch);
}

#[repr(C)]
struct PollFd {
    fd: c_int,
    events: i16,
    revents: i16,
}

const POLLIN: i16 = 1;
const POLLHUP: i16 = 0x10;

extern "C" {
    // POSIX, from the C library std links anyway.
    fn poll(fds: *mut PollFd, nfds: c_ulong, timeout: c_int) -> c_int;
}

/// Whether `fd` has input (or its end) within `timeout`; `false` also when a signal cut
/// the wait short.
pub(super) fn readable(fd: c_int, timeout: Duration) -> io::Result<bool> {
    let mut entry = PollFd {
        fd,
        events: POLLIN,
        revents: 0,
    };
    // Rounded up, so that a wait for less than a millisecond still waits.
    let ms = c_int::try_from(timeout.as_micros().div_ceil(1000)).unwrap_or(c_int::MAX);
    // SAFETY: one valid entry, for a descriptor this process owns.
    let n = unsafe { poll(&mut entry, 1, ms) };
    if n < 0 {
        let e = io::Error::last_os_error();
        return if e.kind() == io::ErrorKind::Interrupted {
            Ok(false)
        } else {
            Err(e)
        };
    }
    Ok(n > 0)
}

/// Whether the other end of the pipe `fd` reads from is closed.
pub(super) fn hung_up(fd: c_int) -> bool {
    let mut entry = PollFd {
        fd,
        events: POLLIN,
        revents: 0,
    };
    // SAFETY: one valid entry; a timeout of 0 only looks.
    let n = unsafe { poll(&mut entry, 1, 0) };
    n > 0 && entry.revents & POLLHUP != 0
}

/// Signal names for the message; the number is always given too.
fn signal_name(signal: i32) -> Option<&'static str> {
    Some(match signal {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        5 => "SIGTRAP",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        _ => return None,
    })
}

/// "exited with code 3", "was killed by signal 11 (SIGSEGV)".
pub fn describe_exit(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with code {code}"),
        (None, Some(signal)) => {
            let name = signal_name(signal).map_or(String::new(), |n| format!(" ({n})"));
            let core = if status.core_dumped() {
                ", core dumped"
            } else {
                ""
            };
            format!("was killed by signal {signal}{name}{core}")
        }
        (None, None) => format!("ended ({status})"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_statuses_are_described_with_the_signal() {
        // Wait statuses: signal number in the low bits, exit code in the second byte.
        assert_eq!(
            describe_exit(ExitStatus::from_raw(11)),
            "was killed by signal 11 (SIGSEGV)"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(0x80 | 6)),
            "was killed by signal 6 (SIGABRT), core dumped"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(3 << 8)),
            "exited with code 3"
        );
        assert_eq!(
            describe_exit(ExitStatus::from_raw(40)),
            "was killed by signal 40"
        );
    }
}

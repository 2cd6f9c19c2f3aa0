//! The bytes between the master and a slave host, through memory both processes map.
//!
//! The master creates an anonymous shared file (`memfd_create`), maps it and passes the
//! descriptor to the child, which maps it too. It holds two single-producer,
//! single-consumer rings of bytes, one each way, each with a count of bytes written (by
//! its producer) and read (by its consumer) that only grow; a ring's free space is its
//! capacity less their difference. The frames of the protocol stream through them as
//! they did through the pipes, so a frame larger than a ring simply takes several turns.
//!
//! Waking is left to the pipes, which stay: a side that finds nothing to read spins for
//! a few microseconds, then announces that it sleeps (its flag), looks once more, and
//! blocks reading its pipe. The other side, after it made something available, takes the
//! flag and, if it was set, writes one byte down the pipe. Both follow the announcement
//! or the publication with a full fence before they look at the other's word (Dekker),
//! so a wake-up is never missed; a byte that arrives after its sleeper woke by itself only
//! costs one more look. The pipes keep what made them the place to detect a crash: the
//! death of the child closes its end, so the master's wait ends at once, whether or not a
//! byte was due.
//!
//! The child is not trusted: it could scribble over the mapping. Every count read from
//! the other side is checked (a ring never holds more than its capacity), positions are
//! reduced modulo the capacity, and bytes are only ever copied out of the mapping, so
//! the worst a corrupt ring gives the master is a garbled frame, which the decoder
//! refuses.

use std::ffi::{c_char, c_int, c_uint, c_void};
use std::fs::File;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::ptr::NonNull;
use std::sync::atomic::{fence, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Bytes in each ring (a power of two): as much as a pipe holds. A step's batch takes a
/// few hundred bytes; a larger frame goes round in turns. The rings are written round and
/// round, so every page of them ends up resident: 128 KiB a slave.
const CAPACITY: usize = 1 << 16;
/// The control words, each on a cache line of its own.
const HEADER: usize = 4096;
const LENGTH: usize = HEADER + 2 * CAPACITY;
const MAGIC: u64 = u64::from_le_bytes(*b"cosimshm");

// Offsets of the control words in the header.
const MAGIC_AT: usize = 0;
const CAPACITY_AT: usize = 8;
const TO_CHILD_WRITTEN: usize = 64;
const TO_CHILD_READ: usize = 128;
const TO_MASTER_WRITTEN: usize = 192;
const TO_MASTER_READ: usize = 256;
const MASTER_SLEEPS: usize = 320;
const CHILD_SLEEPS: usize = 384;

const TO_CHILD_DATA: usize = HEADER;
const TO_MASTER_DATA: usize = HEADER + CAPACITY;

const MFD_CLOEXEC: c_uint = 1;
const PROT_READ: c_int = 1;
const PROT_WRITE: c_int = 2;
const MAP_SHARED: c_int = 1;
const F_SETFD: c_int = 2;

extern "C" {
    // Linux and POSIX, from the C library std links anyway.
    fn memfd_create(name: *const c_char, flags: c_uint) -> c_int;
    fn ftruncate(fd: c_int, length: i64) -> c_int;
    fn mmap(
        addr: *mut c_void,
        len: usize,
        prot: c_int,
        flags: c_int,
        fd: c_int,
        off: i64,
    ) -> *mut c_void;
    fn munmap(addr: *mut c_void, len: usize) -> c_int;
    fn fcntl(fd: c_int, cmd: c_int, ...) -> c_int;
    fn sched_yield() -> c_int;
}

/// The mapping, unmapped when the last end that uses it goes.
#[derive(Debug)]
struct Mapping {
    base: NonNull<u8>,
}

// SAFETY: the mapping is plain memory that lives as long as the value; what is shared
// through it is accessed through atomics, or copied in ranges that the rings' counts
// hand to one side at a time.
unsafe impl Send for Mapping {}
// SAFETY: as above.
unsafe impl Sync for Mapping {}

impl Mapping {
    fn map(fd: RawFd) -> io::Result<Mapping> {
        // SAFETY: a fresh shared mapping of a descriptor this process holds, of the length
        // the file was checked (or made) to have.
        let base = unsafe {
            mmap(
                std::ptr::null_mut(),
                LENGTH,
                PROT_READ | PROT_WRITE,
                MAP_SHARED,
                fd,
                0,
            )
        };
        if base as isize == -1 {
            return Err(io::Error::last_os_error());
        }
        NonNull::new(base.cast::<u8>())
            .map(|base| Mapping { base })
            .ok_or_else(|| io::Error::other("mmap returned NULL"))
    }

    fn u64(&self, at: usize) -> &AtomicU64 {
        debug_assert!(at.is_multiple_of(8) && at < HEADER);
        // SAFETY: inside the header, aligned (the mapping is page-aligned), and only ever
        // accessed atomically by both processes.
        unsafe { &*self.base.as_ptr().add(at).cast::<AtomicU64>() }
    }

    fn u32(&self, at: usize) -> &AtomicU32 {
        debug_assert!(at.is_multiple_of(8) && at < HEADER);
        // SAFETY: as in `u64`.
        unsafe { &*self.base.as_ptr().add(at).cast::<AtomicU32>() }
    }

    /// The data of the ring at `data`.
    fn data(&self, data: usize) -> *mut u8 {
        // SAFETY: `data` is one of the two rings' offsets, each CAPACITY bytes long.
        unsafe { self.base.as_ptr().add(data) }
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `map`, unmapped once; no reference into it outlives
        // the ends, which hold this value.
        unsafe {
            munmap(self.base.as_ptr().cast(), LENGTH);
        }
    }
}

/// One direction's words and data.
#[derive(Clone, Copy, Debug)]
struct Ring {
    written: usize,
    read: usize,
    data: usize,
}

const TO_CHILD: Ring = Ring {
    written: TO_CHILD_WRITTEN,
    read: TO_CHILD_READ,
    data: TO_CHILD_DATA,
};
const TO_MASTER: Ring = Ring {
    written: TO_MASTER_WRITTEN,
    read: TO_MASTER_READ,
    data: TO_MASTER_DATA,
};

fn corrupt() -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, "a corrupt shared ring")
}

/// The producing end of one ring.
#[derive(Debug)]
pub struct Sender {
    map: Arc<Mapping>,
    ring: Ring,
    /// Bytes written so far (this side's own count, never read back from the mapping).
    sent: u64,
}

impl Sender {
    /// Copies as much of `bytes` as there is room for and makes it available; returns
    /// how much, 0 when the ring is full.
    pub fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        let read = self.map.u64(self.ring.read).load(Ordering::Acquire);
        let held = self.sent.wrapping_sub(read);
        if held > CAPACITY as u64 {
            return Err(corrupt());
        }
        let n = bytes.len().min(CAPACITY - held as usize);
        if n == 0 {
            return Ok(0);
        }
        let at = (self.sent % CAPACITY as u64) as usize;
        let first = n.min(CAPACITY - at);
        let data = self.map.data(self.ring.data);
        // SAFETY: `[at, at + first)` and `[0, n - first)` lie in the ring and are free:
        // the consumer has read them (its count, checked above) and reads nothing beyond
        // `sent` until the count below says so.
        unsafe {
            std::ptr::copy_nonoverlapping(bytes.as_ptr(), data.add(at), first);
            std::ptr::copy_nonoverlapping(bytes.as_ptr().add(first), data, n - first);
        }
        self.sent += n as u64;
        self.map
            .u64(self.ring.written)
            .store(self.sent, Ordering::Release);
        Ok(n)
    }
}

/// The consuming end of one ring, with this side's announcement that it sleeps.
#[derive(Debug)]
pub struct Receiver {
    map: Arc<Mapping>,
    ring: Ring,
    sleeps: usize,
    /// Bytes read so far.
    taken: u64,
}

impl Receiver {
    fn available(&self) -> u64 {
        self.map
            .u64(self.ring.written)
            .load(Ordering::Acquire)
            .wrapping_sub(self.taken)
    }

    /// Whether bytes (or a corrupt count, which `read` reports) are waiting.
    pub fn pending(&self) -> bool {
        self.available() != 0
    }

    /// Copies what has arrived, at most `buffer.len()` bytes; 0 when nothing has.
    pub fn read(&mut self, buffer: &mut [u8]) -> io::Result<usize> {
        let available = self.available();
        if available > CAPACITY as u64 {
            return Err(corrupt());
        }
        let n = buffer.len().min(available as usize);
        if n == 0 {
            return Ok(0);
        }
        let at = (self.taken % CAPACITY as u64) as usize;
        let first = n.min(CAPACITY - at);
        let data = self.map.data(self.ring.data);
        // SAFETY: `[at, at + first)` and `[0, n - first)` lie in the ring and were
        // published by the producer's count (acquired above), which does not write them
        // again until the count below gives them back.
        unsafe {
            std::ptr::copy_nonoverlapping(data.add(at), buffer.as_mut_ptr(), first);
            std::ptr::copy_nonoverlapping(data, buffer.as_mut_ptr().add(first), n - first);
        }
        self.taken += n as u64;
        self.map
            .u64(self.ring.read)
            .store(self.taken, Ordering::Release);
        Ok(n)
    }

    /// Waits awake for bytes to arrive, at most `spin`: says whether they did.
    pub fn spin(&self, spin: Spin) -> bool {
        if self.pending() {
            return true;
        }
        let start = Instant::now();
        let (busy, until) = (start + spin.busy, start + spin.busy.max(spin.yielding));
        loop {
            for _ in 0..32 {
                if self.pending() {
                    return true;
                }
                std::hint::spin_loop();
            }
            let now = Instant::now();
            if now >= until {
                return self.pending();
            }
            if now >= busy {
                // SAFETY: no arguments; it only lets another task run on this core.
                unsafe { sched_yield() };
            }
        }
    }

    /// Announces that this side sleeps until the other writes a byte down its pipe.
    /// Returns false, withdrawn, when bytes arrived meanwhile: then it must not sleep.
    pub fn announce_sleep(&self) -> bool {
        let flag = self.map.u32(self.sleeps);
        flag.store(1, Ordering::Relaxed);
        fence(Ordering::SeqCst);
        if self.pending() {
            flag.store(0, Ordering::Relaxed);
            return false;
        }
        true
    }

    /// Withdraws the announcement, once awake.
    pub fn awake(&self) {
        self.map.u32(self.sleeps).store(0, Ordering::Relaxed);
    }
}

/// How long a side waits awake before it announces that it sleeps: `busy` spinning, then
/// up to `yielding` (counted from the start) yielding the core between looks, so that a
/// side that waits gives way to the one it waits for when they share a core.
#[derive(Clone, Copy, Debug)]
pub struct Spin {
    pub busy: Duration,
    pub yielding: Duration,
}

/// The other side's announcement that it sleeps.
#[derive(Clone, Debug)]
pub struct Peer {
    map: Arc<Mapping>,
    sleeps: usize,
}

impl Peer {
    /// Whether the other side sleeps, waiting for what this side published before the
    /// call; it is then for the caller to wake it, once (the announcement is taken).
    pub fn take_sleep(&self) -> bool {
        fence(Ordering::SeqCst);
        let flag = self.map.u32(self.sleeps);
        flag.load(Ordering::Relaxed) != 0 && flag.swap(0, Ordering::SeqCst) != 0
    }
}

/// One side's three handles.
#[derive(Debug)]
pub struct Ends {
    pub tx: Sender,
    pub rx: Receiver,
    pub peer: Peer,
}

fn ends(map: Mapping, master: bool) -> Ends {
    let map = Arc::new(map);
    let (out, inward, own, other) = if master {
        (TO_CHILD, TO_MASTER, MASTER_SLEEPS, CHILD_SLEEPS)
    } else {
        (TO_MASTER, TO_CHILD, CHILD_SLEEPS, MASTER_SLEEPS)
    };
    let sent = map.u64(out.written).load(Ordering::Acquire);
    let taken = map.u64(inward.read).load(Ordering::Acquire);
    Ends {
        tx: Sender {
            map: Arc::clone(&map),
            ring: out,
            sent,
        },
        rx: Receiver {
            map: Arc::clone(&map),
            ring: inward,
            sleeps: own,
            taken,
        },
        peer: Peer { map, sleeps: other },
    }
}

/// The master's side: a new shared file, mapped, and its descriptor for the child (closed
/// on exec unless [`inherit`] is called on it in the child).
pub fn create() -> io::Result<(OwnedFd, Ends)> {
    // SAFETY: a NUL-terminated name; the flags ask for a descriptor closed on exec.
    let fd = unsafe { memfd_create(c"cosim-slave".as_ptr(), MFD_CLOEXEC) };
    if fd < 0 {
        return Err(io::Error::last_os_error());
    }
    // SAFETY: a descriptor just made, owned by nothing else.
    let fd = unsafe { OwnedFd::from_raw_fd(fd) };
    // SAFETY: a descriptor this process owns; the length is a constant far below i64::MAX.
    if unsafe { ftruncate(fd.as_raw_fd(), LENGTH as i64) } < 0 {
        return Err(io::Error::last_os_error());
    }
    let map = Mapping::map(fd.as_raw_fd())?;
    map.u64(MAGIC_AT).store(MAGIC, Ordering::Relaxed);
    map.u64(CAPACITY_AT)
        .store(CAPACITY as u64, Ordering::Release);
    Ok((fd, ends(map, true)))
}

/// Between fork and exec, in the child: keeps `fd` open across the exec. Only calls
/// `fcntl`, which is async-signal-safe.
pub fn inherit(fd: RawFd) -> io::Result<()> {
    // SAFETY: clears the close-on-exec flag of a descriptor the child inherited.
    if unsafe { fcntl(fd, F_SETFD, 0 as c_int) } < 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(())
}

/// The child's side, over the descriptor the master passed; the descriptor is closed
/// here (the mapping stays).
pub fn open(fd: OwnedFd) -> io::Result<Ends> {
    let file = File::from(fd);
    let length = file.metadata()?.len();
    if length != LENGTH as u64 {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("a shared file of {length} bytes, not {LENGTH}"),
        ));
    }
    let map = Mapping::map(file.as_raw_fd())?;
    if map.u64(MAGIC_AT).load(Ordering::Relaxed) != MAGIC
        || map.u64(CAPACITY_AT).load(Ordering::Acquire) != CAPACITY as u64
    {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            "the shared file is not a cosim channel",
        ));
    }
    Ok(ends(map, false))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair() -> (Ends, Ends) {
        let (fd, master) = create().unwrap();
        let dup = fd.try_clone().unwrap();
        let child = open(dup).unwrap();
        (master, child)
    }

    #[test]
    fn bytes_cross_both_ways_in_order_across_the_wrap() {
        let (mut master, mut child) = pair();
        let chunk: Vec<u8> = (0..=250u8).cycle().take(CAPACITY / 3 + 17).collect();
        let mut got = vec![0u8; chunk.len()];
        // Ten turns of a third of a ring each go round it three times.
        for turn in 0..10 {
            assert_eq!(master.tx.write(&chunk).unwrap(), chunk.len(), "turn {turn}");
            let mut at = 0;
            while at < got.len() {
                // Small reads too, so that a read straddles the wrap.
                let end = (at + 4093).min(got.len());
                at += child.rx.read(&mut got[at..end]).unwrap();
            }
            assert_eq!(got, chunk);
            assert!(!child.rx.pending());
            assert_eq!(child.tx.write(&chunk[..5]).unwrap(), 5);
            let mut back = [0u8; 8];
            assert_eq!(master.rx.read(&mut back).unwrap(), 5);
            assert_eq!(back[..5], chunk[..5]);
        }
    }

    #[test]
    fn a_full_ring_takes_no_more_until_read() {
        let (mut master, mut child) = pair();
        let big = vec![7u8; CAPACITY + 100];
        assert_eq!(master.tx.write(&big).unwrap(), CAPACITY);
        assert_eq!(master.tx.write(&big).unwrap(), 0);
        let mut buffer = vec![0u8; 100];
        assert_eq!(child.rx.read(&mut buffer).unwrap(), 100);
        assert_eq!(master.tx.write(&big).unwrap(), 100);
    }

    #[test]
    fn a_corrupt_count_is_refused_not_followed() {
        let (mut master, child) = pair();
        // The child claims to have written more than a ring holds.
        child
            .tx
            .map
            .u64(TO_MASTER_WRITTEN)
            .store(CAPACITY as u64 + 1, Ordering::Release);
        let mut buffer = [0u8; 16];
        assert_eq!(
            master.rx.read(&mut buffer).unwrap_err().kind(),
            io::ErrorKind::InvalidData
        );
        // And to have read what the master never wrote.
        child.tx.map.u64(TO_CHILD_READ).store(5, Ordering::Release);
        assert!(master.tx.write(b"x").is_err());
    }

    #[test]
    fn a_sleep_is_announced_once_and_withdrawn_when_bytes_wait() {
        let (mut master, child) = pair();
        assert!(!master.peer.take_sleep());
        assert!(child.rx.announce_sleep());
        assert!(master.peer.take_sleep());
        // Taken: a second wake-up is not asked for.
        assert!(!master.peer.take_sleep());
        master.tx.write(b"x").unwrap();
        assert!(!child.rx.announce_sleep(), "bytes wait: no sleep");
        assert!(!master.peer.take_sleep());
        assert!(child.rx.spin(Spin {
            busy: Duration::from_micros(1),
            yielding: Duration::from_micros(2),
        }));
    }

    #[test]
    fn a_file_of_another_size_is_not_a_channel() {
        let file = tempfile::tempfile().unwrap();
        file.set_len(4096).unwrap();
        assert!(open(OwnedFd::from(file)).is_err());
    }
}

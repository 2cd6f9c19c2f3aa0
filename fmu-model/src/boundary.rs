//! The C boundary both export layers share: which pointers a host may pass (live instances
//! and FMU states this library handed out, arrays that are NULL only when empty, aligned and
//! of a representable size), the panic barrier, and the mapping of a call's outcome to a
//! status logged through the layer's logger. A layer supplies the C signatures, its state
//! table and what its instance does on a failure ([`Guarded`]); everything here is the same
//! for FMI 2.0 and FMI 3.0.
//!
//! The fast path of a call (a live instance, valid arrays, no failure) takes no lock and
//! touches no thread-local: in a dynamically loaded library every thread-local access is a
//! call into the dynamic loader, and the step loop of a host makes six FMI calls per step.

use std::any::TypeId;
use std::cell::{Cell, RefCell};
use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, Once};

use crate::{LOG_ERROR, LOG_FATAL, LOG_WARNING};

/// A status code. FMI 2.0 and FMI 3.0 number their statuses alike (`OK` 0 to `FATAL` 4), and
/// both pass them as a C `int`.
pub type Status = std::ffi::c_int;
pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

/// How a call failed: the status to return and the message to log.
#[derive(Debug)]
pub struct Failure {
    pub status: Status,
    pub message: String,
}

impl Failure {
    pub fn error(message: String) -> Failure {
        Failure {
            status: ERROR,
            message,
        }
    }
    pub fn discard(message: String) -> Failure {
        Failure {
            status: DISCARD,
            message,
        }
    }
}

impl From<crate::ModelError> for Failure {
    fn from(e: crate::ModelError) -> Failure {
        Failure::error(e.0)
    }
}

pub type CallResult<T = ()> = Result<T, Failure>;

#[inline]
pub fn ok(result: CallResult) -> CallResult<Status> {
    result.map(|()| OK)
}

/// The category a status is logged under.
pub fn category_of(status: Status) -> &'static str {
    match status {
        ERROR => LOG_ERROR,
        FATAL => LOG_FATAL,
        _ => LOG_WARNING,
    }
}

/// What the call driver needs of a layer's instance.
pub trait Guarded: 'static {
    /// Logs the call's name if the host switched `logCalls` on.
    fn trace_call(&self, function: &'static str);
    fn log(&self, status: Status, category: &str, message: &str);
    /// Takes the state the layer's state table prescribes after a call returned `status`
    /// (`ERROR` or `FATAL`); fatal is final.
    fn failed(&mut self, status: Status);
}

/// An instance as handed to the host: the type first, at the same offset for every `I`, so
/// that a live address can be checked to be an instance of the model the call is for.
#[repr(C)]
struct Live<I> {
    kind: TypeId,
    inner: I,
}

/// Addresses of live instances in an open-addressing hash table read without a lock: a call
/// hashes its instance's address and probes from there, so finding it costs the same for one
/// instance as for hundreds (one library serves every instance of an FMU in a process). A
/// freed slot becomes `TOMBSTONE`, never `EMPTY` again, so probes for other addresses still
/// pass it; inserts reuse it. Beyond `SLOTS` live instances the rest go to `OVERFLOW`,
/// behind a lock.
const SLOTS: usize = 1024;
const EMPTY: usize = 0;
/// No instance address is 1: a `Live<I>` is aligned to at least a `TypeId`'s alignment.
const TOMBSTONE: usize = 1;
static LIVE: [AtomicUsize; SLOTS] = [const { AtomicUsize::new(EMPTY) }; SLOTS];
/// Per slot, the thread running a call on that instance (0: none), for the panic hook.
static BUSY: [AtomicUsize; SLOTS] = [const { AtomicUsize::new(0) }; SLOTS];
static OVERFLOW: Mutex<Vec<usize>> = Mutex::new(Vec::new());
static OVERFLOW_LEN: AtomicUsize = AtomicUsize::new(0);
/// The slot of an instance kept in `OVERFLOW`.
const NO_SLOT: usize = usize::MAX;

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The slots an address probes, in order: from its hash (Fibonacci hashing of the address
/// without its alignment bits) around the table once.
#[inline]
fn probe(address: usize) -> impl Iterator<Item = usize> {
    const BITS: u32 = SLOTS.trailing_zeros();
    let hash = ((address as u64 >> 4).wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - BITS)) as usize;
    (0..SLOTS).map(move |i| (hash + i) % SLOTS)
}

/// The slot of the live instance at `address`, `NO_SLOT` if it is one in `OVERFLOW`.
#[inline]
fn find(address: usize) -> Option<usize> {
    if address == EMPTY || address == TOMBSTONE {
        return None;
    }
    for i in probe(address) {
        match LIVE[i].load(Ordering::Acquire) {
            a if a == address => return Some(i),
            EMPTY => break,
            _ => {}
        }
    }
    if OVERFLOW_LEN.load(Ordering::Acquire) == 0 {
        return None;
    }
    find_in_overflow(address)
}

#[cold]
fn find_in_overflow(address: usize) -> Option<usize> {
    lock(&OVERFLOW).contains(&address).then_some(NO_SLOT)
}

fn insert(address: usize) {
    for i in probe(address) {
        let slot = &LIVE[i];
        let mut seen = slot.load(Ordering::Acquire);
        while seen == EMPTY || seen == TOMBSTONE {
            match slot.compare_exchange(seen, address, Ordering::AcqRel, Ordering::Acquire) {
                Ok(_) => return,
                Err(now) => seen = now,
            }
        }
    }
    lock(&OVERFLOW).push(address);
    OVERFLOW_LEN.fetch_add(1, Ordering::AcqRel);
}

fn remove(address: usize) -> bool {
    match find(address) {
        Some(NO_SLOT) => {
            let mut list = lock(&OVERFLOW);
            let Some(i) = list.iter().position(|&a| a == address) else {
                return false;
            };
            list.swap_remove(i);
            if list.is_empty() {
                // Give the buffer back: a host that unloads the library after freeing every
                // instance must not see it as leaked.
                *list = Vec::new();
            }
            OVERFLOW_LEN.fetch_sub(1, Ordering::AcqRel);
            true
        }
        Some(i) => LIVE[i]
            .compare_exchange(address, TOMBSTONE, Ordering::AcqRel, Ordering::Relaxed)
            .is_ok(),
        None => false,
    }
}

/// The live instance of type `I` at `c`, with its slot.
#[inline]
fn live<I: 'static>(c: *mut c_void) -> Option<(*mut Live<I>, usize)> {
    if c.is_null() {
        return None;
    }
    let slot = find(c as usize)?;
    let ptr = c.cast::<Live<I>>();
    // SAFETY: a live address is a `Live<J>` box we created, for some J; `kind` is at offset 0
    // of every `Live<J>` (repr(C)), so it can be read before knowing J.
    let kind = unsafe { std::ptr::addr_of!((*ptr).kind).read() };
    (kind == TypeId::of::<I>()).then_some((ptr, slot))
}

/// Hands an instance to the host: its address becomes a valid component.
pub fn create<I: 'static>(inner: I) -> *mut c_void {
    let ptr = Box::into_raw(Box::new(Live {
        kind: TypeId::of::<I>(),
        inner,
    }));
    insert(ptr as usize);
    ptr.cast()
}

/// Frees the instance at `c` if it is a live one of type `I`; anything else is ignored, as
/// the standard's free functions return nothing to report it with.
///
/// # Safety
/// `c` must not be in use by a call on another thread (FMI forbids it).
pub unsafe fn destroy<I: 'static>(c: *mut c_void) {
    if live::<I>(c).is_none() || !remove(c as usize) {
        return;
    }
    let _ = guarded(|| {
        drop(Box::from_raw(c.cast::<Live<I>>()));
    });
}

#[cfg(unix)]
#[inline]
fn thread_id() -> usize {
    extern "C" {
        fn pthread_self() -> usize;
    }
    // SAFETY: pthread_self has no preconditions and cannot fail.
    unsafe { pthread_self() }
}

/// Marks the slot's instance as running a call on this thread, returning the previous mark.
#[inline]
fn mark(slot: usize) -> usize {
    #[cfg(unix)]
    if let Some(busy) = BUSY.get(slot) {
        // A load and a store, not a swap: only one thread calls into an instance at a time
        // (FMI forbids concurrent calls on one), and a locked instruction on every call is
        // a cost the step loop pays six times per step.
        let previous = busy.load(Ordering::Relaxed);
        busy.store(thread_id(), Ordering::Relaxed);
        return previous;
    }
    usize::from(PER_THREAD.with(|t| t.in_fmi_call.replace(true)))
}

#[inline]
fn unmark(slot: usize, previous: usize) {
    #[cfg(unix)]
    if let Some(busy) = BUSY.get(slot) {
        busy.store(previous, Ordering::Relaxed);
        return;
    }
    PER_THREAD.with(|t| t.in_fmi_call.set(previous != 0));
}

/// Whether this thread is inside one of our FMI calls: the panic hook asks, only when a panic
/// happens.
fn in_fmi_call() -> bool {
    if PER_THREAD.with(|t| t.in_fmi_call.get()) {
        return true;
    }
    #[cfg(unix)]
    {
        let me = thread_id();
        BUSY.iter().any(|b| b.load(Ordering::Relaxed) == me)
    }
    #[cfg(not(unix))]
    false
}

/// What a thread keeps about FMI calls outside the fast path: instantiation and free, calls
/// on instances beyond the lock-free slots, and where a panic happened.
struct PerThread {
    in_fmi_call: Cell<bool>,
    panic_location: RefCell<Option<String>>,
}

thread_local! {
    static PER_THREAD: PerThread = const {
        PerThread {
            in_fmi_call: Cell::new(false),
            panic_location: RefCell::new(None),
        }
    };
}

static PANIC_HOOK: Once = Once::new();

/// A panic inside an FMI call is reported once, through the host's logger as part of the
/// fatal message; the default hook would also print it to the host's stderr. Panics outside
/// FMI calls (for example in a test binary that links a model) go to the previous hook.
pub fn install_panic_hook() {
    PANIC_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if in_fmi_call() {
                let location = info
                    .location()
                    .map(|l| format!("{}:{}", l.file(), l.line()));
                PER_THREAD.with(|t| *t.panic_location.borrow_mut() = location);
            } else {
                previous(info);
            }
        }));
    });
}

/// Runs `f` marked as inside an FMI call, behind the panic barrier.
pub fn guarded<T>(f: impl FnOnce() -> T) -> std::thread::Result<T> {
    let outer = PER_THREAD.with(|t| t.in_fmi_call.replace(true));
    let result = catch_unwind(AssertUnwindSafe(f));
    PER_THREAD.with(|t| t.in_fmi_call.set(outer));
    result
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic with a non-text payload".to_string()
    }
}

/// Runs one FMI call on a live instance behind a panic barrier: a failure is logged and moves
/// the instance as its layer says ([`Guarded::failed`]), a panic makes it fatal.
#[inline]
pub fn call<I: Guarded>(
    c: *mut c_void,
    function: &'static str,
    body: impl FnOnce(&mut I) -> CallResult<Status>,
) -> Status {
    // Without a valid instance there is no logger to report through: the status is all a
    // host can get.
    let Some((ptr, slot)) = live::<I>(c) else {
        return ERROR;
    };
    let outer = mark(slot);
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: a live `Live<I>` box we created; FMI forbids concurrent calls on one
        // instance, so this is the only reference.
        let inst = unsafe { &mut (*ptr).inner };
        inst.trace_call(function);
        body(inst)
    }));
    unmark(slot, outer);
    match outcome {
        Ok(Ok(status)) => status,
        // SAFETY: as above; the borrow inside the closure has ended.
        Ok(Err(failure)) => refused(unsafe { &mut (*ptr).inner }, failure),
        // SAFETY: as above.
        Err(payload) => panicked(unsafe { &mut (*ptr).inner }, function, payload),
    }
}

/// A call that failed: logged, and the instance moved as its layer says.
#[cold]
#[inline(never)]
fn refused<I: Guarded>(inst: &mut I, failure: Failure) -> Status {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        inst.log(
            failure.status,
            category_of(failure.status),
            &failure.message,
        );
    }));
    if failure.status == ERROR || failure.status == FATAL {
        inst.failed(failure.status);
    }
    failure.status
}

/// A call that panicked: the instance is fatal, and the host is told where.
#[cold]
#[inline(never)]
fn panicked<I: Guarded>(
    inst: &mut I,
    function: &'static str,
    payload: Box<dyn std::any::Any + Send>,
) -> Status {
    inst.failed(FATAL);
    let location = PER_THREAD
        .with(|t| t.panic_location.borrow_mut().take())
        .map(|l| format!(" (at {l})"))
        .unwrap_or_default();
    let message = format!(
        "{function}: internal error, the instance is unusable: {}{location}",
        panic_text(payload.as_ref())
    );
    let _ = catch_unwind(AssertUnwindSafe(|| {
        inst.log(FATAL, LOG_FATAL, &message);
    }));
    FATAL
}

/// Addresses of the live FMU states this library handed out, with their type: a host that
/// passes a freed, foreign or garbage FMU state gets an error instead of a dereference of it.
/// Bookkeeping of allocations, not model state; not on a step's path, so a lock is fine.
static FMU_STATES: Mutex<Vec<(usize, TypeId)>> = Mutex::new(Vec::new());

/// `state` as a live FMU state of type `T`; `what` is the layer's name for the type
/// (`FMUstate`, `FMUState`) and `model` the model identifier, for the message.
pub fn state_ptr<T: 'static>(
    function: &str,
    what: &str,
    model: &str,
    state: *mut c_void,
) -> CallResult<*mut T> {
    let ty = TypeId::of::<T>();
    if !state.is_null()
        && lock(&FMU_STATES)
            .iter()
            .any(|&(a, t)| a == state as usize && t == ty)
    {
        Ok(state.cast::<T>())
    } else {
        Err(Failure::error(format!(
            "{function}: {what} {state:p} is not a live FMU state of {model}"
        )))
    }
}

/// Stores an FMU state where the host asked: into the one `*slot` names if it is one of
/// ours, or into a new allocation if `*slot` is NULL.
///
/// # Safety
/// `slot` must be non-NULL and point to a writable pointer (checked by the caller).
pub unsafe fn store_state<T: 'static>(
    function: &str,
    what: &str,
    model: &str,
    slot: *mut *mut c_void,
    value: T,
) -> CallResult {
    let existing = *slot;
    if existing.is_null() {
        let ptr = Box::into_raw(Box::new(value));
        lock(&FMU_STATES).push((ptr as usize, TypeId::of::<T>()));
        *slot = ptr.cast();
    } else {
        *state_ptr::<T>(function, what, model, existing)? = value;
    }
    Ok(())
}

/// Frees the FMU state `*slot` names, if any, and sets `*slot` to NULL.
///
/// # Safety
/// `slot` must be non-NULL and point to a writable pointer (checked by the caller).
pub unsafe fn free_state<T: 'static>(
    function: &str,
    what: &str,
    model: &str,
    slot: *mut *mut c_void,
) -> CallResult {
    let existing = *slot;
    if existing.is_null() {
        return Ok(());
    }
    let ptr = state_ptr::<T>(function, what, model, existing)?;
    {
        let mut list = lock(&FMU_STATES);
        if let Some(i) = list.iter().position(|&(a, _)| a == ptr as usize) {
            list.swap_remove(i);
        }
        if list.is_empty() {
            *list = Vec::new();
        }
    }
    drop(Box::from_raw(ptr));
    *slot = std::ptr::null_mut();
    Ok(())
}

/// A C array as a slice: NULL only with length 0, aligned, of a representable size.
///
/// # Safety
/// If non-NULL, `ptr` must point to `n` readable elements (the host's promise).
#[inline]
pub unsafe fn input_slice<'a, T>(
    function: &str,
    what: &str,
    ptr: *const T,
    n: usize,
) -> CallResult<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    check_array(function, what, ptr, n)?;
    Ok(std::slice::from_raw_parts(ptr, n))
}

/// # Safety
/// If non-NULL, `ptr` must point to `n` writable elements (the host's promise).
#[inline]
pub unsafe fn output_slice<'a, T>(
    function: &str,
    what: &str,
    ptr: *mut T,
    n: usize,
) -> CallResult<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    check_array(function, what, ptr, n)?;
    Ok(std::slice::from_raw_parts_mut(ptr, n))
}

/// One out-argument, which may not be NULL.
///
/// # Safety
/// If non-NULL, `ptr` must point to a writable `T` (the host's promise).
#[inline]
pub unsafe fn out_arg<'a, T>(function: &str, what: &str, ptr: *mut T) -> CallResult<&'a mut T> {
    check_array(function, what, ptr, 1)?;
    Ok(&mut *ptr)
}

#[inline]
pub fn check_array<T>(function: &str, what: &str, ptr: *const T, n: usize) -> CallResult {
    if !ptr.is_null()
        && ptr.is_aligned()
        && n.checked_mul(std::mem::size_of::<T>())
            .is_some_and(|bytes| bytes <= isize::MAX as usize)
    {
        Ok(())
    } else {
        Err(bad_array(function, what, ptr, n))
    }
}

/// What is wrong with an array [`check_array`] refused.
#[cold]
#[inline(never)]
fn bad_array<T>(function: &str, what: &str, ptr: *const T, n: usize) -> Failure {
    if ptr.is_null() {
        Failure::error(format!("{function}: {what} is NULL but its length is {n}"))
    } else if !ptr.is_aligned() {
        Failure::error(format!(
            "{function}: {what} at {ptr:p} is not aligned for its element type"
        ))
    } else {
        Failure::error(format!(
            "{function}: length {n} of {what} is larger than any array can be"
        ))
    }
}

/// # Safety
/// A non-NULL `s` must be a NUL-terminated string (the host's promise).
pub unsafe fn c_text(s: *const c_char) -> Option<String> {
    (!s.is_null()).then(|| CStr::from_ptr(s).to_string_lossy().into_owned())
}

/// The strings of a C array of strings, none of which may be NULL.
///
/// # Safety
/// As [`input_slice`], and each non-NULL element a NUL-terminated string.
pub unsafe fn c_texts(
    function: &str,
    what: &str,
    ptr: *const *const c_char,
    n: usize,
) -> CallResult<Vec<String>> {
    let names = input_slice(function, &format!("{what}[]"), ptr, n)?;
    let mut list = Vec::with_capacity(n);
    for (i, &p) in names.iter().enumerate() {
        list.push(
            c_text(p).ok_or_else(|| Failure::error(format!("{function}: {what}[{i}] is NULL")))?,
        );
    }
    Ok(list)
}

/// Replaces interior NULs so that a string from anywhere can be handed to C.
pub fn to_c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}

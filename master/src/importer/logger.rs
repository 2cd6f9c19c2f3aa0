//! Where an FMU's log messages go: one [`LogSink`] per instance, reached through the
//! `componentEnvironment` pointer the FMU passes back to the C logger in `logger.c`.
//!
//! That pointer is never trusted: an FMU may pass back anything (an INTO-CPS Overture FMU
//! passes `(void*)1`). The pointer is only compared with the sinks this process made and
//! still has ([`live_sink`]); one that matches none is never dereferenced, and the message
//! goes to the one live sink of that instance name, or to stderr.

use std::collections::VecDeque;
use std::ffi::{c_char, c_int, c_void, CStr};
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, Weak};

use fmi2::abi::{self, Fmi2Status, FMI2_WARNING};

use crate::slave::FmiVersion;

extern "C" {
    /// The variadic `fmi2CallbackLogger` defined in `logger.c`.
    pub(crate) fn cosim_fmi2_logger(
        component_environment: *mut c_void,
        instance_name: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
}

/// Warnings and worse, counting codes outside the standard as worse.
fn deserves_attention(status: Fmi2Status) -> bool {
    !(0..FMI2_WARNING).contains(&status)
}

/// What a sink prints the moment it arrives when not verbose: warnings, which accompany a
/// call that goes on. Messages about a failing call are not printed then: the error of that
/// call quotes them, so the user reads the reason once, in the one-line error.
fn printed_at_once(status: Fmi2Status) -> bool {
    status == FMI2_WARNING
}

/// A sink keeps at most this many messages, dropping the oldest: a chatty FMU with logging
/// on must not grow the master's memory without bound, and the latest messages are the ones
/// that explain a failure.
pub const MAX_KEPT_MESSAGES: usize = 10_000;

/// One message an FMU (or the master, about an FMU) logged.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogMessage {
    pub instance: String,
    /// Whose names the status goes by.
    pub version: FmiVersion,
    pub status: Fmi2Status,
    pub category: String,
    pub message: String,
}

impl LogMessage {
    /// The line printed to stderr: `[instance] status category: message`.
    pub fn line(&self) -> String {
        format!(
            "[{}] {} {}: {}",
            self.instance,
            self.version.status(self.status),
            self.category,
            self.message
        )
    }
}

/// The standard name of a status, or `status N` for a code outside the standard.
pub fn status_label(status: Fmi2Status) -> String {
    abi::status_name(status)
        .map(str::to_owned)
        .unwrap_or_else(|| format!("status {status}"))
}

/// The messages of one instance, shared between the instance and the FMU's callbacks.
///
/// Every message is kept (up to [`MAX_KEPT_MESSAGES`]); warnings are also printed to stderr
/// as they arrive (errors reach the user quoted in the failing call's error), and everything
/// is printed when `verbose` is set.
#[derive(Debug)]
pub struct LogSink {
    instance: String,
    verbose: bool,
    messages: Mutex<Kept>,
    /// `Kept::total` again, readable without the lock: every FMU call asks for it (to quote
    /// what the call logs if it fails), and almost none logs anything.
    pushed: AtomicUsize,
}

#[derive(Debug, Default)]
struct Kept {
    messages: VecDeque<LogMessage>,
    /// How many messages were ever pushed, so callers can ask for "what came since".
    total: usize,
}

/// Every sink made and not yet dropped, by address: what a `componentEnvironment` coming
/// back from an FMU is compared with. A dropped sink's entry only fails to upgrade (and is
/// pruned at the next registration), so a stale address can never reach freed memory.
static LIVE_SINKS: Mutex<Vec<Weak<LogSink>>> = Mutex::new(Vec::new());

fn live_sinks() -> MutexGuard<'static, Vec<Weak<LogSink>>> {
    // The list is only pushed to and pruned: a panic elsewhere cannot leave it inconsistent.
    LIVE_SINKS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The live sink an FMU's callback means: the one at `environment`, else, when the FMU
/// passed something else, the only live sink named `instance`; `None` when there is no such
/// sink or more than one (a sweep's workers share instance names).
fn live_sink(environment: *const c_void, instance: Option<&str>) -> Option<Arc<LogSink>> {
    let sinks = live_sinks();
    let live = || sinks.iter().filter_map(Weak::upgrade);
    if let Some(sink) = live().find(|sink| std::ptr::eq(Arc::as_ptr(sink).cast(), environment)) {
        return Some(sink);
    }
    let instance = instance?;
    let mut named = live().filter(|sink| sink.instance == instance);
    match (named.next(), named.next()) {
        (Some(sink), None) => Some(sink),
        _ => None,
    }
}

impl LogSink {
    /// A sink, registered so that the loggers recognise its address when an FMU passes it
    /// back; pass `Arc::as_ptr` of it as the instance's environment.
    pub fn new(instance: &str, verbose: bool) -> Arc<Self> {
        let sink = Arc::new(LogSink {
            instance: instance.to_owned(),
            verbose,
            messages: Mutex::new(Kept::default()),
            pushed: AtomicUsize::new(0),
        });
        let mut sinks = live_sinks();
        sinks.retain(|sink| sink.strong_count() > 0);
        sinks.push(Arc::downgrade(&sink));
        sink
    }

    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Records a message, and prints it if it is a warning or worse or the sink is verbose.
    pub fn push(&self, message: LogMessage) {
        if self.verbose || printed_at_once(message.status) {
            // Losing a line on a closed stderr is better than failing inside a callback.
            let _ = writeln!(std::io::stderr(), "{}", message.line());
        }
        let mut kept = self.lock();
        if kept.messages.len() == MAX_KEPT_MESSAGES {
            kept.messages.pop_front();
        }
        kept.messages.push_back(message);
        kept.total += 1;
        self.pushed.store(kept.total, Ordering::Release);
    }

    /// A copy of the kept messages, oldest first.
    pub fn messages(&self) -> Vec<LogMessage> {
        self.lock().messages.iter().cloned().collect()
    }

    /// Removes and returns the kept messages.
    pub fn take_messages(&self) -> Vec<LogMessage> {
        let mut kept = self.lock();
        kept.messages.drain(..).collect()
    }

    /// How many messages were pushed so far (including dropped and taken ones).
    pub fn count(&self) -> usize {
        self.pushed.load(Ordering::Acquire)
    }

    /// The kept messages pushed after the first `count` ones.
    pub fn messages_since(&self, count: usize) -> Vec<LogMessage> {
        let kept = self.lock();
        let new = kept.total.saturating_sub(count).min(kept.messages.len());
        kept.messages
            .iter()
            .skip(kept.messages.len() - new)
            .cloned()
            .collect()
    }

    fn lock(&self) -> MutexGuard<'_, Kept> {
        // A panic while holding the lock cannot leave the queue inconsistent: keep logging.
        self.messages
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// Lossy, NULL-tolerant conversion of a C string from the FMU.
///
/// # Safety
/// `text` is NULL or points to a NUL-terminated string.
unsafe fn text_or(text: *const c_char, fallback: &str) -> String {
    if text.is_null() {
        fallback.to_owned()
    } else {
        CStr::from_ptr(text).to_string_lossy().into_owned()
    }
}

/// Hands a message from an FMU to its sink, found by [`live_sink`]; with no sink to collect
/// into, prints what deserves attention and drops the rest.
pub(crate) fn deliver(
    environment: *const c_void,
    version: FmiVersion,
    instance: Option<String>,
    status: Fmi2Status,
    category: String,
    message: String,
) {
    let sink = live_sink(environment, instance.as_deref());
    let instance = instance
        .or_else(|| sink.as_ref().map(|sink| sink.instance.clone()))
        .unwrap_or_else(|| "?".to_owned());
    let entry = LogMessage {
        instance,
        version,
        status,
        category,
        message,
    };
    match sink {
        Some(sink) => sink.push(entry),
        None if deserves_attention(status) => {
            let _ = writeln!(std::io::stderr(), "{}", entry.line());
        }
        None => {}
    }
}

/// Called by `logger.c` with the formatted message.
///
/// # Safety
/// The strings are NULL or NUL-terminated; `component_environment` may be anything (it is
/// only compared, see the module's comment).
#[no_mangle]
pub unsafe extern "C" fn cosim_fmi2_deliver_log(
    component_environment: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    // A panic must not unwind into the FMU's C frames.
    let _ = std::panic::catch_unwind(|| {
        let instance = (!instance_name.is_null()).then(|| text_or(instance_name, ""));
        deliver(
            component_environment,
            FmiVersion::Fmi2,
            instance,
            status,
            text_or(category, ""),
            text_or(message, ""),
        );
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmi2::abi::{FMI2_ERROR, FMI2_OK};

    extern "C" {
        /// The size of the C logger's stack buffer; longer messages take the heap path.
        fn cosim_fmi2_logger_stack_buffer_size() -> usize;
    }

    fn log_through_c(sink: &LogSink, category: &CStr, format: &CStr, name: &CStr, value: c_int) {
        // SAFETY: the sink outlives the call; the format consumes exactly a string and an int.
        unsafe {
            cosim_fmi2_logger(
                sink as *const LogSink as *mut c_void,
                c"arm".as_ptr(),
                FMI2_ERROR,
                category.as_ptr(),
                format.as_ptr(),
                name.as_ptr(),
                value,
            );
        }
    }

    #[test]
    fn c_logger_formats_printf_arguments() {
        let sink = LogSink::new("arm", false);
        log_through_c(&sink, c"logStatusError", c"%s=%d", c"q1", 42);
        assert_eq!(
            sink.messages(),
            vec![LogMessage {
                instance: "arm".into(),
                version: FmiVersion::Fmi2,
                status: FMI2_ERROR,
                category: "logStatusError".into(),
                message: "q1=42".into(),
            }]
        );
    }

    #[test]
    fn c_logger_passes_messages_longer_than_its_buffer_whole() {
        // SAFETY: a plain function without arguments.
        let buffer = unsafe { cosim_fmi2_logger_stack_buffer_size() };
        let long = "x".repeat(3 * buffer);
        let long_c = std::ffi::CString::new(long.clone()).unwrap();
        let sink = LogSink::new("arm", false);
        log_through_c(&sink, c"cat", c"%s|%d", &long_c, 7);
        let messages = sink.messages();
        assert_eq!(messages.len(), 1);
        assert_eq!(messages[0].message, format!("{long}|7"));
    }

    #[test]
    fn c_logger_tolerates_null_strings_and_a_null_environment() {
        let sink = LogSink::new("fallback-name", false);
        // SAFETY: NULL strings are what is being tested; no variadic argument is read.
        unsafe {
            cosim_fmi2_logger(
                Arc::as_ptr(&sink) as *mut c_void,
                std::ptr::null(),
                FMI2_OK,
                std::ptr::null(),
                std::ptr::null(),
            );
            cosim_fmi2_logger(
                std::ptr::null_mut(),
                std::ptr::null(),
                FMI2_OK,
                std::ptr::null(),
                c"no sink: %d".as_ptr(),
                1 as c_int,
            );
        }
        assert_eq!(
            sink.messages(),
            vec![LogMessage {
                instance: "fallback-name".into(),
                version: FmiVersion::Fmi2,
                status: FMI2_OK,
                category: String::new(),
                message: String::new(),
            }]
        );
    }

    #[test]
    fn a_garbage_environment_is_never_dereferenced_and_the_name_finds_the_sink() {
        // Overture's FMUs pass (void*)1; any address that is not a live sink must be safe,
        // including one of a sink that was dropped.
        let sink = LogSink::new("careless-fmu", false);
        let dropped = Arc::as_ptr(&LogSink::new("gone", false));
        for environment in [std::ptr::without_provenance_mut(1), dropped as *mut c_void] {
            // SAFETY: valid strings; the environment is what is being tested.
            unsafe {
                cosim_fmi2_logger(
                    environment,
                    c"careless-fmu".as_ptr(),
                    FMI2_WARNING,
                    c"logAll".as_ptr(),
                    c"value %d".as_ptr(),
                    3 as c_int,
                );
            }
        }
        let messages = sink.messages();
        assert_eq!(messages.len(), 2, "{messages:?}");
        assert!(messages.iter().all(|m| m.message == "value 3"));
        // With no live sink of the name (or two), the message goes nowhere it cannot.
        let twin = LogSink::new("careless-fmu", false);
        deliver(
            std::ptr::without_provenance(1),
            FmiVersion::Fmi2,
            Some("careless-fmu".into()),
            FMI2_OK,
            String::new(),
            "ambiguous".into(),
        );
        assert_eq!(sink.messages().len(), 2);
        assert!(twin.messages().is_empty());
    }

    #[test]
    fn line_names_instance_status_and_category() {
        let message = LogMessage {
            instance: "plant".into(),
            version: FmiVersion::Fmi2,
            status: FMI2_WARNING,
            category: "logAll".into(),
            message: "step reduced".into(),
        };
        assert_eq!(message.line(), "[plant] fmi2Warning logAll: step reduced");
        let odd = LogMessage {
            status: 17,
            ..message
        };
        assert_eq!(odd.line(), "[plant] status 17 logAll: step reduced");
    }

    #[test]
    fn sink_bounds_its_memory_and_reports_what_came_since() {
        let sink = LogSink::new("s", false);
        let message = |i: usize| LogMessage {
            instance: "s".into(),
            version: FmiVersion::Fmi2,
            status: FMI2_OK,
            category: String::new(),
            message: i.to_string(),
        };
        for i in 0..MAX_KEPT_MESSAGES + 5 {
            sink.push(message(i));
        }
        let kept = sink.messages();
        assert_eq!(kept.len(), MAX_KEPT_MESSAGES);
        assert_eq!(kept[0].message, "5");
        assert_eq!(sink.count(), MAX_KEPT_MESSAGES + 5);
        let before = sink.count();
        sink.push(message(999));
        assert_eq!(sink.messages_since(before), vec![message(999)]);
        assert_eq!(sink.take_messages().len(), MAX_KEPT_MESSAGES);
        assert!(sink.messages().is_empty());
        assert!(sink.messages_since(before).is_empty());
    }
}

//! Where an FMI 1.0 FMU's log messages go. FMI 1.0's `fmiCallbackLogger` passes the
//! `fmiComponent` where FMI 2.0 passes the environment pointer, so the instance's
//! [`LogSink`] is found by the component: from the registry of live components once
//! `fmiInstantiateSlave` has returned one, or, for messages logged during that call, the
//! sink of the instantiation this thread is making. A component that matches neither (an
//! FMU that passes NULL or something else) is only compared, never dereferenced, and the
//! message goes to the one live sink of its instance name, or to stderr
//! ([`crate::importer::logger`]'s rule).

use std::cell::RefCell;
use std::ffi::{c_char, c_int, c_void, CStr};
use std::sync::{Arc, Mutex, MutexGuard, Weak};

use super::abi::{FmiComponent, FmiStatus, FmiString};
use crate::importer::logger::{deliver, LogMessage, LogSink};
use crate::slave::FmiVersion;

extern "C" {
    /// The variadic `fmiCallbackLogger` defined in `fmi1_logger.c`.
    pub(crate) fn cosim_fmi1_logger(
        c: FmiComponent,
        instance_name: FmiString,
        status: FmiStatus,
        category: FmiString,
        message: FmiString,
        ...
    );
}

/// Every live FMI 1.0 component, by address, with its instance's sink.
static COMPONENTS: Mutex<Vec<(usize, Weak<LogSink>)>> = Mutex::new(Vec::new());

thread_local! {
    /// The sink of the `fmiInstantiateSlave` call this thread is in, if any.
    static INSTANTIATING: RefCell<Option<Arc<LogSink>>> = const { RefCell::new(None) };
}

fn components() -> MutexGuard<'static, Vec<(usize, Weak<LogSink>)>> {
    // Only pushed to and removed from: a panic elsewhere cannot leave it inconsistent.
    COMPONENTS
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Routes the messages of `component` to `sink` until [`unregister`].
pub(crate) fn register(component: FmiComponent, sink: &Arc<LogSink>) {
    let mut all = components();
    all.retain(|(_, sink)| sink.strong_count() > 0);
    all.push((component as usize, Arc::downgrade(sink)));
}

/// Forgets `component`, which is about to be freed: the FMU may hand out its address again.
pub(crate) fn unregister(component: FmiComponent) {
    components().retain(|(address, _)| *address != component as usize);
}

/// While alive, messages of components this thread does not know yet go to `sink`: what an
/// FMU logs inside `fmiInstantiateSlave`, before it has returned its component.
pub(crate) struct Instantiating;

impl Instantiating {
    pub(crate) fn new(sink: &Arc<LogSink>) -> Self {
        INSTANTIATING.with(|current| *current.borrow_mut() = Some(Arc::clone(sink)));
        Instantiating
    }
}

impl Drop for Instantiating {
    fn drop(&mut self) {
        INSTANTIATING.with(|current| *current.borrow_mut() = None);
    }
}

fn sink_of(component: *const c_void) -> Option<Arc<LogSink>> {
    let registered = components()
        .iter()
        .find(|(address, _)| *address == component as usize)
        .and_then(|(_, sink)| sink.upgrade());
    registered.or_else(|| {
        INSTANTIATING
            .try_with(|current| current.borrow().clone())
            .ok()
            .flatten()
    })
}

/// Lossy, NULL-tolerant copy of a C string from the FMU.
///
/// # Safety
/// `text` is NULL or NUL-terminated.
unsafe fn text(text: *const c_char) -> Option<String> {
    (!text.is_null()).then(|| CStr::from_ptr(text).to_string_lossy().into_owned())
}

/// Called by `fmi1_logger.c` with the formatted message.
///
/// # Safety
/// The strings are NULL or NUL-terminated; `component` may be anything (it is only
/// compared).
#[no_mangle]
pub unsafe extern "C" fn cosim_fmi1_deliver_log(
    component: *mut c_void,
    instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    // A panic must not unwind into the FMU's C frames.
    let _ = std::panic::catch_unwind(|| {
        let instance = text(instance_name);
        let category = text(category).unwrap_or_default();
        let message = text(message).unwrap_or_default();
        match sink_of(component) {
            Some(sink) => sink.push(LogMessage {
                instance: instance.unwrap_or_else(|| sink.instance().to_owned()),
                version: FmiVersion::Fmi1,
                status,
                category,
                message,
            }),
            None => deliver(
                std::ptr::null(),
                FmiVersion::Fmi1,
                instance,
                status,
                category,
                message,
            ),
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::importer::fmi1::abi::{FMI_ERROR, FMI_WARNING};

    fn log(component: FmiComponent, name: &CStr, status: FmiStatus, value: c_int) {
        // SAFETY: valid strings; the format consumes exactly one int.
        unsafe {
            cosim_fmi1_logger(
                component,
                name.as_ptr(),
                status,
                c"logAll".as_ptr(),
                c"value %d".as_ptr(),
                value,
            );
        }
    }

    #[test]
    fn messages_reach_the_sink_of_their_component_whatever_the_name() {
        let sink = LogSink::new("fmi1-registered", false);
        let other = LogSink::new("fmi1-other", false);
        let component = std::ptr::without_provenance_mut(0x5eed);
        register(component, &sink);
        log(component, c"fmi1-other", FMI_ERROR, 7);
        unregister(component);
        // Unregistered, the name decides.
        log(component, c"fmi1-other", FMI_ERROR, 8);
        let got: Vec<String> = sink.messages().into_iter().map(|m| m.message).collect();
        assert_eq!(got, ["value 7"]);
        let got: Vec<String> = other.messages().into_iter().map(|m| m.message).collect();
        assert_eq!(got, ["value 8"]);
    }

    #[test]
    fn messages_during_instantiation_reach_the_instantiating_sink() {
        let sink = LogSink::new("fmi1-instantiating", false);
        {
            let _guard = Instantiating::new(&sink);
            log(std::ptr::null_mut(), c"any name", FMI_WARNING, 1);
        }
        log(std::ptr::null_mut(), c"any name", FMI_WARNING, 2);
        let messages = sink.messages();
        assert_eq!(messages.len(), 1, "{messages:?}");
        assert_eq!(messages[0].instance, "any name");
        assert_eq!(messages[0].status, FMI_WARNING);
        assert_eq!(messages[0].category, "logAll");
    }
}

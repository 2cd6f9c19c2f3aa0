//! Loading FMUs: unpack the archive ([`archive`]), load the binary and resolve its FMI 2.0
//! functions ([`library`]), and drive instances through a safe, status-checked interface
//! ([`Instance`], which implements [`crate::slave::Slave`]). Nothing here knows about
//! coupling or systems.
//!
//! ```no_run
//! use master::importer::{Fmu, InstanceOptions};
//! use master::slave::Slave;
//!
//! let fmu = Fmu::load("target/fmu/TwoLinkArm.fmu".as_ref())?;
//! let q1 = fmu.value_reference("q1")?;
//! let mut arm = fmu.instantiate("plant", &InstanceOptions::default())?;
//! arm.setup_experiment(None, 0.0, Some(1.0))?;
//! arm.enter_initialization_mode()?;
//! arm.exit_initialization_mode()?;
//! arm.do_step(0.0, 0.01)?;
//! let mut q = [0.0];
//! arm.get_real(&[q1], &mut q)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod archive;
pub(crate) mod elf;
mod error;
pub mod facts;
pub mod fmi1;
pub mod fmi3;
mod fmu;
mod instance;
pub mod library;
pub mod logger;
pub mod model_exchange;
pub mod status;

pub use archive::{is_fmu, FmuArchive};
pub use error::ImportError;
pub use fmu::{Described, Fmu, Interface, LoadOptions, VariableInfo};
pub use instance::{FmuState, Instance, InstanceOptions, MASTER_CATEGORY};
pub use library::{Fmi2Functions, FmuLibrary};
pub use logger::{LogMessage, LogSink};
pub use model_exchange::{Integration, MeSlave, SolverKind};

/// Copies the strings an FMU's get call returned into `values`, reusing their buffers; the
/// position of the first NULL pointer is the error, since no version lets an FMU give one.
///
/// # Safety
/// Every non-NULL pointer in `raw` is a NUL-terminated string, valid until the FMU's next
/// call.
pub(crate) unsafe fn copy_strings(
    raw: &[*const std::ffi::c_char],
    values: &mut [String],
) -> Result<(), usize> {
    for (i, (value, &pointer)) in values.iter_mut().zip(raw).enumerate() {
        if pointer.is_null() {
            return Err(i);
        }
        // SAFETY: non-NULL and NUL-terminated, as the caller promises.
        let text = unsafe { std::ffi::CStr::from_ptr(pointer) }.to_string_lossy();
        value.clear();
        value.push_str(&text);
    }
    Ok(())
}

/// Bytes as lowercase hexadecimal, two digits a byte: how the Reference FMUs' results write
/// an FMI 3.0 Binary value.
pub(crate) fn write_hex(bytes: &[u8], out: &mut String) {
    const DIGITS: &[u8; 16] = b"0123456789abcdef";
    out.clear();
    out.reserve(2 * bytes.len());
    for b in bytes {
        out.push(char::from(DIGITS[usize::from(b >> 4)]));
        out.push(char::from(DIGITS[usize::from(b & 0x0f)]));
    }
}

/// The bytes `text` writes in hexadecimal (two digits a byte, either case), or `None`.
pub(crate) fn parse_hex(text: &str) -> Option<Vec<u8>> {
    let digits = text.trim().as_bytes();
    if !digits.len().is_multiple_of(2) {
        return None;
    }
    let digit = |c: u8| {
        char::from(c)
            .to_digit(16)
            .and_then(|d| u8::try_from(d).ok())
    };
    digits
        .chunks(2)
        .map(|pair| Some(digit(pair[0])? << 4 | digit(pair[1])?))
        .collect()
}

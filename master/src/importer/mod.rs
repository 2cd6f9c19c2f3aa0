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

//! `cosim`, a co-simulation master for FMI 2.0 and 3.0 FMUs, Co-Simulation and Model
//! Exchange, in layers that meet through small types: loading FMUs (`importer`), reading
//! systems (`ssp`, `system`), coupling them
//! (`algorithm`, over the [`slave::Slave`] trait) and writing results (`results`).

pub mod algorithm;
pub mod compat;
pub mod float_text;
pub mod human;
pub mod importer;
pub mod inputs;
pub mod interrupt;
pub mod isolation;
pub mod pacing;
pub mod results;
pub mod run;
pub mod scenario;
pub mod scratch;
pub mod session;
pub mod slave;
pub mod ssp;
pub mod sweep;
pub mod system;
pub mod validate;

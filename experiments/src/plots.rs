//! The paper's figures ([`paper`]), drawn with the workspace's `plot` crate, which `cosim
//! plot` draws with too: one drawing code for the report and the command line.

pub use plot::*;

pub mod paper;

//! Call-sequence fuzzing of our FMUs through their C API, one fuzzer per FMI version.

pub mod fmi2;
pub mod fmi3;

//! Test-only FMU binary: emits the fmi2* symbols for `test_models::Cubic`.

fmi2::export_fmu!(test_models::Cubic);

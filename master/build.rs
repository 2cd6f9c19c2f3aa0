//! Compiles the FMI logger callbacks, which must be C: `fmi2CallbackLogger` and FMI 1.0's
//! `fmiCallbackLogger` are C-variadic, and stable Rust can call such a function but not
//! define one.

fn main() {
    println!("cargo:rerun-if-changed=src/logger.c");
    println!("cargo:rerun-if-changed=src/fmi1_logger.c");
    cc::Build::new()
        .file("src/logger.c")
        .file("src/fmi1_logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("cosim_logger");
}

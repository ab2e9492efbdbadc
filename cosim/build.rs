//! Compiles the C shim of the FMI logger callback (`src/fmi/logger.c`):
//! `fmi2CallbackLogger` is C-variadic, which stable Rust cannot define.

fn main() {
    println!("cargo:rerun-if-changed=src/fmi/logger.c");
    cc::Build::new()
        .file("src/fmi/logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("dhn_fmi_logger");
}

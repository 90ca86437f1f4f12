fn main() {
    println!("cargo:rerun-if-changed=src/fmi/logger.c");
    cc::Build::new()
        .file("src/fmi/logger.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("hevsim_fmi2_logger");
}

//! Passes the minimal linker script to the linker and rebuilds when the table changes.
fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    println!("cargo:rustc-link-arg-bins=-T{dir}/link.x");
    println!("cargo:rerun-if-changed=link.x");
    println!("cargo:rerun-if-changed=src/table.bin");
    println!("cargo:rerun-if-changed=src/table_signed.bin");
    println!("cargo:rerun-if-changed=src/public_key.bin");
}

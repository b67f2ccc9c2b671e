//! Generates the typed codec from `suspension.dbc` (or the file `SUSPENSION_DBC` names)
//! into `OUT_DIR/codec.rs`.

#[path = "codegen.rs"]
mod codegen;

use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(
        std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
    );
    // A variant database (a vehicle with its own ids or layout) replaces the shipped one
    // when SUSPENSION_DBC names it; the code built on the codec then follows it or fails.
    println!("cargo::rerun-if-env-changed=SUSPENSION_DBC");
    let dbc_path = match std::env::var_os("SUSPENSION_DBC") {
        Some(path) if !path.is_empty() => PathBuf::from(path),
        _ => manifest.join("suspension.dbc"),
    };
    println!("cargo::rerun-if-changed={}", dbc_path.display());
    println!("cargo::rerun-if-changed=codegen.rs");
    let text = match std::fs::read_to_string(&dbc_path) {
        Ok(text) => text,
        Err(e) => fail(&format!("cannot read {}: {e}", dbc_path.display())),
    };
    let source = match codegen::generate(&text) {
        Ok(source) => source,
        Err(e) => fail(&format!("{}: {e}", dbc_path.display())),
    };
    let out =
        PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR")).join("codec.rs");
    if let Err(e) = std::fs::write(&out, source) {
        fail(&format!("cannot write {}: {e}", out.display()));
    }
}

fn fail(message: &str) -> ! {
    // cargo::error fails the build and shows the line to the user.
    println!("cargo::error={message}");
    std::process::exit(1);
}

//! cantools, pinned, in a virtual environment under `target/tmp`, made on first use and shared
//! by every test that checks frames against it.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const CANTOOLS: &str = "cantools==45.1.0";

/// The venv's python, created and filled on first use; every failure says what to do.
pub fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| {
        let venv = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cantools-45.1.0-venv");
        let python = venv.join("bin/python");
        let ready = |python: &Path| {
            Command::new(python)
                .args([
                    "-c",
                    "import cantools, sys; sys.exit(cantools.__version__ != '45.1.0')",
                ])
                .status()
                .is_ok_and(|s| s.success())
        };
        if !ready(&python) {
            let status = Command::new("python3")
                .args(["-m", "venv", "--clear"])
                .arg(&venv)
                .status()
                .expect("python3 not found: install python3 and python3-venv");
            assert!(
                status.success(),
                "python3 -m venv failed: install python3-venv"
            );
            let status = Command::new(&python)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                    CANTOOLS,
                ])
                .status()
                .expect("pip did not start");
            assert!(
                status.success(),
                "pip install {CANTOOLS} failed (is PyPI reachable?)"
            );
            assert!(ready(&python), "{CANTOOLS} installed but does not import");
        }
        python
    })
}

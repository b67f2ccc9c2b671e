//! Outside tools the bench runs (cyclictest, stress-ng): found on PATH, or installed from
//! the Debian archive when missing and this process is root.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// A tool that is missing and could not be installed.
#[derive(Debug, thiserror::Error)]
#[error("{tool} not found: install the Debian package {package} (apt-get install {package}){why}")]
pub struct MissingTool {
    /// The program.
    pub tool: String,
    /// The package that has it.
    pub package: String,
    /// Why installing it failed, when it was tried.
    pub why: String,
}

/// `tool` on PATH.
pub fn find(tool: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(tool))
        .find(|p| is_executable(p))
}

fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    path.metadata()
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

fn apt_get(args: &[&str]) -> bool {
    Command::new("apt-get")
        .args(args)
        .env("DEBIAN_FRONTEND", "noninteractive")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false)
}

/// `tool` on PATH, installing `package` first when it is missing and this is root (one
/// line on stderr says so).
pub fn ensure(tool: &str, package: &str) -> Result<PathBuf, MissingTool> {
    if let Some(path) = find(tool) {
        return Ok(path);
    }
    let missing = |why: &str| MissingTool {
        tool: tool.into(),
        package: package.into(),
        why: why.into(),
    };
    if !nix::unistd::geteuid().is_root() {
        return Err(missing(""));
    }
    eprintln!("hil: {tool} is missing: installing the Debian package {package}");
    let install = ["install", "-y", "--no-install-recommends", package];
    // A fresh machine's package lists may be empty or stale: update once and try again.
    let installed = apt_get(&install) || (apt_get(&["update"]) && apt_get(&install));
    if !installed {
        return Err(missing("; apt-get install failed"));
    }
    find(tool).ok_or_else(|| missing("; installed, yet not on PATH"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tool_on_path_is_found_and_a_made_up_one_is_not() {
        assert!(find("sh").is_some());
        assert!(find("no-such-tool-here-at-all").is_none());
    }

    #[test]
    fn the_error_says_what_to_install() {
        let e = MissingTool {
            tool: "cyclictest".into(),
            package: "rt-tests".into(),
            why: String::new(),
        };
        assert_eq!(
            e.to_string(),
            "cyclictest not found: install the Debian package rt-tests (apt-get install rt-tests)"
        );
    }
}

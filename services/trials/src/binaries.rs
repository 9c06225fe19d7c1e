//! Finds the service executables: they are installed next to `bilateral` itself.

use std::path::{Path, PathBuf};

/// Paths of the service executables.
#[derive(Debug, Clone)]
pub struct Binaries {
    /// The simulated hardware.
    pub sim: PathBuf,
    /// The 1 kHz controller.
    pub controller: PathBuf,
    /// The recorder.
    pub recorder: PathBuf,
    /// The inference process.
    pub inference: PathBuf,
}

/// A service executable is missing.
#[derive(Debug, thiserror::Error)]
#[error("{name} not found in {}: build every service with `cargo build --release --bins` (they are installed side by side)", dir.display())]
pub struct MissingBinary {
    name: &'static str,
    dir: PathBuf,
}

impl Binaries {
    /// The services next to the running executable.
    pub fn beside_current_exe() -> Result<Self, MissingBinary> {
        let exe = std::env::current_exe().unwrap_or_default();
        let dir = exe.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::in_dir(&dir)
    }

    /// The services in `dir`.
    pub fn in_dir(dir: &Path) -> Result<Self, MissingBinary> {
        let find = |name: &'static str| {
            let p = dir.join(name);
            if p.is_file() {
                Ok(p)
            } else {
                Err(MissingBinary {
                    name,
                    dir: dir.to_path_buf(),
                })
            }
        };
        Ok(Self {
            sim: find("bilateral-sim")?,
            controller: find("bilateral-controller")?,
            recorder: find("bilateral-recorder")?,
            inference: find("bilateral-inference")?,
        })
    }
}

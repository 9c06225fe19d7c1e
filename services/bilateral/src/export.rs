//! `bilateral export`: recorded sets out to the tools the field uses — LeRobot's dataset
//! format (v3.0), HDF5 in the robomimic or the ACT layout. The writers are Python
//! (`dataset/python/bilateral_export`: pyarrow and h5py are what those ecosystems read with);
//! this runs them in the checkout's `.venv` (`bash onnx/setup.sh`) and hands them this build's
//! `schema.json` for sets recorded before sets carried their own.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitStatus;

/// Output layouts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// LeRobot v3.0: parquet episodes, meta/info.json, stats, tasks.
    Lerobot,
    /// robomimic: one HDF5 file, data/demo_N/{obs,actions}.
    Robomimic,
    /// ACT: one HDF5 file per episode, /observations/{qpos,qvel,effort}, /action.
    Act,
}

impl ExportFormat {
    fn name(self) -> &'static str {
        match self {
            ExportFormat::Lerobot => "lerobot",
            ExportFormat::Robomimic => "robomimic",
            ExportFormat::Act => "act",
        }
    }
}

/// What to export, and where.
#[derive(Debug, Clone)]
pub struct ExportRequest {
    /// The layout.
    pub format: ExportFormat,
    /// Output folder (new, empty, or a previous export with `force`).
    pub out: PathBuf,
    /// Frames per second (must divide 1000); `None` = every 1 ms record.
    pub rate_hz: Option<u32>,
    /// Replace `out` if it holds a previous export.
    pub force: bool,
    /// Set folders written by `bilateral teleop` or `bilateral run`.
    pub sets: Vec<PathBuf>,
}

/// The checkout this executable was built in: the first ancestor holding the exporter.
fn checkout() -> Result<PathBuf> {
    let exe = std::env::current_exe()?;
    exe.ancestors()
        .skip(1)
        .find(|d| d.join("dataset/python/bilateral_export/__main__.py").is_file())
        .map(Path::to_path_buf)
        .with_context(|| {
            format!(
                "no dataset/python/bilateral_export above {}: run bilateral export from its checkout",
                exe.display()
            )
        })
}

/// Runs the exporter; its own errors (a malformed set, a bad rate) are printed by it, one line
/// naming the file, and come back as its exit status.
pub fn export(req: &ExportRequest) -> Result<ExitStatus> {
    let root = checkout()?;
    let python = root.join(".venv/bin/python");
    if !python.is_file() {
        bail!(
            "{} is missing: run `bash onnx/setup.sh` once (it installs the exporter's pyarrow and h5py)",
            python.display()
        );
    }
    // This build's schema, for sets from before they carried one (the exporter prefers a
    // set's own).
    let schema = tempfile_path("schema.json");
    std::fs::write(
        &schema,
        serde_json::to_string_pretty(&dataset::schema::schema())?,
    )
    .with_context(|| format!("writing {}", schema.display()))?;
    let mut cmd = std::process::Command::new(&python);
    cmd.env("PYTHONPATH", root.join("dataset/python"))
        .args(["-m", "bilateral_export", "--format", req.format.name()])
        .arg("--out")
        .arg(&req.out)
        .arg("--schema")
        .arg(&schema);
    if let Some(rate) = req.rate_hz {
        cmd.args(["--rate-hz", &rate.to_string()]);
    }
    if req.force {
        cmd.arg("--force");
    }
    cmd.args(&req.sets);
    let status = cmd
        .status()
        .with_context(|| format!("running {} -m bilateral_export", python.display()));
    let _ = std::fs::remove_file(&schema);
    status
}

/// A file name under the temp dir unique to this process.
fn tempfile_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("bilateral-export-{}-{name}", std::process::id()))
}

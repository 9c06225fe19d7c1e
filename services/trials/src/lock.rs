//! One writer per run folder: an advisory lock (`flock`) on `DIR/.bilateral.lock`, held for
//! the whole set or sweep, so two runs started into the same folder cannot interleave their
//! trials (a gap-free `samples.npy` from one run beside the `trace.npy` of another would pass
//! every later check). The lock dies with its process, so a crashed run never blocks the next.

use anyhow::{bail, Context, Result};
use nix::errno::Errno;
use nix::fcntl::{Flock, FlockArg};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the lock file inside a run folder.
pub const LOCK_FILE: &str = ".bilateral.lock";

/// The held lock; released when dropped (or when the process dies).
#[derive(Debug)]
pub struct RunLock {
    _file: Flock<File>,
    path: PathBuf,
}

impl RunLock {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Takes `out`'s lock at once or refuses, naming the run that holds it. `out` must exist.
pub fn lock_run_folder(out: &Path) -> Result<RunLock> {
    let path = out.join(LOCK_FILE);
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("cannot open the run folder's lock {}", path.display()))?;
    let mut file = match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
        Ok(locked) => locked,
        Err((mut file, Errno::EWOULDBLOCK)) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            bail!(
                "{} is in use by another run ({}): wait for it to finish or choose another --out",
                out.display(),
                if holder.is_empty() {
                    "its holder did not say who it is"
                } else {
                    holder
                }
            );
        }
        Err((_, e)) => bail!("cannot lock {}: {e}", path.display()),
    };
    // Say who holds it, for the run that is refused.
    let args: Vec<String> = std::env::args().collect();
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    file.set_len(0)
        .and_then(|()| file.rewind())
        .and_then(|()| {
            writeln!(
                file,
                "pid {}, since unix time {since}: {}",
                std::process::id(),
                args.join(" ")
            )
        })
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(RunLock { _file: file, path })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_a_folder_is_refused_naming_the_holder() {
        let dir = tempfile::tempdir().unwrap();
        let first = lock_run_folder(dir.path()).unwrap();
        assert!(first.path().ends_with(LOCK_FILE));
        // flock locks belong to the open file description: a second open in the same
        // process conflicts exactly as another process's would.
        let e = lock_run_folder(dir.path()).unwrap_err().to_string();
        assert!(e.contains("in use by another run"), "{e}");
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        drop(first);
        lock_run_folder(dir.path()).unwrap();
    }
}

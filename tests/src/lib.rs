//! Helpers for the end-to-end tests: where the built binaries are, and running them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The folder holding `bilateral` and the service binaries (target/<profile>/).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target dir")
        .to_path_buf();
    for b in [
        "bilateral",
        "bilateral-sim",
        "bilateral-controller",
        "bilateral-recorder",
        "bilateral-inference",
    ] {
        assert!(
            dir.join(b).is_file(),
            "{} is missing: run `cargo build --release --bins` before the tests (tests/run-all.sh does)",
            dir.join(b).display()
        );
    }
    dir
}

/// Path of one binary.
pub fn bin(name: &str) -> PathBuf {
    bin_dir().join(name)
}

/// Runs `bilateral` with `args`.
pub fn bilateral(args: &[&str]) -> Output {
    Command::new(bin("bilateral"))
        .args(args)
        .output()
        .expect("running bilateral")
}

/// stderr + stdout as text.
pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    )
}

/// The summary.json of a trial folder.
pub fn summary(trial: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(trial.join("summary.json")).expect("summary.json");
    serde_json::from_str(&s).expect("valid JSON")
}

/// A model file of the repository (`onnx/models/…` or a test fixture), by path from the root.
pub fn repo_file(rel: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
    assert!(p.is_file(), "{} is missing", p.display());
    p
}

/// The processes `pid` started (its children, from /proc), each with its executable where
/// /proc still shows one.
pub fn children_of(pid: u32) -> Vec<(i32, Option<PathBuf>)> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Ok(child) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid …; comm may hold spaces, so split after the last ')'.
        let ppid = stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid) {
            out.push((child, std::fs::read_link(e.path().join("exe")).ok()));
        }
    }
    out
}

/// The files in /dev/shm whose names start with `prefix` (what a run left in shared memory).
pub fn shared_memory_under(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().to_string())
                .filter(|n| n.starts_with(prefix))
                .collect()
        })
        .unwrap_or_default()
}

/// A lockstep teleop set of one 300 s drawing trial into `out`, started and left running: its
/// processes stay up for several seconds, long enough to look at them from outside. Stop it
/// with [`LiveSet::interrupt`].
pub struct LiveSet {
    child: std::process::Child,
    out: PathBuf,
}

impl LiveSet {
    /// Starts the set (output discarded).
    pub fn start(out: &Path) -> Self {
        let child = Command::new(bin("bilateral"))
            .args([
                "teleop",
                "--task",
                "drawing",
                "--duration-s",
                "300",
                "--out",
            ])
            .arg(out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("starting bilateral teleop");
        Self {
            child,
            out: out.to_path_buf(),
        }
    }

    /// The folder of the set's processes (`.processes-<prefix>/`, where their logs and the
    /// run's iceoryx2 config are) and the prefix, once the supervisor has made it.
    pub fn processes(&self) -> Option<(PathBuf, String)> {
        std::fs::read_dir(&self.out).ok()?.flatten().find_map(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            let prefix = name.strip_prefix(".processes-")?.to_string();
            Some((e.path(), prefix))
        })
    }

    /// Polls `ready` every 50 ms until it gives a value; panics after 60 s ("never came up").
    pub fn wait_until<T>(&self, mut ready: impl FnMut(&Self) -> Option<T>) -> T {
        let t0 = std::time::Instant::now();
        loop {
            assert!(
                t0.elapsed() < std::time::Duration::from_secs(60),
                "the run never came up"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
            if let Some(v) = ready(self) {
                return v;
            }
        }
    }

    /// SIGINT, as Ctrl-C, and its exit status.
    pub fn interrupt(mut self) -> std::process::ExitStatus {
        nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(self.child.id() as i32),
            nix::sys::signal::Signal::SIGINT,
        )
        .expect("SIGINT to bilateral");
        self.child.wait().expect("waiting for bilateral")
    }
}

/// One realtime trial at a time within a test binary. cargo runs a binary's tests on parallel
/// threads, and three realtime trials at once (four processes each, two of them spinning) on a
/// 2-core machine preempt one another past the controller's stale-sensor limit of 6 cycles: a
/// safe stop the test harness caused, not the system under test. Lockstep tests still run
/// beside the one realtime trial.
pub fn realtime_slot() -> std::sync::MutexGuard<'static, ()> {
    static SLOT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    // A test that panicked while holding it leaves nothing to protect.
    SLOT.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

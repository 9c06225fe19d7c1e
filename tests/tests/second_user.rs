//! Another local user against a live run (the hardening issue's item 3), with a real second
//! user: it cannot read or write the run's shared memory, cannot write into the run's iceoryx2
//! root, and files it plants under the names a run would have had with predictable prefixes
//! do not stop the next run from starting. Needs root (to create the user), `useradd` and
//! `setpriv`; skipped, saying so, elsewhere.

use bilateral_tests::{bin, LiveSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// A system user made for the test and removed when it ends, however it ends.
struct SecondUser {
    name: String,
    uid: u32,
}

impl SecondUser {
    fn create() -> Option<Self> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            return None;
        }
        let has = |tool: &str| {
            Command::new(tool)
                .arg("--version")
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok()
        };
        if !has("setpriv") || !has("useradd") {
            return None;
        }
        let name = format!("blt{}", std::process::id() % 100_000);
        let made = Command::new("useradd")
            .args([
                "--system",
                "--no-create-home",
                "--shell",
                "/usr/sbin/nologin",
                &name,
            ])
            .status()
            .ok()?;
        if !made.success() {
            return None;
        }
        let id = Command::new("id").args(["-u", &name]).output().ok()?;
        let uid = String::from_utf8_lossy(&id.stdout).trim().parse().ok()?;
        Some(Self { name, uid })
    }

    /// `sh -c script` as this user (no groups, no capabilities).
    fn sh(&self, script: &str) -> Output {
        Command::new("setpriv")
            .args([
                &format!("--reuid={}", self.uid),
                &format!("--regid={}", self.uid),
                "--clear-groups",
                "--",
                "sh",
                "-c",
                script,
            ])
            .output()
            .expect("setpriv")
    }
}

impl Drop for SecondUser {
    fn drop(&mut self) {
        let _ = Command::new("userdel").arg(&self.name).status();
    }
}

fn shm_files(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

fn denied(o: &Output) -> bool {
    !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("Permission denied")
}

#[test]
fn another_user_can_neither_touch_a_run_nor_stop_the_next_from_starting() {
    let Some(other) = SecondUser::create() else {
        eprintln!("SKIPPED: needs root, useradd and setpriv to make a second user");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // The other user may enter the folder (as on a shared lab PC), not the run's own files.
    std::fs::set_permissions(
        dir.path(),
        std::os::unix::fs::PermissionsExt::from_mode(0o755),
    )
    .unwrap();
    let out = dir.path().join("live");
    let run = LiveSet::start(&out);
    let prefix = run.wait_until(|run| {
        let (_, prefix) = run.processes()?;
        shm_files(&prefix)
            .iter()
            .any(|f| f.to_string_lossy().ends_with(".data"))
            .then_some(prefix)
    });
    let files = shm_files(&prefix);
    let data = files
        .iter()
        .find(|f| f.to_string_lossy().ends_with(".data"))
        .unwrap();
    let mgmt: Vec<&PathBuf> = files
        .iter()
        .filter(|f| f.to_string_lossy().ends_with(".global_mgmt"))
        .collect();
    assert!(!mgmt.is_empty(), "iceoryx2's node counter exists");
    // Reading or writing a payload segment, or the node counter iceoryx2 made 0666.
    let read = other.sh(&format!("cat '{}' > /dev/null", data.display()));
    assert!(denied(&read), "reading a payload: {read:?}");
    for f in &mgmt {
        let write = other.sh(&format!("printf x >> '{}'", f.display()));
        assert!(denied(&write), "writing {}: {write:?}", f.display());
    }
    // Writing into the run's iceoryx2 root (service and node descriptions, event sockets).
    let root = shared::ipc::private_root_path().unwrap();
    let plant = other.sh(&format!("touch '{}/planted'", root.display()));
    assert!(denied(&plant), "planting in {}: {plant:?}", root.display());
    run.interrupt();

    // Planting under the names the next run would have had with the old predictable
    // prefixes (bl<pid>t0g0_, bl<pid>s1g0_ for the next few pids) stops nothing.
    let next = std::process::id() + 1;
    let names: Vec<String> = (next..next + 200)
        .flat_map(|pid| {
            [format!("bl{pid}t0g0_"), format!("bl{pid}s1g0_")].map(|p| {
                format!(
                    "/dev/shm/{p}9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt"
                )
            })
        })
        .collect();
    let plant = other.sh(&format!(
        "for f in {}; do head -c 16 /dev/zero > \"$f\"; done",
        names.join(" ")
    ));
    assert!(
        plant.status.success(),
        "the other user can plant in /dev/shm: {plant:?}"
    );
    let second = dir.path().join("second");
    let o = Command::new(bin("bilateral"))
        .args(["teleop", "--task", "drawing", "--trials", "2", "--out"])
        .arg(&second)
        .output()
        .unwrap();
    for n in &names {
        let _ = std::fs::remove_file(n);
    }
    assert!(
        o.status.success(),
        "a run starts despite the planted files: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(Path::new(&second.join("trial-001/samples.npy")).is_file());
}

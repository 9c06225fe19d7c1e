//! A live run inspected with iceoryx2's own CLI, `iox2`, as docs/operations.md shows: started
//! in the folder where the run wrote its iceoryx2 config, it lists the run's services with
//! their payload types and sizes and the slot limits. Skipped (saying so) where `iox2` is not
//! installed; tests/run-all.sh installs it (`cargo install iceoryx2-cli --version 0.10.0`).

use bilateral_tests::LiveSet;
use shared::msg::{BilateralState, MotorCommand, SensorSample, WorldBatch};
use std::path::{Path, PathBuf};
use std::process::Command;

fn iox2() -> Option<PathBuf> {
    let home = std::env::var_os("HOME").map(PathBuf::from);
    let cargo_bin = home.map(|h| h.join(".cargo/bin/iox2"));
    std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .map(|d| d.join("iox2"))
        .chain(cargo_bin)
        .find(|p| p.is_file())
}

/// `iox2 <args>` started in `dir`: its stdout.
fn run_iox2(iox2: &Path, dir: &Path, args: &[&str]) -> String {
    let o = Command::new(iox2)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("running iox2");
    assert!(
        o.status.success(),
        "iox2 {args:?} in {}: {}{}",
        dir.display(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn iox2_sees_a_live_runs_services_from_its_config_folder() {
    let Some(iox2) = iox2() else {
        eprintln!("SKIPPED: iox2 is not installed (cargo install iceoryx2-cli --version 0.10.0)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("live");
    let run = LiveSet::start(&out);
    // A lockstep set's processes serve its trials: their folder is .processes-<prefix>/.
    // The processes are up (their services listed) a moment before the supervisor announces
    // trial 0 and writes its run.json: wait for both.
    let run_json = out.join(".trial-000.partial/run.json");
    let (logs, listed, run_json) = run.wait_until(|run| {
        let (logs, _) = run.processes()?;
        if !logs.join(shared::ipc::INSPECTION_CONFIG).is_file() {
            return None;
        }
        let run_json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&run_json).ok()?).ok()?;
        let list = run_iox2(&iox2, &logs, &["service", "list"]);
        (list.contains("bilateral/sim/world") && list.contains("bilateral/controller/state"))
            .then_some((logs, list, run_json))
    });
    let config = logs.join(shared::ipc::INSPECTION_CONFIG);
    for service in [
        "bilateral/hw/sensor",
        "bilateral/hw/command",
        "bilateral/events",
    ] {
        assert!(listed.contains(service), "{service} not in {listed}");
    }
    let prefix = run_json["iceoryx2_prefix"].as_str().unwrap().to_string();
    assert!(
        std::fs::read_to_string(&config).unwrap().contains(&prefix),
        "the config names the run's prefix {prefix}"
    );
    for (service, type_name, size) in [
        (
            "bilateral/controller/state",
            "bilateral::BilateralState::v2",
            size_of::<BilateralState>(),
        ),
        (
            "bilateral/hw/sensor",
            "bilateral::SensorSample::v1",
            size_of::<SensorSample>(),
        ),
        (
            "bilateral/hw/command",
            "bilateral::MotorCommand::v1",
            size_of::<MotorCommand>(),
        ),
        (
            "bilateral/sim/world",
            "bilateral::WorldBatch::v1",
            size_of::<WorldBatch>(),
        ),
    ] {
        let details = run_iox2(&iox2, &logs, &["service", "details", service]);
        let flat: String = details.split_whitespace().collect();
        assert!(
            flat.contains(&format!("type_name:\"{type_name}\",size:{size},")),
            "{service}: {details}"
        );
        assert!(flat.contains("max_nodes:8,"), "{service}: {details}");
        assert!(
            flat.contains(&format!(
                "max_subscribers:{},",
                shared::topics::MAX_SUBSCRIBERS
            )),
            "{service}: {details}"
        );
    }
    // The model's topic exists only in autonomous runs.
    assert!(!listed.contains("bilateral/inference/command"));
    // Another folder (no config) does not see the run: iox2 reads ./config/iceoryx2.toml.
    let elsewhere = run_iox2(&iox2, dir.path(), &["service", "list"]);
    assert!(
        !elsewhere.contains("bilateral/controller/state"),
        "{elsewhere}"
    );
    let status = run.interrupt();
    assert!(!status.success(), "an interrupted set says so");
}

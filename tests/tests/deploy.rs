//! The systemd units and their environment file against the one definition of each setting
//! (`shared::settings`): the scheduling priority each unit gives its process (systemd's
//! `CPUSchedulingPriority`, the `LimitRTPRIO` that allows it, and the `--priority` the process
//! then asks for itself) is the default a by-hand run uses. (deploy/bilateral.example.toml is
//! checked against the same defaults by the supervisor's own tests.)

use bilateral_tests::repo_file;
use shared::settings;

fn unit(name: &str) -> String {
    std::fs::read_to_string(repo_file(&format!("deploy/{name}")))
        .unwrap_or_else(|e| panic!("deploy/{name}: {e}"))
}

/// The value of `key=` on its own line (a systemd directive or an env assignment).
fn value(text: &str, key: &str) -> Option<String> {
    text.lines()
        .map(str::trim)
        .find_map(|l| l.strip_prefix(&format!("{key}=")))
        .map(|v| v.trim().to_string())
}

#[test]
fn unit_priorities_are_the_settings_defaults() {
    let env = unit("bilateral.env");
    for (file, env_key, default) in [
        (
            "bilateral-controller.service",
            Some("BILATERAL_CONTROLLER_PRIORITY"),
            settings::CONTROLLER_PRIORITY,
        ),
        (
            "bilateral-hardware.service",
            None,
            settings::HARDWARE_PRIORITY,
        ),
        (
            "bilateral-inference.service",
            Some("BILATERAL_INFERENCE_PRIORITY"),
            settings::INFERENCE_PRIORITY,
        ),
    ] {
        let u = unit(file);
        let want = default.to_string();
        assert_eq!(
            value(&u, "CPUSchedulingPolicy").as_deref(),
            Some("fifo"),
            "{file}"
        );
        assert_eq!(
            value(&u, "CPUSchedulingPriority"),
            Some(want.clone()),
            "{file}"
        );
        assert_eq!(value(&u, "LimitRTPRIO"), Some(want.clone()), "{file}");
        if let Some(key) = env_key {
            assert_eq!(value(&env, key), Some(want.clone()), "bilateral.env {key}");
        }
    }
    // The order the design needs: controller above hardware above the kernel's threaded
    // interrupts (50) above inference.
    const { assert!(settings::CONTROLLER_PRIORITY > settings::HARDWARE_PRIORITY) };
    const { assert!(settings::HARDWARE_PRIORITY > 50 && 50 > settings::INFERENCE_PRIORITY) };
}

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

/// bilateral-new-session (bilateral-session.service) gives every run of the deployment an
/// unguessable iceoryx2 prefix, read by every unit from the session file, and writes the
/// config `iox2` needs to see that run.
#[test]
fn every_deployed_run_gets_an_unguessable_prefix_and_an_iox2_config() {
    use iceoryx2::config::Config;
    use iceoryx2::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    let (state, runtime) = (dir.path().join("state"), dir.path().join("run"));
    let session = |n: usize| {
        let o = std::process::Command::new("sh")
            .arg(repo_file("deploy/bilateral-new-session"))
            .arg(&state)
            .arg(&runtime)
            .env("BILATERAL_IOX_CONFIG", repo_file("deploy/iceoryx2.toml"))
            .env("BILATERAL_IOX_PREFIX", "bilateral_")
            .output()
            .unwrap();
        assert!(o.status.success(), "session {n}: {o:?}");
        let env = std::fs::read_to_string(runtime.join("session.env")).unwrap();
        value(&env, "BILATERAL_IOX_PREFIX").unwrap()
    };
    let (a, b) = (session(1), session(2));
    assert_ne!(a, b, "a new prefix every run");
    for p in [&a, &b] {
        let random = p
            .strip_prefix("bilateral_")
            .and_then(|r| r.strip_suffix('_'))
            .unwrap_or_else(|| panic!("{p}"));
        assert_eq!(random.len(), 12, "{p}: 48 random bits");
        assert!(random.chars().all(|c| c.is_ascii_hexdigit()), "{p}");
    }
    // The run's settings name the prefix it ran under.
    let current = std::fs::read_to_string(state.join("current/settings.env")).unwrap();
    assert_eq!(
        value(&current, "BILATERAL_IOX_PREFIX").as_deref(),
        Some(b.as_str())
    );
    // iox2's config: the deployment's, with this run's prefix.
    let file = runtime.join("inspect/config/iceoryx2.toml");
    let path = FilePath::new(file.to_str().unwrap().as_bytes()).unwrap();
    let inspect = Config::from_file(&path).unwrap();
    let deployed = Config::from_file(
        &FilePath::new(
            repo_file("deploy/iceoryx2.toml")
                .to_str()
                .unwrap()
                .as_bytes(),
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(inspect.global.prefix.as_bytes(), b.as_bytes());
    assert_eq!(inspect.global.root_path(), deployed.global.root_path());
    // Every process unit reads the session's prefix after the settings file.
    for u in [
        "bilateral-session.service",
        "bilateral-hardware.service",
        "bilateral-controller.service",
        "bilateral-inference.service",
        "bilateral-recorder.service",
    ] {
        let text = unit(u);
        let settings = text.find("EnvironmentFile=-/etc/bilateral/bilateral.env");
        let session = text.find("EnvironmentFile=-/run/bilateral/session.env");
        assert!(settings.is_some() && session > settings, "{u}");
    }
}

//! The systemd units and their environment file against the one definition of each setting,
//! the system configuration (`shared::config`): every process unit hands its process the
//! installed configuration whole (`--config /etc/bilateral/bilateral.toml`, installed from
//! deploy/bilateral.example.toml, which is checked against the defaults by `shared`'s own
//! tests) and passes no setting of its own; the scheduling priority systemd gives each
//! process (`CPUSchedulingPriority`, the `LimitRTPRIO` that allows it) is the one the process
//! then asks for itself.

use bilateral_tests::repo_file;
use shared::config::SystemConfig;
use shared::settings;

/// Where every unit reads the system configuration.
const INSTALLED_CONFIG: &str = "/etc/bilateral/bilateral.toml";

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

/// Every key of the configuration as the flag a process would take for it (`--miss-policy`).
fn setting_flags() -> Vec<String> {
    let text = SystemConfig::default().to_toml();
    let mut flags: Vec<String> = text
        .lines()
        .filter_map(|l| l.split_once(" = "))
        .map(|(key, _)| format!("--{}", key.trim().replace('_', "-")))
        .collect();
    // Unset by default, so not written out: the optional keys.
    flags.extend(["--cpu", "--phase-lead-us", "--program"].map(String::from));
    flags.sort();
    flags.dedup();
    assert!(flags.contains(&"--miss-policy".to_string()), "{flags:?}");
    flags
}

#[test]
fn units_hand_their_process_the_system_configuration_and_no_setting_of_their_own() {
    let defaults = SystemConfig::default();
    let flags = setting_flags();
    for (file, priority) in [
        (
            "bilateral-controller.service",
            Some(defaults.controller.priority),
        ),
        (
            "bilateral-hardware.service",
            Some(defaults.hardware.priority),
        ),
        (
            "bilateral-inference.service",
            Some(defaults.inference.priority),
        ),
        ("bilateral-recorder.service", None),
        ("hardware-driver.conf.example", None),
    ] {
        let u = unit(file);
        // The simulator's line and the drop-in's (the hardware unit's comment shows a driver).
        let starts: Vec<&str> = u
            .lines()
            .map(|l| l.trim_start_matches(['#', ' ']))
            .filter(|l| l.starts_with("ExecStart=/"))
            .collect();
        assert!(!starts.is_empty(), "{file}");
        for line in starts {
            let words: Vec<&str> = line.split_whitespace().collect();
            for flag in &flags {
                assert!(
                    !words.contains(&flag.as_str()),
                    "{file}: {flag} is a setting of the system configuration: {line}"
                );
            }
            // The recorder has no settings section to read.
            if !line.contains("bilateral-recorder") {
                assert!(
                    line.contains(&format!("--config {INSTALLED_CONFIG}")),
                    "{file}: {line}"
                );
            }
        }
        if let Some(priority) = priority {
            let want = priority.to_string();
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
            assert_eq!(value(&u, "LimitRTPRIO"), Some(want), "{file}");
        }
    }
    // No setting comes through the environment file either.
    let env = unit("bilateral.env");
    for l in env.lines().filter(|l| !l.starts_with('#')) {
        assert!(
            !(l.contains("PRIORITY") || l.contains("_CPU=") || l.contains("WATCHDOG")),
            "bilateral.env: {l} is a setting of the system configuration"
        );
    }
    // install.sh puts the shipped configuration where the units read it.
    let install = unit("install.sh");
    assert!(
        install.contains("install_kept bilateral.example.toml bilateral.toml")
            && install.contains("conf_dir=/etc/bilateral"),
        "install.sh installs deploy/bilateral.example.toml as {INSTALLED_CONFIG}"
    );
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
            .env(
                "BILATERAL_SYSTEM_CONFIG",
                repo_file("deploy/bilateral.example.toml"),
            )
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
    // The run keeps the system configuration its processes were handed.
    let system = SystemConfig::load(&state.join("current/system.toml")).unwrap();
    assert_eq!(system, SystemConfig::default());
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

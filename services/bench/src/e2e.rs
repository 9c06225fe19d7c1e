//! Section 4: end to end in realtime mode, from a short `bilateral run --clock realtime` with the
//! contract fixture model, watched by a probe under the run's iceoryx2 prefix: sensor timestamp
//! → motor command seen (woken by the command-ready event the hardware waits on), and the
//! model's state timestamp → its published command (both stamped by the processes themselves),
//! and the sample's age at the controller tick that stepped it (the tick comes with every
//! command). Run with the hardware's default phase lead and with `phase_lead_us = 0`.

use crate::stats::{Lat, Pct};
use anyhow::{bail, Context};
use shared::ipc::{self, Topic};
use shared::msg::{ModelCommand, MotorCommand};
use shared::time::monotonic_ns;
use shared::topics;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What the probe saw.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EndToEnd {
    /// Sensor timestamp → the command answering it, seen by the probe, µs.
    pub sensor_to_command: Pct,
    /// State timestamp → model command published, µs.
    pub state_to_model_command: Pct,
    /// The controller's own compute time (wake-up → command sent), µs, from its timing file.
    pub controller_compute: Option<Pct>,
    /// The controller's wake-up latency (woke − due), µs, from its timing file.
    pub controller_wake: Option<Pct>,
    /// Sensor timestamp → the controller tick that stepped it, µs (negative ages, a sample
    /// read after the tick's nominal time but before the controller woke, count as 0).
    pub sample_age_at_tick: Pct,
    /// Controller ticks, and those without a fresh sample (from its log line).
    pub ticks_stale: Option<(u64, u64)>,
    /// Whether the trial completed (else the recorder refused it, see its `.partial` logs).
    pub completed: bool,
}

/// `Finished after 5031 cycles (30 stale)` (or `Terminated after …`) in the controller's log
/// → (5031, 30).
fn ticks_stale(log: &str) -> Option<(u64, u64)> {
    let rest = log.rsplit_once(" after ")?.1;
    let (ticks, rest) = rest.split_once(" cycles (")?;
    let stale = rest.split_once(" stale)")?.0;
    Some((ticks.trim().parse().ok()?, stale.trim().parse().ok()?))
}

fn find_prefix(pid: u32) -> Option<String> {
    let start = format!("bl{pid}t");
    let root = shared::ipc::private_root_path().ok()?;
    for dir in [std::path::Path::new("/dev/shm"), root.as_path()] {
        let Ok(rd) = std::fs::read_dir(dir) else {
            continue;
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if let Some(rest) = name.strip_prefix(&start) {
                let end = rest.find('_')?;
                return Some(format!("{start}{}", &rest[..=end]));
            }
        }
    }
    None
}

/// Core of the controller in the run (the deployment's layout: the controller alone on its
/// core, hardware and inference on the other).
pub const CONTROLLER_CPU: usize = 0;

/// The hardware watchdog of the measured runs, ms: this VM preempts the controller for 4–5 ms
/// at times, which past the deployed 5 ms ends the trial with a gap (docs/status.md); the
/// watchdog is not what is measured here.
const WATCHDOG_MS: f64 = 200.0;

/// Runs `bilateral` (in `bin_dir`) for `seconds` with `model` and probes it; `phase_lead_us`
/// overrides the hardware's default phase lead.
pub fn measure(
    bin_dir: &Path,
    model: &Path,
    ort: &Path,
    seconds: f64,
    phase_lead_us: Option<f64>,
) -> anyhow::Result<EndToEnd> {
    let out = tempfile::tempdir()?;
    let config = out.path().join("bench.toml");
    let lead = phase_lead_us
        .map(|l| format!("phase_lead_us = {l:.1}\n"))
        .unwrap_or_default();
    std::fs::write(
        &config,
        format!(
            "[controller]\ncpu = {CONTROLLER_CPU}\n[hardware]\ncpu = 1\nwatchdog_ms = {WATCHDOG_MS}\n{lead}[inference]\ncpu = 1\n"
        ),
    )?;
    let mut child = Command::new(bin_dir.join("bilateral"))
        .args([
            "run", "--task", "drawing", "--clock", "realtime", "--trials", "1",
        ])
        .arg("--config")
        .arg(&config)
        .args(["--seed", "1", "--duration-s", &seconds.to_string()])
        .arg("--model")
        .arg(model)
        .arg("--out")
        .arg(out.path().join("run"))
        .env("ORT_DYLIB_PATH", ort)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting bilateral run")?;
    let t0 = Instant::now();
    let prefix = loop {
        if let Some(p) = find_prefix(child.id()) {
            break p;
        }
        if t0.elapsed() > Duration::from_secs(20) || child.try_wait()?.is_some() {
            let _ = child.kill();
            let o = child.wait_with_output()?;
            bail!(
                "the run's iceoryx2 prefix never appeared: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_micros(200));
    };
    let (mut cmd_lat, mut model_lat, mut age) = (Lat::new(), Lat::new(), Lat::new());
    {
        let node = ipc::node("bench-probe", &prefix)?;
        let commands = MotorCommand::subscriber(&node)?;
        let models = ModelCommand::subscriber(&node)?;
        let ready = ipc::listener(&node, topics::COMMAND_READY)?;
        while child.try_wait()?.is_none() {
            let _ = ready.timed_wait(|_| {}, Duration::from_millis(5));
            let now = monotonic_ns();
            while let Some(c) = ipc::receive(&commands) {
                if c.sensor_timestamp_ns > 0 && c.sensor_timestamp_ns <= now {
                    cmd_lat.record(now - c.sensor_timestamp_ns);
                    if let Some(tick) = c.controller_tick_ns(now) {
                        age.record(tick.saturating_sub(c.sensor_timestamp_ns));
                    }
                }
            }
            while let Some(m) = ipc::receive(&models) {
                if m.published_ns >= m.state_timestamp_ns && m.state_timestamp_ns > 0 {
                    model_lat.record(m.published_ns - m.state_timestamp_ns);
                }
            }
        }
    }
    let _ = ipc::remove_run_files(&prefix);
    let o = child.wait_with_output()?;
    // A trial the recorder refused (a VM preemption past the 5 ms hardware watchdog leaves a
    // gap) stays in its `.partial` folder; its timing is as real, and the row says so.
    let mut trial = out.path().join("run/trial-000");
    let completed = trial.is_dir();
    if !completed {
        trial = out.path().join("run/.trial-000.partial");
    }
    let timing_path = trial.join("timing-controller.json");
    let timing = std::fs::read_to_string(&timing_path)
        .ok()
        .and_then(|t| serde_json::from_str::<shared::timing::TimingSummary>(&t).ok());
    if timing.is_none() {
        eprintln!(
            "bilateral-bench: no readable {} (run: {}): {}",
            timing_path.display(),
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let pct = |p: &shared::timing::Percentiles| Pct {
        count: p.count,
        p50: p.p50_us,
        p99: p.p99_us,
        p999: p.p999_us,
        max: p.max_us,
    };
    let log = std::fs::read_to_string(trial.join("logs/controller.log")).unwrap_or_default();
    let compute = timing.as_ref().map(|t| pct(&t.compute));
    let wake = timing.as_ref().map(|t| pct(&t.wake_latency));
    if cmd_lat.pct().count == 0 {
        bail!(
            "the probe saw no command (run: {}): {}",
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
    }
    Ok(EndToEnd {
        sensor_to_command: cmd_lat.pct(),
        state_to_model_command: model_lat.pct(),
        controller_compute: compute,
        controller_wake: wake,
        sample_age_at_tick: age.pct(),
        ticks_stale: ticks_stale(&log),
        completed,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn reads_the_stale_count_from_the_controller_log() {
        let log = "… INFO controller: Finished after 5031 cycles (30 stale), 1 deadline misses";
        assert_eq!(super::ticks_stale(log), Some((5031, 30)));
        assert_eq!(super::ticks_stale("no summary"), None);
    }
}

//! Section 2: 1 kHz wake-up latency of the controller's loop (`clock_nanosleep(TIMER_ABSTIME)`
//! with the controller's realtime request: SCHED_FIFO 80, mlockall, 1 ns timer slack) in its
//! own process, against `cyclictest` (Debian rt-tests) with the same period, priority and core,
//! idle and with a busy loop on the other core.

use crate::stats::{Lat, Pct};
use anyhow::{bail, Context};
use shared::params::CONTROL_PERIOD_NS;
use shared::realtime::{self, RealtimeRequest};
use shared::time::{monotonic_ns, sleep_until_ns};
use std::process::{Child, Command, Stdio};

/// Priority of the controller (docs/operations.md, supervisor defaults) and of cyclictest here.
pub const PRIORITY: i32 = 80;

/// Output of the loop child: percentiles and the guarantees it did not get.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct LoopResult {
    /// Wake-up latency, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// 99.9th percentile, µs.
    pub p999: f64,
    /// Maximum, µs.
    pub max: f64,
    /// Cycles.
    pub count: u64,
    /// What realtime::apply could not get.
    pub missing: Vec<String>,
}

/// The child: `cycles` wake-ups at 1 kHz on `cpu`, result as one JSON line.
pub fn run_loop(cycles: u64, cpu: usize, dma_zero: bool) -> anyhow::Result<()> {
    // What cyclictest does by default: while the file stays open, the CPUs stay out of idle
    // states with an exit latency above 0 µs (on this VM: the guest polls instead of halting).
    let _dma = if dma_zero {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/cpu_dma_latency")
            .context("/dev/cpu_dma_latency")?;
        std::io::Write::write_all(&mut f, &0i32.to_ne_bytes())?;
        Some(f)
    } else {
        None
    };
    let report = realtime::apply(&RealtimeRequest {
        fifo_priority: Some(PRIORITY),
        cpu: Some(cpu),
        lock_memory: true,
    });
    let mut lat = Lat::new();
    let mut due = monotonic_ns() + CONTROL_PERIOD_NS;
    for _ in 0..cycles {
        sleep_until_ns(due);
        let woke = monotonic_ns();
        lat.record(woke.saturating_sub(due));
        due += CONTROL_PERIOD_NS;
        // As the controller does after a late wake-up: the next due time stays on the grid.
        while due <= monotonic_ns() {
            due += CONTROL_PERIOD_NS;
        }
    }
    let p = lat.pct();
    let r = LoopResult {
        p50: p.p50,
        p99: p.p99,
        p999: p.p999,
        max: p.max,
        count: p.count,
        missing: report.missing(),
    };
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}

/// The child that loads a core: spins until killed.
pub fn spin(cpu: usize) -> ! {
    let _ = crate::exchange::pin(cpu);
    let mut x: u64 = 1;
    loop {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        std::hint::black_box(x);
    }
}

/// Starts the busy loop on `cpu`.
pub fn start_load(cpu: usize) -> anyhow::Result<Child> {
    Command::new(std::env::current_exe()?)
        .args(["--spin", "--cpu", &cpu.to_string()])
        .stdout(Stdio::null())
        .spawn()
        .context("spawning the load")
}

/// Our loop in a child process.
pub fn ours(cycles: u64, cpu: usize, dma_zero: bool) -> anyhow::Result<(Pct, Vec<String>)> {
    let mut cmd = Command::new(std::env::current_exe()?);
    cmd.args([
        "--wake-loop",
        &cycles.to_string(),
        "--cpu",
        &cpu.to_string(),
    ]);
    if dma_zero {
        cmd.arg("--dma-zero");
    }
    let o = cmd.output()?;
    if !o.status.success() {
        bail!("wake loop: {}", String::from_utf8_lossy(&o.stderr));
    }
    let r: LoopResult = serde_json::from_slice(&o.stdout)?;
    Ok((
        Pct {
            count: r.count,
            p50: r.p50,
            p99: r.p99,
            p999: r.p999,
            max: r.max,
        },
        r.missing,
    ))
}

/// Where cyclictest is, if installed.
pub fn cyclictest_path() -> Option<std::path::PathBuf> {
    [
        "/usr/bin/cyclictest",
        "/usr/sbin/cyclictest",
        "/usr/local/bin/cyclictest",
    ]
    .iter()
    .map(std::path::PathBuf::from)
    .find(|p| p.is_file())
}

/// Installs rt-tests with apt-get (sudo only if not root); `Err` says why it could not.
pub fn install_cyclictest() -> Result<std::path::PathBuf, String> {
    if let Some(p) = cyclictest_path() {
        return Ok(p);
    }
    // SAFETY: geteuid has no preconditions and cannot fail.
    let root = unsafe { libc::geteuid() } == 0;
    let mut cmd = if root {
        Command::new("apt-get")
    } else {
        let mut c = Command::new("sudo");
        c.args(["-n", "apt-get"]);
        c
    };
    let o = cmd
        .args(["install", "-y", "rt-tests"])
        .env("DEBIAN_FRONTEND", "noninteractive")
        .output()
        .map_err(|e| format!("apt-get could not run: {e}"))?;
    cyclictest_path().ok_or_else(|| {
        let err = String::from_utf8_lossy(&o.stderr);
        format!(
            "apt-get install rt-tests failed: {}",
            err.lines().last().unwrap_or("")
        )
    })
}

/// cyclictest with our period, priority and core; its histogram (1 µs buckets) into percentiles.
pub fn cyclictest(
    bin: &std::path::Path,
    cycles: u64,
    cpu: usize,
    laptop: bool,
) -> anyhow::Result<Pct> {
    let dir = tempfile::tempdir()?;
    let hist = dir.path().join("hist");
    let mut cmd = Command::new(bin);
    if laptop {
        cmd.arg("--laptop");
    }
    let o = cmd
        .args(["-q", "-m", "-t", "1", "-i", "1000", "-h", "20000"])
        .args(["-p", &PRIORITY.to_string(), "-a", &cpu.to_string()])
        .args(["-l", &cycles.to_string()])
        .arg(format!("--histfile={}", hist.display()))
        .output()?;
    if !o.status.success() {
        bail!("cyclictest: {}", String::from_utf8_lossy(&o.stderr));
    }
    let text = std::fs::read_to_string(&hist)?;
    parse_histogram(&text)
}

/// Parses cyclictest's `--histfile`: `USEC COUNT` lines, then `# Max Latencies:` and
/// `# Histogram Overflows:` (overflows are counted at the maximum).
pub fn parse_histogram(text: &str) -> anyhow::Result<Pct> {
    let mut lat = Lat::new();
    let (mut max_us, mut overflows) = (0u64, 0u64);
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max_us = rest.split_whitespace().next().unwrap_or("0").parse()?;
        } else if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest.split_whitespace().next().unwrap_or("0").parse()?;
        } else if !line.starts_with('#') && !line.is_empty() {
            let mut it = line.split_whitespace();
            let (Some(us), Some(n)) = (it.next(), it.next()) else {
                continue;
            };
            let (us, n): (u64, u64) = (us.parse()?, n.parse()?);
            if n > 0 {
                // A bucket holds latencies in [us, us + 1) µs: record its middle.
                lat.record_n(us * 1000 + 500, n);
            }
        }
    }
    if overflows > 0 {
        lat.record_n(max_us * 1000, overflows);
    }
    let mut p = lat.pct();
    if p.count == 0 {
        bail!("empty cyclictest histogram");
    }
    p.max = p.max.max(max_us as f64);
    Ok(p)
}

#[cfg(test)]
mod tests {
    #[test]
    fn parses_a_cyclictest_histogram() {
        let text = "# Histogram\n000002 000090\n000003 000009\n000050 000001\n# Total: 000000100\n# Min Latencies: 00002\n# Avg Latencies: 00002\n# Max Latencies: 00050\n# Histogram Overflows: 00000\n";
        let p = super::parse_histogram(text).unwrap();
        assert_eq!(p.count, 100);
        assert!((p.p50 - 2.5).abs() < 0.01);
        assert!((p.max - 50.5).abs() < 0.1);
    }
}

//! The checks of the conformance suite: pure functions of what the harness recorded, each
//! returning a named [`Check`] with a PASS/FAIL/SKIP line that says what was measured
//! against which bound.

use super::record::{Recording, Segment, Tag, ROBOTS};
use shared::msg::{EventKind, FaultFlags, ProcessKind, SensorSample};
use shared::params::{PlantParams, CONTROL_PERIOD_S};
use std::collections::HashMap;
use std::fmt;

/// How a check ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The driver meets the contract here.
    Pass,
    /// It does not; the detail says how.
    Fail,
    /// Not applicable to this driver (e.g. motion checks of a replay driver).
    Skip,
}

/// One named check.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// Its name, as printed.
    pub name: &'static str,
    /// The verdict.
    pub outcome: Outcome,
    /// What was measured, against which bound.
    pub detail: String,
}

impl Check {
    pub(crate) fn new(name: &'static str, outcome: Outcome, detail: impl Into<String>) -> Self {
        Self {
            name,
            outcome,
            detail: detail.into(),
        }
    }
}

impl fmt::Display for Check {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = match self.outcome {
            Outcome::Pass => "PASS",
            Outcome::Fail => "FAIL",
            Outcome::Skip => "SKIP",
        };
        write!(f, "  {o}  {:<16} {}", self.name, self.detail)
    }
}

/// The bounds the checks use (docs/hardware.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// A sample must follow the command it answers within this, ns (one cycle).
    pub answer_ns: u64,
    /// Fraction of answers allowed to be later (a VM's scheduler tail).
    pub late_fraction: f64,
    /// The driver's watchdog time, ns; the trip must be seen within it plus `watchdog_tol_ns`.
    pub watchdog_ns: u64,
    /// Tolerance on the watchdog bound, ns.
    pub watchdog_tol_ns: u64,
    /// Measured / modelled displacement of a probe pulse must lie in [1/x, x].
    pub units_ratio: f64,
    /// Over-limit motion may exceed at-limit motion by at most this factor.
    pub limit_ratio: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Self {
            answer_ns: 1_000_000,
            late_fraction: 0.02,
            watchdog_ns: 5_000_000,
            watchdog_tol_ns: 2_000_000,
            units_ratio: 4.0,
            limit_ratio: 1.25,
        }
    }
}

const ROBOT: [&str; 2] = ["master", "slave"];

fn theta(s: &SensorSample, robot: usize, joint: usize) -> f64 {
    if robot == 0 {
        s.master_theta_rad[joint]
    } else {
        s.slave_theta_rad[joint]
    }
}

fn by_cycle(rec: &Recording) -> HashMap<u64, &SensorSample> {
    let mut m = HashMap::new();
    for r in &rec.samples {
        m.entry(r.sample.cycle).or_insert(&r.sample);
    }
    m
}

fn percentile(sorted: &[i64], p: f64) -> i64 {
    if sorted.is_empty() {
        return 0;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Timing: every sample answers the previous command within one cycle, stamped with
/// CLOCK_MONOTONIC at the read (after the command was sent, before it was received).
pub fn timing(rec: &Recording, b: &Bounds) -> Check {
    let name = "timing";
    let samples = by_cycle(rec);
    let mut latencies = Vec::with_capacity(rec.commands.len());
    let mut late = 0usize;
    let mut missing = 0usize;
    for c in &rec.commands {
        match samples.get(&(c.cycle + 1)) {
            Some(s) if s.flags & SensorSample::FLAG_WATCHDOG_TRIPPED == 0 => {
                let l = s.timestamp_ns as i64 - c.sent_ns as i64;
                if l > b.answer_ns as i64 {
                    late += 1;
                }
                latencies.push(l);
            }
            Some(_) => {}
            None if c.cycle < rec.last_cycle() => missing += 1,
            None => {}
        }
    }
    let mut bad_stamp = None;
    let mut prev_ts = 0u64;
    for r in &rec.samples {
        let ts = r.sample.timestamp_ns;
        if ts < rec.spawned_ns || ts > r.received_ns || (prev_ts != 0 && ts <= prev_ts) {
            bad_stamp.get_or_insert((r.sample.cycle, ts, r.received_ns));
        }
        prev_ts = prev_ts.max(ts);
    }
    if latencies.len() < 100 {
        return Check::new(
            name,
            Outcome::Fail,
            format!(
                "only {} of {} commands were answered by a sample (at least 100 needed)",
                latencies.len(),
                rec.commands.len()
            ),
        );
    }
    latencies.sort_unstable();
    let us = |ns: i64| ns as f64 / 1e3;
    let n = latencies.len();
    let frac = (late + missing) as f64 / (n + missing) as f64;
    let stats = format!(
        "{n} answers: command → next sample p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; {} later than {:.1} ms, {missing} never came ({:.2} %, bound {:.1} %)",
        us(percentile(&latencies, 0.5)),
        us(percentile(&latencies, 0.99)),
        us(*latencies.last().unwrap_or(&0)),
        late,
        b.answer_ns as f64 / 1e6,
        100.0 * frac,
        100.0 * b.late_fraction
    );
    if let Some((cycle, ts, recv)) = bad_stamp {
        return Check::new(
            name,
            Outcome::Fail,
            format!(
                "cycle {cycle}: timestamp {ts} ns is not CLOCK_MONOTONIC at the read (must increase and lie between the driver's start and the receipt at {recv} ns); {stats}"
            ),
        );
    }
    if frac > b.late_fraction {
        return Check::new(
            name,
            Outcome::Fail,
            format!("too many late answers: {stats}"),
        );
    }
    Check::new(
        name,
        Outcome::Pass,
        format!("{stats}; timestamps CLOCK_MONOTONIC"),
    )
}

/// Cycle counters: the first sample is cycle 0 and each next one is the previous + 1. A gap
/// right after the suite itself stalled (the 4-deep buffer may have overwritten samples) is
/// excused and counted.
pub fn cycle_counters(rec: &Recording) -> Check {
    let name = "cycle counters";
    let Some(first) = rec.samples.first() else {
        return Check::new(name, Outcome::Fail, "no sample arrived");
    };
    let mut problems = Vec::new();
    if first.sample.cycle != 0 {
        problems.push(format!(
            "first sample is cycle {}, not 0",
            first.sample.cycle
        ));
    }
    let (mut gaps, mut repeats, mut excused) = (0usize, 0usize, 0usize);
    for w in rec.samples.windows(2) {
        let (a, b) = (w[0].sample.cycle, w[1].sample.cycle);
        if b == a + 1 {
            continue;
        }
        if b > a + 1 && w[1].after_stall {
            excused += 1;
            continue;
        }
        if b > a {
            gaps += 1;
            if problems.len() < 3 {
                problems.push(format!("gap {a} → {b}"));
            }
        } else {
            repeats += 1;
            if problems.len() < 3 {
                problems.push(format!("repeat or reorder {a} → {b}"));
            }
        }
    }
    let n = rec.samples.len();
    let last = rec.last_cycle();
    if problems.is_empty() {
        Check::new(
            name,
            Outcome::Pass,
            format!("{n} samples, cycles 0..={last} without gaps or repeats ({excused} gaps excused: the suite itself stalled)"),
        )
    } else {
        Check::new(
            name,
            Outcome::Fail,
            format!(
                "{gaps} gaps, {repeats} repeats in {n} samples: {}",
                problems.join("; ")
            ),
        )
    }
}

/// Displacement of `robot`/`joint` over a recorded segment, rad (None if samples are missing).
fn displacement(
    samples: &HashMap<u64, &SensorSample>,
    seg: &Segment,
    robot: usize,
    joint: usize,
) -> Option<f64> {
    let start = seg.start_cycle?;
    let a = samples.get(&start)?;
    let b = samples.get(&(start + seg.cycles))?;
    Some(theta(b, robot, joint) - theta(a, robot, joint))
}

/// Units and signs: a positive torque τ on each joint for t moves that joint's angle up by
/// about ½·(τ/J)·t² (J from Table I, gravity compensated by the suite, friction ignored):
/// the sign must be positive and the size within [1/x, x] of the model; the other robot
/// must move less than a quarter of it (robots not swapped).
pub fn units_and_signs(rec: &Recording, b: &Bounds, open_loop: bool) -> Check {
    let name = "units and signs";
    if open_loop {
        return Check::new(
            name,
            Outcome::Skip,
            "open-loop driver (recorded data): torques do not move it",
        );
    }
    let samples = by_cycle(rec);
    let plant = PlantParams::TABLE_I;
    let mut fails = Vec::new();
    let mut ratios = Vec::new();
    for seg in &rec.script {
        let Tag::Sign { robot, joint } = seg.tag else {
            continue;
        };
        let t = seg.cycles as f64 * CONTROL_PERIOD_S;
        let model = 0.5 * seg.offset_nm / plant.inertia_kgm2[joint] * t * t;
        let what = format!("{} joint {}", ROBOT[robot], joint + 1);
        let Some(d) = displacement(&samples, seg, robot, joint) else {
            fails.push(format!("{what}: not measured (samples missing)"));
            continue;
        };
        let other = (0..3)
            .filter_map(|j| displacement(&samples, seg, 1 - robot, j))
            .fold(0.0f64, |m, x| m.max(x.abs()));
        let ratio = d / model;
        let pulse = format!(
            "+{:.3} N·m for {:.0} ms moved it {d:+.2e} rad (model {model:+.2e} rad)",
            seg.offset_nm,
            t * 1e3
        );
        if d <= 0.0 {
            fails.push(format!("{what}: {pulse}: inverted sign or no motion"));
        } else if !(1.0 / b.units_ratio..=b.units_ratio).contains(&ratio) {
            fails.push(format!(
                "{what}: {pulse}: ×{ratio:.2} of the model, outside [1/{x}, {x}] (units?)",
                x = b.units_ratio
            ));
        } else if other > 0.25 * d.abs() {
            fails.push(format!(
                "{what}: {pulse}, but the {} moved {other:.2e} rad (robots swapped?)",
                ROBOT[1 - robot]
            ));
        } else {
            ratios.push(ratio);
        }
    }
    if !fails.is_empty() {
        return Check::new(name, Outcome::Fail, fails.join("; "));
    }
    let lo = ratios.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = ratios.iter().cloned().fold(0.0, f64::max);
    Check::new(
        name,
        Outcome::Pass,
        format!(
            "{} joints: a positive torque raised each angle, measured/model ×{lo:.2}…×{hi:.2} (bound [1/{x}, {x}]), other robot still",
            ratios.len(),
            x = b.units_ratio
        ),
    )
}

/// The watchdog: once commands stop, a sample flagged FLAG_WATCHDOG_TRIPPED within the
/// watchdog time (+ tolerance), samples on the driver's own clock meanwhile, a Fault event
/// with HARDWARE_WATCHDOG, and the flag cleared once commands return.
pub fn watchdog(rec: &Recording, b: &Bounds) -> Check {
    let name = "watchdog";
    let Some(silence) = rec.silence else {
        return Check::new(
            name,
            Outcome::Fail,
            "the suite never reached the silent phase",
        );
    };
    let (stop_ns, resume_ns) = (silence.last_command_ns, silence.resumed_ns);
    let during: Vec<&SensorSample> = rec
        .samples
        .iter()
        .map(|r| &r.sample)
        .filter(|s| s.timestamp_ns > stop_ns && s.timestamp_ns < resume_ns)
        .collect();
    let window_ms = (resume_ns - stop_ns) as f64 / 1e6;
    let Some(first) = during
        .iter()
        .find(|s| s.flags & SensorSample::FLAG_WATCHDOG_TRIPPED != 0)
    else {
        return Check::new(
            name,
            Outcome::Fail,
            format!(
                "no sample flagged FLAG_WATCHDOG_TRIPPED in {window_ms:.0} ms without commands ({} samples arrived; a driver must apply zero torque on its own 1 ms clock and say so)",
                during.len()
            ),
        );
    };
    let after = first.timestamp_ns - stop_ns;
    let bound = b.watchdog_ns + b.watchdog_tol_ns;
    let ms = |ns: u64| ns as f64 / 1e6;
    let mut fails = Vec::new();
    if after > bound {
        fails.push(format!(
            "tripped {:.1} ms after the last command, bound {:.1} ms",
            ms(after),
            ms(bound)
        ));
    }
    let own_clock = during
        .iter()
        .filter(|s| s.timestamp_ns >= first.timestamp_ns)
        .count();
    let expected = ((resume_ns - first.timestamp_ns) / 1_000_000) as usize;
    if own_clock * 2 < expected {
        fails.push(format!(
            "only {own_clock} samples in the {expected} ms after the trip (own 1 ms clock expected)"
        ));
    }
    let event = rec.events.iter().any(|e| {
        e.kind == EventKind::Fault as u32
            && e.source == ProcessKind::Hardware as u32
            && FaultFlags::from_bits(e.code).contains(FaultFlags::HARDWARE_WATCHDOG)
    });
    if !event {
        fails.push("no Fault event with HARDWARE_WATCHDOG on bilateral/events".into());
    }
    let cleared = rec
        .samples
        .iter()
        .map(|r| &r.sample)
        .filter(|s| s.timestamp_ns > resume_ns)
        .position(|s| s.flags & SensorSample::FLAG_WATCHDOG_TRIPPED == 0);
    match cleared {
        Some(n) if n <= 10 => {}
        Some(n) => fails.push(format!(
            "the flag cleared only {n} samples after commands resumed"
        )),
        None => fails.push("the flag never cleared after commands resumed".into()),
    }
    if fails.is_empty() {
        Check::new(
            name,
            Outcome::Pass,
            format!(
                "tripped {:.1} ms after the last command (bound {:.1} + {:.1} ms), {own_clock} samples at zero torque on its own clock, Fault event reported, cleared {} samples after commands resumed",
                ms(after),
                ms(b.watchdog_ns),
                ms(b.watchdog_tol_ns),
                cleared.unwrap_or(0)
            ),
        )
    } else {
        Check::new(name, Outcome::Fail, fails.join("; "))
    }
}

/// Torque limits: under a command of 3× the limit joint 1 moves no more than under the
/// limit itself (×`limit_ratio`), and the samples after over-limit commands carry
/// FLAG_TORQUE_SATURATED. Open-loop drivers: the flag alone.
pub fn limits(rec: &Recording, b: &Bounds, open_loop: bool) -> Check {
    let name = "torque limits";
    let samples = by_cycle(rec);
    let mut fails = Vec::new();
    let mut notes = Vec::new();
    for (robot, robot_name) in ROBOT.iter().enumerate().take(ROBOTS) {
        let find = |over: bool| {
            rec.script
                .iter()
                .find(|s| s.tag == Tag::Limit { robot, over })
        };
        let (Some(at), Some(beyond)) = (find(false), find(true)) else {
            continue;
        };
        let what = format!("{robot_name} joint 1");
        let flagged = beyond.start_cycle.is_some_and(|c0| {
            (c0 + 1..=c0 + beyond.cycles).any(|c| {
                samples
                    .get(&c)
                    .is_some_and(|s| s.flags & SensorSample::FLAG_TORQUE_SATURATED != 0)
            })
        });
        if !flagged {
            fails.push(format!(
                "{what}: no FLAG_TORQUE_SATURATED after commands of {:.2} N·m (limit {:.2})",
                beyond.offset_nm, at.offset_nm
            ));
        }
        if open_loop {
            continue;
        }
        match (
            displacement(&samples, at, robot, 0),
            displacement(&samples, beyond, robot, 0),
        ) {
            (Some(d_at), Some(d_beyond)) => {
                let ratio = d_beyond.abs() / d_at.abs().max(1e-9);
                let line = format!(
                    "{what}: {:.2} N·m moved it {:.2e} rad, {:.2} N·m {:.2e} rad (×{ratio:.2}, bound ×{})",
                    at.offset_nm,
                    d_at.abs(),
                    beyond.offset_nm,
                    d_beyond.abs(),
                    b.limit_ratio
                );
                if ratio > b.limit_ratio {
                    fails.push(format!("{line}: not clamped"));
                } else {
                    notes.push(line);
                }
            }
            _ => fails.push(format!("{what}: not measured (samples missing)")),
        }
    }
    if !fails.is_empty() {
        Check::new(name, Outcome::Fail, fails.join("; "))
    } else if open_loop {
        Check::new(
            name,
            Outcome::Pass,
            "over-limit commands flagged FLAG_TORQUE_SATURATED (open loop: motion not measured)",
        )
    } else {
        Check::new(
            name,
            Outcome::Pass,
            format!("{}; saturation flagged", notes.join("; ")),
        )
    }
}

//! Realtime phase lead: the kit reads the encoders just before the controller's next tick
//! (the tick comes with each command), so the controller steps on a fresh sample, and catches
//! the command by spinning instead of sleeping on the event. The test thread plays a
//! timer-driven controller over real iceoryx2 ports, as `bilateral-controller` does: tick
//! every 1 ms, step the newest sample, publish the command with its tick, notify.
//!
//! The assertions are on medians with wide margins (the phase, not the machine's speed):
//! with the default lead a sample is well under half a period old at its tick; without a
//! lead it is most of a period old.

use driver_kit::{Applied, Device, DeviceError, DriverOptions, Encoders, Torques};
use shared::clock::ClockMode;
use shared::ipc::{self, Delivery, Topic};
use shared::msg::{MotorCommand, SensorSample};
use shared::params::CONTROL_PERIOD_NS;
use shared::time::{monotonic_ns, sleep_until_ns};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

const CYCLES: u64 = 1500;

/// Stamps when each command was written, for the command-leg latency.
struct Fake {
    cycle: u64,
    written_ns: Arc<Vec<AtomicU64>>,
}

impl Device for Fake {
    fn name(&self) -> &'static str {
        "fake"
    }
    fn read_encoders(&mut self) -> Result<Encoders, DeviceError> {
        self.cycle += 1;
        Ok(Encoders {
            master_rad: [0.0, 0.3, 0.2],
            slave_rad: [0.0, 0.3, 0.2],
        })
    }
    fn is_finished(&self) -> bool {
        self.cycle >= CYCLES
    }
    fn write_torques(&mut self, _: &Torques) -> Result<Applied, DeviceError> {
        if let Some(w) = self.written_ns.get(self.cycle as usize - 1) {
            w.store(monotonic_ns(), Ordering::Relaxed);
        }
        Ok(Applied::default())
    }
}

struct Measured {
    /// Tick − sensor timestamp of every stepped sample, ns (negative: read after the tick).
    ages_ns: Vec<i64>,
    /// Command published → written by the kit, ns.
    command_leg_ns: Vec<u64>,
    stale_ticks: u64,
}

fn median<T: Ord + Copy>(v: &[T]) -> T {
    let mut s = v.to_vec();
    s.sort_unstable();
    s[s.len() / 2]
}

fn run(phase_lead_ns: u64) -> Measured {
    let prefix = format!("bl_kit_phase_{}_{phase_lead_ns}_", std::process::id());
    let node = ipc::node("controller", &prefix).unwrap();
    let sensor = SensorSample::subscriber(&node).unwrap();
    let command = MotorCommand::publisher(&node, Delivery::NeverBlock).unwrap();
    let ready = ipc::notifier(&node, shared::topics::COMMAND_READY).unwrap();
    let mut opts = DriverOptions::new(ClockMode::Realtime, prefix.clone());
    opts.realtime.lock_memory = false;
    opts.phase_lead_ns = phase_lead_ns;
    // A loaded CI machine may deschedule a thread for milliseconds: not what this is about.
    opts.watchdog_ns = 1_000_000_000;
    let written_ns: Arc<Vec<AtomicU64>> =
        Arc::new((0..CYCLES).map(|_| AtomicU64::new(0)).collect());
    let written = written_ns.clone();
    let kit = std::thread::spawn(move || {
        let mut fake = Fake {
            cycle: 0,
            written_ns: written,
        };
        driver_kit::run(&mut fake, &opts).expect("the kit runs")
    });
    let mut published_ns = vec![0u64; CYCLES as usize];
    let mut m = Measured {
        ages_ns: Vec::new(),
        command_leg_ns: Vec::new(),
        stale_ticks: 0,
    };
    // The first sample starts the clock, as in the controller.
    let first = loop {
        if let Some(s) = ipc::receive(&sensor) {
            break s;
        }
        std::hint::spin_loop();
    };
    let mut pending = Some(first);
    let mut due = monotonic_ns();
    loop {
        let mut newest = pending.take();
        while let Some(s) = ipc::receive(&sensor) {
            newest = Some(s);
        }
        let Some(s) = newest else {
            m.stale_ticks += 1;
            due += CONTROL_PERIOD_NS;
            sleep_until_ns(due);
            continue;
        };
        m.ages_ns.push(due as i64 - s.timestamp_ns as i64);
        let c = MotorCommand {
            cycle: s.cycle,
            sensor_timestamp_ns: s.timestamp_ns,
            tick_ns_low32: MotorCommand::tick_low32(due),
            ..MotorCommand::default()
        };
        published_ns[s.cycle as usize] = monotonic_ns();
        assert!(ipc::send(&command, c));
        let _ = ready.notify();
        if s.flags & SensorSample::FLAG_LAST != 0 {
            break;
        }
        due += CONTROL_PERIOD_NS;
        let now = monotonic_ns();
        if now > due + CONTROL_PERIOD_NS {
            due += (now - due) / CONTROL_PERIOD_NS * CONTROL_PERIOD_NS;
        }
        sleep_until_ns(due);
    }
    let summary = kit.join().unwrap();
    assert_eq!(summary.cycles, CYCLES);
    for (p, w) in published_ns.iter().zip(written_ns.iter()) {
        let w = w.load(Ordering::Relaxed);
        if *p > 0 && w >= *p {
            m.command_leg_ns.push(w - p);
        }
    }
    // Our own node first: a prefix's files are removed only once no node of it lives.
    drop((sensor, command, ready, node));
    let _ = ipc::remove_run_files(&prefix);
    m
}

#[test]
fn the_default_lead_reads_just_before_the_tick_and_catches_the_command_spinning() {
    let phased = run(driver_kit::DEFAULT_PHASE_LEAD_NS);
    let unphased = run(0);
    let (age, age0) = (median(&phased.ages_ns), median(&unphased.ages_ns));
    eprintln!(
        "median sample age at its tick: {} µs phased, {} µs unphased; command leg median {} / {} µs; stale ticks {} / {}",
        age / 1000,
        age0 / 1000,
        median(&phased.command_leg_ns) / 1000,
        median(&unphased.command_leg_ns) / 1000,
        phased.stale_ticks,
        unphased.stale_ticks
    );
    // Phased: read about `lead` before the tick (minus the kit's own wake-up).
    assert!(
        age > 0 && age <= driver_kit::DEFAULT_PHASE_LEAD_NS as i64,
        "phased median age {age} ns"
    );
    // Unphased: read right after the previous command, most of a period before the tick.
    assert!(
        age0 > (CONTROL_PERIOD_NS / 2) as i64,
        "unphased median age {age0} ns"
    );
    // Most of the phased ticks found their sample. How many missed it is the machine's wake-up
    // tail against the 200 µs lead, not the phase: 10–17 % for these two unprivileged threads
    // on a 2-core VM (printed above), 0.4 % for the deployed processes in the bench's
    // sample-age row. A majority is what the phase itself must give.
    assert!(
        phased.stale_ticks < CYCLES / 2,
        "{} stale ticks of {CYCLES}",
        phased.stale_ticks
    );
    assert!(phased.command_leg_ns.len() as u64 > CYCLES / 2);
}

//! The kit's 1 ms path allocates nothing after start-up: the kit runs a fake device on its own
//! thread, the counting global allocator the controller's test uses too (`alloc_count`)
//! counts that thread's allocations once the loop is warm,
//! and the test thread plays the controller over real iceoryx2 ports, in both clock modes (and
//! realtime with the phase lead: commands carry their tick, the kit sleeps and spins).

use driver_kit::{Applied, Device, DeviceError, DriverOptions, Encoders, Torques};
use shared::clock::ClockMode;
use shared::ipc::{self, Delivery, HandoffReader, HandoffWriter, Topic};
use shared::msg::{MotorCommand, SensorSample};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

const WARM_UP: u64 = 200;
const CYCLES: u64 = 3000;

/// Counts its kit thread's allocations from cycle `WARM_UP` to the end of the loop.
struct Fake {
    cycle: u64,
    counting: bool,
    publishes_counted: u64,
    allocations: u64,
}

impl Device for Fake {
    fn name(&self) -> &'static str {
        "fake"
    }
    fn read_encoders(&mut self) -> Result<Encoders, DeviceError> {
        if self.cycle == WARM_UP {
            self.counting = true;
            alloc_count::watch_this_thread(true);
            alloc_count::open();
        }
        self.cycle += 1;
        let q = [0.001 * self.cycle as f64, 0.3, 0.2];
        Ok(Encoders {
            master_rad: q,
            slave_rad: q,
        })
    }
    fn is_finished(&self) -> bool {
        self.cycle >= CYCLES
    }
    fn published(&mut self, _: &SensorSample) {
        if self.counting {
            self.publishes_counted += 1;
        }
    }
    fn write_torques(&mut self, _: &Torques) -> Result<Applied, DeviceError> {
        Ok(Applied::default())
    }
    fn disable(&mut self) -> Result<(), DeviceError> {
        if self.counting {
            self.allocations = alloc_count::close();
            alloc_count::watch_this_thread(false);
            self.counting = false;
        }
        Ok(())
    }
}

fn run_once(clock: ClockMode, phased: bool) -> (u64, u64) {
    let prefix = format!("bl_kit_noalloc_{}_{clock}_{phased}_", std::process::id());
    let node = ipc::node("controller", &prefix).unwrap();
    let sensor = SensorSample::subscriber(&node).unwrap();
    let command = MotorCommand::publisher(&node, Delivery::NeverBlock).unwrap();
    // Lockstep passes the sample and the command through the handoff instead.
    let handoff = (clock == ClockMode::Lockstep).then(|| {
        (
            HandoffReader::<SensorSample>::open(&node).unwrap(),
            HandoffWriter::<MotorCommand>::open(&node).unwrap(),
        )
    });
    let ready = ipc::notifier(&node, shared::topics::COMMAND_READY).unwrap();
    let mut opts = DriverOptions::new(clock, prefix.clone());
    opts.realtime.lock_memory = false;
    // A loaded CI machine may deschedule the test thread for milliseconds: the watchdog
    // (and its log line) is not what this test is about.
    opts.watchdog_ns = 1_000_000_000;
    let kit = std::thread::spawn(move || {
        let mut fake = Fake {
            cycle: 0,
            counting: false,
            publishes_counted: 0,
            allocations: 0,
        };
        let summary = driver_kit::run(&mut fake, &opts).expect("the kit runs");
        assert_eq!(summary.cycles, CYCLES);
        assert_eq!(summary.watchdog_trips, 0, "the test answered every sample");
        (fake.allocations, fake.publishes_counted)
    });
    let mut answered = 0;
    // Every command is over the limit on one joint: the clamp path runs too.
    loop {
        let received = match &handoff {
            Some((sensor, _)) => sensor.take(),
            None => ipc::receive(&sensor),
        };
        let Some(s) = received else {
            std::hint::spin_loop();
            continue;
        };
        let c = MotorCommand {
            cycle: s.cycle,
            master_torque_nm: [1.0, 0.0, 0.0],
            tick_ns_low32: if phased {
                MotorCommand::tick_low32(shared::time::monotonic_ns())
            } else {
                0
            },
            ..MotorCommand::default()
        };
        match &handoff {
            Some((_, command)) => command.write(c),
            None => assert!(ipc::send(&command, c)),
        }
        let _ = ready.notify();
        answered += 1;
        if s.flags & SensorSample::FLAG_LAST != 0 {
            break;
        }
    }
    assert_eq!(answered, CYCLES);
    let counts = kit.join().unwrap();
    // Our own node first: a prefix's files are removed only once no node of it lives.
    drop((sensor, command, handoff, ready, node));
    let _ = ipc::remove_run_files(&prefix);
    counts
}

// One test function: the window is global.
#[test]
fn the_hardware_loop_allocates_nothing() {
    for (clock, phased) in [
        (ClockMode::Lockstep, false),
        (ClockMode::Realtime, false),
        (ClockMode::Realtime, true),
    ] {
        let (n, publishes) = run_once(clock, phased);
        assert!(publishes >= CYCLES - WARM_UP - 1, "{clock}: {publishes}");
        // iceoryx2 0.10 heap-allocates one handle per loaned sample (see the controller's
        // no_alloc test): exactly one per published sensor sample, none of the kit's. In
        // lockstep the sample goes through the handoff (a blackboard entry): nothing at all.
        let expected = match clock {
            ClockMode::Lockstep => 0,
            ClockMode::Realtime => publishes,
        };
        assert_eq!(
            n, expected,
            "{clock}: the loop allocated beyond iceoryx2's per-loan handle"
        );
    }
}

//! The 1 ms path allocates nothing after start-up. One counting global allocator
//! (`alloc_count`, the driver kit's test uses the same) watches the pure controller step, then
//! the real loop: `rt::run` on its own thread over real iceoryx2 ports, while this thread plays
//! the hardware and the recorder.

mod common;

use common::Pair;
use controller::core::{AutonomousConfig, BilateralController, ControllerConfig};
use controller::io::Ports;
use controller::rt::{self, LoopEnd, LoopOptions, MissAction, MissPolicy};
use shared::clock::ClockMode;
use shared::ipc::{self, Delivery, HandoffReader, HandoffWriter, Topic};
use shared::msg::{BilateralState, ModelCommand, MotorCommand, RobotState, SensorSample};
use shared::time::Backoff;
use std::time::Duration;

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

/// Loop cycles before the window opens (connections are established here).
const WARM_UP: u64 = 200;
/// Cycles of the loop run.
const CYCLES: u64 = 3000;
/// The controller's publishes per lockstep cycle: the state (the command goes through the
/// lockstep handoff, a blackboard entry, which allocates nothing).
const PUBLISHES_PER_CYCLE: u64 = 1;

fn options() -> LoopOptions {
    LoopOptions {
        clock: ClockMode::Lockstep,
        first_sample_timeout: Duration::from_secs(10),
        lockstep_hardware_timeout: Duration::from_secs(10),
        realtime_hardware_lost_cycles: 200,
        inject_delay: Duration::ZERO,
        inject_every: 0,
        lockstep_inference_timeout: Duration::from_secs(5),
        miss_policy: MissPolicy {
            action: MissAction::SafeStop,
            run_limit: 50,
        },
    }
}

// One test function: the window is global, so the checks must not run in parallel.
#[test]
fn the_control_path_allocates_nothing() {
    // 1. The pure step, including safe stop and stale handling.
    let mut pair = Pair::new([0.0, 0.3, 0.2]);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    let (_, n) = alloc_count::counted(|| {
        let mut out = ctrl.step(&pair.sample());
        for k in 0..5000u64 {
            pair.step(&out.command, &[0.01, 0.0, 0.0], &[0.0; 3]);
            out = if k % 1000 == 999 {
                ctrl.missed()
            } else {
                ctrl.step(&pair.sample())
            };
        }
        ctrl.request_safe_stop(Default::default());
        for _ in 0..100 {
            pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
            out = ctrl.step(&pair.sample());
        }
    });
    assert_eq!(n, 0, "controller step allocated {n} times");

    // 1a. Teleoperation with the random torque on the slave's reference (its generator steps
    // every cycle).
    let mut pair = Pair::new([0.0, 0.3, 0.2]);
    let config = ControllerConfig {
        perturbation: Some(shared::control::PerturbationConfig {
            rms_nm: 0.002,
            correlation_time_s: 0.2,
            seed: 3,
        }),
        ..ControllerConfig::default()
    };
    let mut ctrl = BilateralController::new(config, &pair.sample());
    let (_, n) = alloc_count::counted(|| {
        let mut out = ctrl.step(&pair.sample());
        for _ in 0..3000u64 {
            pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
            out = ctrl.step(&pair.sample());
        }
    });
    assert_eq!(n, 0, "a perturbed teleoperation step allocated {n} times");

    // 1b. Autonomous mode: model commands taken, interpolated, then one going stale.
    let mut pair = Pair::new([0.0, 0.3, 0.2]);
    let config = ControllerConfig {
        autonomous: Some(AutonomousConfig {
            interpolate: true,
            ..AutonomousConfig::default()
        }),
        ..ControllerConfig::default()
    };
    let mut ctrl = BilateralController::new(config, &pair.sample());
    let (_, n) = alloc_count::counted(|| {
        let mut out = ctrl.step(&pair.sample());
        for k in 0..3000u64 {
            if k % 20 == 0 && k < 2000 {
                let command = ModelCommand {
                    cycle: k,
                    command: RobotState {
                        theta_rad: [0.01 * (k as f64 / 1000.0), 0.3, 0.2],
                        ..Default::default()
                    },
                    ..Default::default()
                };
                ctrl.set_model_command(&command);
            }
            pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
            out = ctrl.step(&pair.sample());
        }
        assert!(
            ctrl.safe_stop().is_some(),
            "the stale command latched safe stop"
        );
    });
    assert_eq!(n, 0, "autonomous step allocated {n} times");

    // 2. What one publish costs. iceoryx2 0.10 heap-allocates one reference-counted handle per
    // loaned sample (upstream issue eclipse-iceoryx/iceoryx2#101: an `Rc` without a custom
    // allocator), a fixed 48-byte block that glibc serves from its lock-free per-thread cache.
    // That is the only allocation on the path: exactly one per publish, none of ours.
    let prefix = format!("bl_noalloc_{}_", std::process::id());
    let hw = ipc::node("hw", &prefix).unwrap();
    let probe = BilateralState::publisher(&hw, Delivery::NeverBlock).unwrap();
    let state_sub = BilateralState::subscriber(&hw).unwrap();
    for _ in 0..10 {
        ipc::send(&probe, BilateralState::default());
        ipc::receive(&state_sub);
    }
    let (_, n) = alloc_count::counted(|| {
        for _ in 0..100 {
            ipc::send(&probe, BilateralState::default());
            ipc::receive(&state_sub);
        }
    });
    assert_eq!(n, 100, "one publish allocated {} times", n as f64 / 100.0);
    drop(probe);

    // 3. The real loop, `rt::run`, on its own watched thread; this thread is the hardware
    // (sensor out, command in) and the recorder (state in), one cycle at a time.
    let sensor_pub = HandoffWriter::<SensorSample>::open(&hw).unwrap();
    let command_sub = HandoffReader::<MotorCommand>::open(&hw).unwrap();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let controller_prefix = prefix.clone();
    let controller = std::thread::spawn(move || {
        let ports = Ports::open(&controller_prefix, ClockMode::Lockstep, false).unwrap();
        ready_tx.send(()).unwrap();
        alloc_count::watch_this_thread(true);
        rt::run(&ports, ControllerConfig::default(), options())
    });
    ready_rx.recv().unwrap();
    let wait = Duration::from_secs(10);
    let mut pair = Pair::new([0.0, 0.3, 0.2]);
    let mut n = None;
    for k in 0..CYCLES {
        if k == WARM_UP {
            // The loop is waiting for sample k: the window opens between two cycles.
            alloc_count::open();
        }
        let mut sample = pair.sample();
        if k == CYCLES - 1 {
            sample.flags |= SensorSample::FLAG_LAST;
        }
        sensor_pub.write(sample);
        let command = Backoff::wait_for(wait, || command_sub.take()).expect("command");
        let state = Backoff::wait_for(wait, || ipc::receive(&state_sub)).expect("state");
        assert_eq!((command.cycle, state.cycle), (k, k));
        if k == CYCLES - 2 {
            // The state is the cycle's last publish: the loop is waiting again.
            n = Some(alloc_count::close());
        }
        pair.step(&command, &[0.0; 3], &[0.0; 3]);
    }
    let report = controller.join().unwrap();
    // Our own node first: a prefix's files are removed only once no node of it lives.
    drop((sensor_pub, command_sub, state_sub, hw));
    let _ = ipc::remove_run_files(&prefix);
    assert_eq!(report.end, LoopEnd::Finished);
    assert_eq!(report.stepped, CYCLES);
    assert_eq!(report.safe_stop, None);
    let n = n.unwrap();
    let cycles = CYCLES - 1 - WARM_UP;
    assert_eq!(
        n,
        cycles * PUBLISHES_PER_CYCLE,
        "rt::run allocated beyond iceoryx2's per-loan handle over {cycles} cycles"
    );
}

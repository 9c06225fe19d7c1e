//! The 1 ms path allocates nothing after start-up: a counting global allocator watches the
//! controller step and the real iceoryx2 sensor → step → command/state round trip.

mod common;

use common::Pair;
use controller::core::{AutonomousConfig, BilateralController, ControllerConfig};
use controller::io::Ports;
use shared::clock::ClockMode;
use shared::ipc::{self, Delivery, Topic};
use shared::msg::{BilateralState, ModelCommand, MotorCommand, RobotState, SensorSample};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn counted<R>(f: impl FnOnce() -> R) -> (R, u64) {
    ALLOCATIONS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let r = f();
    COUNTING.store(false, Ordering::SeqCst);
    (r, ALLOCATIONS.load(Ordering::SeqCst))
}

// One test function: the counter is global, so the two checks must not run in parallel.
#[test]
fn the_control_path_allocates_nothing() {
    // 1. The pure step, including safe stop and stale handling.
    let mut pair = Pair::new([0.0, 0.3, 0.2]);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    let (_, n) = counted(|| {
        let mut out = ctrl.step(&pair.sample());
        for k in 0..5000u64 {
            pair.step(&out.command, &[0.01, 0.0, 0.0], &[0.0; 3]);
            out = if k % 1000 == 999 {
                ctrl.missed()
            } else {
                ctrl.step(&pair.sample())
            };
        }
        ctrl.request_safe_stop(0);
        for _ in 0..100 {
            pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
            out = ctrl.step(&pair.sample());
        }
    });
    assert_eq!(n, 0, "controller step allocated {n} times");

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
    let (_, n) = counted(|| {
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

    // 2. The iceoryx2 ports of the loop, for real, with a hardware and a recorder side.
    let prefix = format!("bl_noalloc_{}_", std::process::id());
    let ports = Ports::open(&prefix, ClockMode::Lockstep, false).unwrap();
    let hw = ipc::node("hw", &prefix).unwrap();
    let sensor_pub = SensorSample::publisher(&hw, Delivery::NeverBlock).unwrap();
    let command_sub = MotorCommand::subscriber(&hw).unwrap();
    let state_sub = BilateralState::subscriber(&hw).unwrap();
    let mut pair = Pair::new([0.0, 0.3, 0.2]);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    let cycle = |pair: &mut Pair, ctrl: &mut BilateralController| {
        assert!(ipc::send(&sensor_pub, pair.sample()));
        let s = ports.next_sensor().expect("sample delivered");
        let out = ctrl.step(&s);
        assert!(ipc::send(&ports.command, out.command));
        let _ = ports.command_ready.notify();
        assert!(ipc::send(&ports.state, out.state));
        let cmd = ipc::receive(&command_sub).expect("command delivered");
        let st = ipc::receive(&state_sub).expect("state delivered");
        assert_eq!(st.cycle, cmd.cycle);
        pair.step(&cmd, &[0.0; 3], &[0.0; 3]);
    };
    for _ in 0..200 {
        cycle(&mut pair, &mut ctrl); // warm-up: connections are established here
    }
    // Receiving and notifying allocate nothing.
    let (_, n) = counted(|| {
        for _ in 0..100 {
            ports.next_sensor();
            ipc::receive(&state_sub);
            let _ = ports.command_ready.notify();
        }
    });
    assert_eq!(n, 0, "receive/notify allocated {n} times");
    // iceoryx2 0.10 heap-allocates one reference-counted handle per loaned sample
    // (upstream issue eclipse-iceoryx/iceoryx2#101: an `Rc` without a custom allocator),
    // a fixed 48-byte block that glibc serves from its lock-free per-thread cache. That is
    // the only allocation on the path: exactly one per publish, none of ours.
    let (_, n) = counted(|| {
        for _ in 0..100 {
            ipc::send(&ports.state, BilateralState::default());
            ipc::receive(&state_sub);
        }
    });
    assert_eq!(n, 100, "one publish allocated {} times", n as f64 / 100.0);
    const PUBLISHES_PER_CYCLE: u64 = 3; // sensor (hardware side), command, state
    let (_, n) = counted(|| {
        for _ in 0..5000 {
            cycle(&mut pair, &mut ctrl);
        }
    });
    assert_eq!(
        n,
        5000 * PUBLISHES_PER_CYCLE,
        "the round trip allocated beyond iceoryx2's per-loan handle"
    );
}

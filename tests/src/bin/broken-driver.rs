//! `broken-driver`: a deliberately non-conforming hardware driver for the conformance suite's
//! own tests. It is hand-rolled (not on the driver kit, which would prevent these faults)
//! over a toy plant (Table I inertia, gravity and friction, no contact) and breaks the
//! contract in the ways `--break LIST` names (default: all of them):
//!
//! - `timing`: every 10th answer comes 2 ms late;
//! - `cycles`: skips a cycle every 250 samples and repeats one every 400;
//! - `sign`: the slave's joint-1 motor is wired backwards;
//! - `watchdog`: no watchdog: when commands stop it waits for them forever, torque held;
//! - `limits`: no torque clamp, no saturation flag;
//! - `shutdown`: ignores SIGTERM.
//!
//! Accepts (and uses) the suite's `--watchdog-ms` and `--max-torque-nm`; ignores `--clock`.

use shared::ipc::{self, Delivery, Topic};
use shared::msg::{ControlEvent, EventKind, FaultFlags, MotorCommand, ProcessKind, SensorSample};
use shared::params::{JointVec, PlantParams};
use shared::process::termination_requested;
use shared::time::monotonic_ns;
use std::time::Duration;

#[derive(Default)]
struct Faults {
    timing: bool,
    cycles: bool,
    sign: bool,
    watchdog: bool,
    limits: bool,
    shutdown: bool,
}

/// One arm of the toy plant: J θ̈ = τ − g(θ) − D θ̇.
#[derive(Clone, Copy)]
struct Arm {
    theta: JointVec,
    dtheta: JointVec,
}

impl Arm {
    fn step(&mut self, tau: &JointVec) {
        let p = PlantParams::TABLE_I;
        let dt = 1e-4;
        for _ in 0..10 {
            let g = p.gravity_torque(&self.theta);
            for j in 0..3 {
                let acc = (tau[j] - g[j] - 2e-3 * self.dtheta[j]) / p.inertia_kgm2[j];
                self.dtheta[j] += acc * dt;
                self.theta[j] += self.dtheta[j] * dt;
            }
        }
    }
}

fn main() -> std::process::ExitCode {
    let mut faults = Faults::default();
    let (mut watchdog_ms, mut limit) = (5.0f64, 0.45f64);
    let mut list = String::from("timing,cycles,sign,watchdog,limits,shutdown");
    let args: Vec<String> = std::env::args().skip(1).collect();
    for pair in args.windows(2) {
        match pair[0].as_str() {
            "--break" => list = pair[1].clone(),
            "--config" => {
                let config = shared::config::SystemConfig::load(std::path::Path::new(&pair[1]));
                watchdog_ms = config.expect("--config").hardware.watchdog_ms;
            }
            "--max-torque-nm" => limit = pair[1].parse().expect("--max-torque-nm"),
            _ => {}
        }
    }
    for f in list.split(',').filter(|f| !f.is_empty()) {
        match f {
            "timing" => faults.timing = true,
            "cycles" => faults.cycles = true,
            "sign" => faults.sign = true,
            "watchdog" => faults.watchdog = true,
            "limits" => faults.limits = true,
            "shutdown" => faults.shutdown = true,
            "none" => {}
            other => panic!("unknown fault {other}"),
        }
    }
    shared::process::install_termination_handler().expect("signal handlers");
    let node = ipc::node("hardware", &ipc::prefix_from_env()).expect("node");
    let sensor = SensorSample::publisher(&node, Delivery::NeverBlock).expect("sensor");
    let command = MotorCommand::subscriber(&node).expect("command");
    let ready = ipc::listener(&node, shared::topics::COMMAND_READY).expect("listener");
    let events = ControlEvent::publisher(&node, Delivery::NeverBlock).expect("events");
    shared::process::notify_ready();

    let start = Arm {
        theta: [0.0, 0.3, 0.2],
        dtheta: [0.0; 3],
    };
    let (mut master, mut slave) = (start, start);
    let (mut cycle, mut tripped, mut saturated) = (0u64, false, false);
    let watchdog_ns = (watchdog_ms * 1e6) as u64;
    let mut repeated = false;
    loop {
        if termination_requested() && !faults.shutdown {
            return std::process::ExitCode::SUCCESS;
        }
        let mut flags = 0;
        if tripped {
            flags |= SensorSample::FLAG_WATCHDOG_TRIPPED;
        }
        if saturated {
            flags |= SensorSample::FLAG_TORQUE_SATURATED;
        }
        let sample = SensorSample {
            cycle,
            timestamp_ns: monotonic_ns(),
            master_theta_rad: master.theta,
            slave_theta_rad: slave.theta,
            flags,
            reserved: 0,
        };
        ipc::send(&sensor, sample);
        let published = monotonic_ns();
        let deadline = published + if tripped { 1_000_000 } else { watchdog_ns };
        let got = loop {
            let mut newest = None;
            while let Some(c) = ipc::receive(&command) {
                newest = Some(c);
            }
            if let Some(c) = newest.filter(|c| c.cycle >= cycle) {
                break Some(c);
            }
            if termination_requested() && !faults.shutdown {
                return std::process::ExitCode::SUCCESS;
            }
            let now = monotonic_ns();
            if now >= deadline && !faults.watchdog {
                break None;
            }
            // Polled: the listener's timed_wait is jiffy-rounded (see the driver kit's ports).
            let _ = ready.try_wait(|_| {});
            std::thread::sleep(Duration::from_micros(100));
        };
        let (tau_m, tau_s) = match got {
            Some(c) => {
                if faults.timing && cycle % 10 == 0 {
                    std::thread::sleep(Duration::from_millis(2));
                }
                tripped = false;
                let (mut tau_m, mut tau_s) = (c.master_torque_nm, c.slave_torque_nm);
                saturated = false;
                if !faults.limits {
                    for t in tau_m.iter_mut().chain(tau_s.iter_mut()) {
                        if t.abs() > limit {
                            saturated = true;
                            *t = t.clamp(-limit, limit);
                        }
                    }
                }
                if faults.sign {
                    tau_s[0] = -tau_s[0];
                }
                (tau_m, tau_s)
            }
            None => {
                if !tripped {
                    let e = ControlEvent::now(
                        EventKind::Fault,
                        ProcessKind::Hardware,
                        cycle,
                        FaultFlags::HARDWARE_WATCHDOG.bits(),
                        0.0,
                    );
                    ipc::send(&events, e);
                }
                tripped = true;
                ([0.0; 3], [0.0; 3])
            }
        };
        master.step(&tau_m);
        slave.step(&tau_s);
        if faults.cycles && cycle % 400 == 399 && !repeated {
            repeated = true; // publish this cycle number once more
            continue;
        }
        repeated = false;
        cycle += if faults.cycles && cycle % 250 == 249 {
            2
        } else {
            1
        };
    }
}

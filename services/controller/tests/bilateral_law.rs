//! The 4ch loop on a model-matched plant: position synchronisation, force mirroring, and the
//! safe stop. Bounds are derived from Table I in each test's comment.

#![allow(clippy::needless_range_loop)] // joint-indexed arrays side by side

mod common;

use common::Pair;
use controller::core::{BilateralController, ControllerConfig};
use shared::msg::{ControlMode, FaultFlags, SensorSample};
use std::f64::consts::PI;

const THETA0: [f64; 3] = [0.0, 0.3, 0.2];

#[test]
fn free_motion_keeps_master_and_slave_synchronised() {
    // Operator torque A·sin(ωt) on master joint 1, slave in free air. With a matched plant the
    // DOB leaves the high-passed push s/(s+g)·τop on the master, and the difference mode obeys
    // J·ë + J·Kd·ė + J·Kp·e = s/(s+g)·τop, so the peak error is
    // A/J · |jω/(jω+g)| / |Kp − ω² + j·Kd·ω|. At A = 0.05 N·m, ω = 2π rad/s: ≈ 0.019 rad.
    // The discrete loop adds a 1 ms delay; allow 30 % over the continuous bound.
    let (a, w, g) = (0.05, 2.0 * PI, 40.0);
    let (j1, kp, kd) = (2.55e-3, 121.0, 22.0);
    let hp = w / (w * w + g * g).sqrt();
    let loop_gain = ((kp - w * w).powi(2) + (kd * w).powi(2)).sqrt();
    let bound = a / j1 * hp / loop_gain;

    let mut pair = Pair::new(THETA0);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    let (mut peak_err, mut peak_motion) = (0.0f64, 0.0f64);
    for k in 0..4000 {
        let out = ctrl.step(&pair.sample());
        let t = k as f64 * 1e-3;
        pair.step(&out.command, &[a * (w * t).sin(), 0.0, 0.0], &[0.0; 3]);
        if k > 2000 {
            peak_err = peak_err.max((pair.master.theta[0] - pair.slave.theta[0]).abs());
            peak_motion = peak_motion.max((pair.slave.theta[0] - THETA0[0]).abs());
        }
    }
    assert!(
        peak_err < 1.3 * bound,
        "sync error {peak_err:.4} rad vs bound {bound:.4}"
    );
    // The slave really moved with the master (the sum mode carries 2J: ≈ A/(2Jω²)·2 ≈ 0.5 rad).
    assert!(peak_motion > 0.2, "slave moved only {peak_motion:.3} rad");
    // Joints 2 and 3 (no push) stay synchronised to quantisation-free precision.
    assert!((pair.master.theta[1] - pair.slave.theta[1]).abs() < 1e-3);
}

#[test]
fn contact_force_is_mirrored_at_the_master() {
    // The slave's joint 2 meets a stiff, damped wall (2 N·m/rad, 0.02 N·m·s/rad) just past its
    // start; the operator
    // pushes the master with a constant 0.06 N·m. In steady state the force channel drives
    // τm + τs → 0 (Kf = 1) while the position channel keeps θm = θs, so the operator feels the
    // wall: τres_m ≈ −τop and τres_s ≈ the wall's reaction, and the push is balanced within 5 %.
    let wall = THETA0[1] + 0.01;
    let (k_wall, c_wall) = (2.0, 0.02);
    let push = 0.06;
    // A hand is not a pure force source: it damps, which settles the contact transient.
    let hand_damping = 0.01;
    let mut pair = Pair::new(THETA0);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    let mut out = ctrl.step(&pair.sample());
    for _ in 0..4000 {
        let pen = pair.slave.theta[1] - wall;
        let reaction = if pen > 0.0 {
            (-k_wall * pen - c_wall * pair.slave.dtheta[1]).min(0.0)
        } else {
            0.0
        };
        let hand = push - hand_damping * pair.master.dtheta[1];
        pair.step(&out.command, &[0.0, hand, 0.0], &[0.0, reaction, 0.0]);
        out = ctrl.step(&pair.sample());
    }
    let tau_m = out.state.master.tau_nm[1];
    let tau_s = out.state.slave.tau_nm[1];
    assert!(
        (tau_m + push).abs() < 0.05 * push,
        "master feels {tau_m:.4}, operator pushes {push}"
    );
    assert!(
        (tau_m + tau_s).abs() < 0.05 * push,
        "τm + τs = {:.5}",
        tau_m + tau_s
    );
    assert!(pair.slave.theta[1] > wall, "slave is pressing on the wall");
    assert!((pair.master.theta[1] - pair.slave.theta[1]).abs() < 2e-3);
}

#[test]
fn robots_at_rest_stay_at_rest() {
    // Gravity is compensated by the DOB (initialised at the modelled gravity): no sag.
    let mut pair = Pair::new(THETA0);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    for _ in 0..2000 {
        let out = ctrl.step(&pair.sample());
        pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
    }
    for j in 0..3 {
        assert!((pair.slave.theta[j] - THETA0[j]).abs() < 1e-3);
        assert!((pair.master.theta[j] - THETA0[j]).abs() < 1e-3);
    }
}

#[test]
fn an_out_of_order_sample_latches_a_safe_stop_that_holds_the_slave() {
    let mut pair = Pair::new(THETA0);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    let mut out = ctrl.step(&pair.sample());
    for _ in 0..100 {
        pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
        out = ctrl.step(&pair.sample());
    }
    let mut old = pair.sample();
    old.cycle -= 5;
    let bad = ctrl.step(&old);
    assert_eq!(bad.entered_safe_stop, Some(FaultFlags::OUT_OF_ORDER));
    assert_eq!(bad.state.mode, ControlMode::SafeStop as u32);
    let hold = pair.slave.theta;
    // Now the operator shoves the master hard: the slave must not follow.
    let mut out = bad;
    for _ in 0..2000 {
        pair.step(&out.command, &[0.08, 0.08, 0.0], &[0.0; 3]);
        out = ctrl.step(&pair.sample());
        assert_eq!(
            out.state.mode,
            ControlMode::SafeStop as u32,
            "safe stop is latched"
        );
    }
    for j in 0..3 {
        assert!(
            (pair.slave.theta[j] - hold[j]).abs() < 0.01,
            "slave held on joint {j}"
        );
    }
    assert!(
        pair.master.theta[0] - THETA0[0] > 0.3,
        "master yields to the hand"
    );
}

#[test]
fn missing_samples_trigger_a_safe_stop_after_the_tolerance() {
    let pair = Pair::new(THETA0);
    let cfg = ControllerConfig::default();
    let mut ctrl = BilateralController::new(cfg, &pair.sample());
    ctrl.step(&pair.sample());
    let tolerance = cfg.limits.max_stale_cycles as u64;
    for _ in 1..=tolerance {
        let out = ctrl.missed();
        assert!(out.entered_safe_stop.is_none());
        assert!(FaultFlags::from_bits(out.state.faults).contains(FaultFlags::STALE_SENSOR));
    }
    let out = ctrl.missed();
    assert_eq!(out.entered_safe_stop, Some(FaultFlags::STALE_SENSOR));
}

/// The deadline-miss policy latches its safe stop between cycles; when the tick after it has
/// no sensor sample (the very preemption that fired the policy), no state is published for
/// it, and the cause must reach the first recorded safe-stop state, or the report cannot say
/// why the trial stopped.
#[test]
fn a_safe_stop_latched_on_a_tick_without_a_sample_names_its_cause_in_the_next_state() {
    let mut pair = Pair::new(THETA0);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    let mut out = ctrl.step(&pair.sample());
    for _ in 0..10 {
        pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
        out = ctrl.step(&pair.sample());
    }
    assert_eq!(
        ctrl.request_safe_stop(FaultFlags::DEADLINE_POLICY),
        Some(FaultFlags::DEADLINE_POLICY)
    );
    let unpublished = ctrl.missed();
    assert_eq!(unpublished.state.mode, ControlMode::SafeStop as u32);
    pair.step(&unpublished.command, &[0.0; 3], &[0.0; 3]);
    let recorded = ctrl.step(&pair.sample());
    assert_eq!(recorded.state.mode, ControlMode::SafeStop as u32);
    let faults = FaultFlags::from_bits(recorded.state.faults);
    assert!(
        faults.contains(FaultFlags::DEADLINE_POLICY),
        "first recorded safe-stop state says {}",
        faults.describe()
    );
    // Reported once: the state after it carries only its own cycle's faults.
    pair.step(&recorded.command, &[0.0; 3], &[0.0; 3]);
    let next = ctrl.step(&pair.sample());
    assert!(!FaultFlags::from_bits(next.state.faults).contains(FaultFlags::DEADLINE_POLICY));
}

#[test]
fn non_finite_angles_never_reach_the_motors() {
    let pair = Pair::new(THETA0);
    let mut ctrl = BilateralController::new(ControllerConfig::default(), &pair.sample());
    ctrl.step(&pair.sample());
    let mut s = pair.sample();
    s.cycle = 1;
    s.slave_theta_rad[1] = f64::NAN;
    let out = ctrl.step(&s);
    assert!(out.entered_safe_stop.is_some());
    assert!(out
        .command
        .slave_torque_nm
        .iter()
        .chain(out.command.master_torque_nm.iter())
        .all(|t| t.is_finite()));
    let mut s2 = pair.sample();
    s2.cycle = 2;
    s2.flags = SensorSample::FLAG_LAST;
    assert!(ctrl
        .step(&s2)
        .command
        .slave_torque_nm
        .iter()
        .all(|t| t.is_finite()));
}

#[test]
fn torques_are_saturated_at_the_safety_limit() {
    let cfg = ControllerConfig::default();
    let pair = Pair::new(THETA0);
    let mut ctrl = BilateralController::new(cfg, &pair.sample());
    ctrl.step(&pair.sample());
    let mut s = pair.sample();
    s.cycle = 1;
    s.master_theta_rad[0] += 1.0; // a huge sudden position error
    let out = ctrl.step(&s);
    assert!(FaultFlags::from_bits(out.state.faults).contains(FaultFlags::TORQUE_LIMITED));
    for j in 0..3 {
        assert!(out.command.slave_torque_nm[j].abs() <= cfg.limits.max_torque_nm[j]);
        assert!(out.command.master_torque_nm[j].abs() <= cfg.limits.max_torque_nm[j]);
    }
}

fn autonomous() -> ControllerConfig {
    ControllerConfig {
        autonomous: Some(controller::core::AutonomousConfig::default()),
        ..ControllerConfig::default()
    }
}

fn model_command(cycle: u64, theta: [f64; 3], tau: [f64; 3]) -> shared::msg::ModelCommand {
    shared::msg::ModelCommand {
        cycle,
        command: shared::msg::RobotState {
            theta_rad: theta,
            dtheta_rad_s: [0.0; 3],
            tau_nm: tau,
        },
        ..Default::default()
    }
}

fn held_sample(cycle: u64, slave: [f64; 3]) -> SensorSample {
    SensorSample {
        cycle,
        timestamp_ns: cycle * 1_000_000,
        master_theta_rad: THETA0,
        slave_theta_rad: slave,
        flags: 0,
        reserved: 0,
    }
}

#[test]
fn a_model_command_the_robot_cannot_follow_latches_a_safe_stop() {
    // Whatever range a model file declares (the inference process checks only that), a
    // position beyond the soft joint limits or a force beyond 1.5× the motor limit (0.6 N·m)
    // is refused by the controller itself.
    let plausible = model_command(0, THETA0, [0.05, -0.1, 0.0]);
    for (what, bad) in [
        ("500 rad", model_command(20, [500.0, 0.3, 0.2], [0.0; 3])),
        (
            "below the lower soft limit",
            model_command(20, [0.0, -0.5, 0.2], [0.0; 3]),
        ),
        ("0.7 N·m", model_command(20, THETA0, [0.0, 0.7, 0.0])),
        ("NaN", model_command(20, [f64::NAN, 0.3, 0.2], [0.0; 3])),
    ] {
        let mut ctrl = BilateralController::new(autonomous(), &held_sample(0, THETA0));
        ctrl.step(&held_sample(0, THETA0));
        assert_eq!(
            ctrl.set_model_command(&plausible),
            None,
            "a plausible command is taken"
        );
        for k in 1..=20 {
            ctrl.step(&held_sample(k, THETA0));
        }
        assert_eq!(
            ctrl.set_model_command(&bad),
            Some(FaultFlags::MODEL_INVALID),
            "{what}"
        );
        let out = ctrl.step(&held_sample(21, THETA0));
        assert_eq!(out.state.mode, ControlMode::SafeStop as u32, "{what}");
    }
}

#[test]
fn a_slave_held_against_its_soft_limit_latches_a_safe_stop_after_a_tenth_of_a_second() {
    // The slave's joint 1 is beyond its upper soft limit (1.0 rad) and stays there (held by
    // something the model drove it into), while the model keeps commanding a plausible pose:
    // the virtual wall pushes, JOINT_LIMIT is raised every cycle, and after 100 cycles in a
    // row the controller stops it — a model holding the robot against its limits must not
    // run on, nor its trial pass as clean.
    let beyond = [1.2, 0.3, 0.2];
    let mut ctrl = BilateralController::new(autonomous(), &held_sample(0, beyond));
    let mut stopped_at = None;
    for k in 0..300u64 {
        if k % 20 == 0 && stopped_at.is_none() {
            assert_eq!(
                ctrl.set_model_command(&model_command(k, [0.9, 0.3, 0.2], [0.0; 3])),
                None
            );
        }
        let out = ctrl.step(&held_sample(k, beyond));
        assert!(FaultFlags::from_bits(out.state.faults).contains(FaultFlags::JOINT_LIMIT));
        if let Some(cause) = out.entered_safe_stop {
            assert_eq!(cause, FaultFlags::JOINT_LIMIT);
            stopped_at.get_or_insert(k);
        }
    }
    assert_eq!(stopped_at, Some(99), "100 cycles in a row beyond the limit");
    // In teleoperation the person decides: the same cycles only raise the flag.
    let mut teleop = BilateralController::new(ControllerConfig::default(), &held_sample(0, beyond));
    for k in 0..300u64 {
        assert_eq!(teleop.step(&held_sample(k, beyond)).entered_safe_stop, None);
    }
}

#[test]
fn the_teleoperation_perturbation_pulls_the_slave_from_the_master() {
    // Robots at rest, nobody pushing: without the perturbation they stay synchronised; with
    // 2 mN·m rms on the slave's reference (0.2 s) the slave leaves the master. The torque is
    // a reference, not a disturbance, so the slave's DOB does not cancel it, and the position
    // coupling is soft ((J2/2)·Kp = 0.26 N·m/rad: 2 mN·m against it is ≈ 8 mrad). With no hand
    // on the master the pair also drifts together (nothing holds the sum mode).
    let run = |perturbation| {
        let mut pair = Pair::new(THETA0);
        let config = ControllerConfig {
            perturbation,
            ..ControllerConfig::default()
        };
        let mut ctrl = BilateralController::new(config, &pair.sample());
        let mut sync_sq = 0.0;
        for _ in 0..5000 {
            let out = ctrl.step(&pair.sample());
            assert_eq!(out.state.mode, ControlMode::Teleoperation as u32);
            pair.step(&out.command, &[0.0; 3], &[0.0; 3]);
            sync_sq += (pair.master.theta[1] - pair.slave.theta[1]).powi(2);
        }
        (sync_sq / 5000.0).sqrt()
    };
    let config = shared::control::PerturbationConfig {
        rms_nm: 0.002,
        correlation_time_s: 0.2,
        seed: 11,
    };
    let still = run(None);
    assert!(still < 1e-6, "at rest the robots parted by {still:.2e} rad");
    let sync = run(Some(config));
    assert!(
        (1e-3..3e-2).contains(&sync),
        "the slave ran {sync:.2e} rad rms from the master"
    );
    // The same seed gives the same trial.
    assert_eq!(run(Some(config)), sync);
}

#[test]
fn autonomous_operation_ignores_the_teleoperation_perturbation() {
    let config = ControllerConfig {
        perturbation: Some(shared::control::PerturbationConfig {
            rms_nm: 0.01,
            correlation_time_s: 0.2,
            seed: 5,
        }),
        ..autonomous()
    };
    let mut plain = BilateralController::new(autonomous(), &held_sample(0, THETA0));
    let mut perturbed = BilateralController::new(config, &held_sample(0, THETA0));
    let command = model_command(0, THETA0, [0.01, -0.02, 0.0]);
    plain.step(&held_sample(0, THETA0));
    perturbed.step(&held_sample(0, THETA0));
    plain.set_model_command(&command);
    perturbed.set_model_command(&command);
    for k in 1..200 {
        let a = plain.step(&held_sample(k, THETA0));
        let b = perturbed.step(&held_sample(k, THETA0));
        assert_eq!(
            a.command.slave_torque_nm, b.command.slave_torque_nm,
            "cycle {k}"
        );
    }
}

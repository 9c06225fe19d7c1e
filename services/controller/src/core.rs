//! The controller's pure step: one sensor sample in, one motor command and one full state out.
//! No I/O, no clock, no allocation; everything is built in [`BilateralController::new`].
//!
//! Safety lives here, where it cannot be bypassed by a transport: torque saturation, soft joint
//! limits (a stiff virtual wall), and a latched safe stop when samples go missing, arrive out of
//! order or carry non-finite values. In safe stop the slave holds where it was with a zero force
//! command (the slave half of the 4ch law against a resting command), and the master is
//! gravity-compensated only, so it goes limp in the operator's hand instead of fighting it.
//!
//! In autonomous mode the slave half of the law is unchanged and its command is the model's
//! prediction ([`ModelCommand`]) instead of the master's response; the master is gravity
//! compensated only. A command older than [`AutonomousConfig::max_command_age_cycles`], or an
//! invalid one, latches the same safe stop.
//!
//! Teleoperation may add a random torque to the slave's reference
//! ([`ControllerConfig::perturbation`], `shared::control::perturbation`): demonstrations that
//! show the person correcting the errors a learned force command makes.

use shared::control::{
    FourChannelLaw, Observation, PerturbationConfig, Response, RobotObserver, SlavePerturbation,
};
use shared::msg::{
    BilateralState, ControlMode, FaultFlags, ModelCommand, MotorCommand, RobotState, SensorSample,
};
use shared::params::{ControlGains, JointVec, PlantParams, SafetyLimits, CONTROL_PERIOD_S, JOINTS};

/// Everything the controller is built from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerConfig {
    /// Nominal plant model for the observers (Table I).
    pub plant: PlantParams,
    /// 4ch gains and observer cut-offs (Table I).
    pub gains: ControlGains,
    /// Torque and joint limits, stale-sample tolerance.
    pub limits: SafetyLimits,
    /// `Some` for autonomous operation (model commands), `None` for teleoperation.
    pub autonomous: Option<AutonomousConfig>,
    /// Teleoperation only: a random torque added to the slave's reference every cycle (the
    /// `[controller] teleop_slave_perturbation_nm` setting); ignored in autonomous operation.
    pub perturbation: Option<PerturbationConfig>,
}

/// How model commands are used in autonomous mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutonomousConfig {
    /// Model step period, control cycles (20 = 20 ms).
    pub model_period_cycles: u64,
    /// A command is stale this many cycles after the state it was predicted from; a stale
    /// command latches safe stop (inference lost or too slow).
    pub max_command_age_cycles: u64,
    /// Cycles to wait for the first command before counting inference as lost.
    pub first_command_timeout_cycles: u64,
    /// Ramp linearly from the previous command to the new one over one model period instead
    /// of holding each command until the next (adds one period of delay, removes the steps).
    pub interpolate: bool,
    /// The slave beyond a soft joint limit this many cycles in a row latches safe stop: a
    /// model holding it against the virtual wall is not doing the task (0.1 s).
    pub max_joint_limit_cycles: u64,
    /// A slave torque saturated this many cycles in a row latches safe stop (0.5 s; no
    /// autonomous trial of a trained model saturates at all, a pressing demonstration for up
    /// to 0.2 s).
    pub max_saturated_cycles: u64,
    /// A model's force command beyond this multiple of the motor limit is implausible (the
    /// motors cannot follow it) and latches safe stop, as does a position command beyond the
    /// soft joint limits.
    pub max_force_command_ratio: f64,
}

impl Default for AutonomousConfig {
    fn default() -> Self {
        Self {
            model_period_cycles: shared::params::MODEL_PERIOD_CYCLES,
            // Three model periods: one late step is jitter, three in a row is a lost process.
            max_command_age_cycles: shared::settings::MAX_COMMAND_AGE_CYCLES,
            first_command_timeout_cycles: 2000,
            interpolate: false,
            max_joint_limit_cycles: 100,
            max_saturated_cycles: 500,
            max_force_command_ratio: shared::params::MAX_FORCE_COMMAND_RATIO,
        }
    }
}

/// The model commands of autonomous mode, as far as they have arrived.
#[derive(Debug, Clone, Copy)]
struct ModelTrack {
    config: AutonomousConfig,
    /// Held command before the first prediction: the slave's start pose at rest.
    start: Response,
    /// Newest command and the cycle it was predicted from.
    current: Option<(Response, u64)>,
    /// The command before it (interpolation start).
    previous: Response,
    /// Cycle of the first sample.
    first_cycle: u64,
    /// Commands taken so far.
    taken: u64,
}

impl ModelTrack {
    fn command_at(&self, cycle: u64) -> Response {
        let Some((current, from)) = self.current else {
            return self.start;
        };
        if !self.config.interpolate {
            return current;
        }
        let alpha = ((cycle.saturating_sub(from)) as f64
            / self.config.model_period_cycles.max(1) as f64)
            .clamp(0.0, 1.0);
        let mix = |a: &JointVec, b: &JointVec| {
            [
                a[0] + (b[0] - a[0]) * alpha,
                a[1] + (b[1] - a[1]) * alpha,
                a[2] + (b[2] - a[2]) * alpha,
            ]
        };
        Response {
            theta_rad: mix(&self.previous.theta_rad, &current.theta_rad),
            dtheta_rad_s: mix(&self.previous.dtheta_rad_s, &current.dtheta_rad_s),
            tau_nm: mix(&self.previous.tau_nm, &current.tau_nm),
        }
    }

    /// Whether, at `cycle`, the newest command is too old (or the first never came).
    fn stale(&self, cycle: u64) -> bool {
        match self.current {
            Some((_, from)) => cycle > from + self.config.max_command_age_cycles,
            None => cycle > self.first_cycle + self.config.first_command_timeout_cycles,
        }
    }
}

/// What one step produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    /// Torques for the hardware.
    pub command: MotorCommand,
    /// The full state of this cycle, for the recorder and the inference process.
    pub state: BilateralState,
    /// Fault bits that made the controller enter safe stop in this step, if it did.
    pub entered_safe_stop: Option<FaultFlags>,
}

/// The latched safe stop: where the slave is held and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeStop {
    /// Slave joint angles to hold, rad.
    pub hold_theta_rad: JointVec,
    /// Fault bits that caused it.
    pub cause: FaultFlags,
    /// Cycle at which it was entered.
    pub cycle: u64,
}

/// The 4ch bilateral controller of one master–slave pair.
#[derive(Debug, Clone)]
pub struct BilateralController {
    config: ControllerConfig,
    law: FourChannelLaw,
    master: RobotObserver,
    slave: RobotObserver,
    /// Torques applied during the last period (after saturation), the observers' input.
    applied_master_nm: JointVec,
    applied_slave_nm: JointVec,
    last_master: Observation,
    last_slave: Observation,
    last_cycle: Option<u64>,
    last_timestamp_ns: u64,
    stale_run: u32,
    safe_stop: Option<SafeStop>,
    model: Option<ModelTrack>,
    /// Fault bits raised between cycles (model command, external request), reported in the
    /// next cycle's state so the recording shows why a safe stop began.
    pending_faults: FaultFlags,
    /// Autonomous mode: consecutive cycles with the slave beyond a soft limit, and with a
    /// slave torque saturated.
    joint_limit_run: u64,
    saturated_run: u64,
    /// Teleoperation with a perturbation: its generator and this cycle's torque, N·m.
    perturbation: Option<SlavePerturbation>,
    perturbation_nm: JointVec,
}

impl BilateralController {
    /// A controller whose observers start at rest at the first sample's angles.
    pub fn new(config: ControllerConfig, first: &SensorSample) -> Self {
        let master = RobotObserver::new(config.plant, config.gains, first.master_theta_rad);
        let slave = RobotObserver::new(config.plant, config.gains, first.slave_theta_rad);
        let rest = |theta: JointVec| Observation {
            response: Response {
                theta_rad: theta,
                ..Default::default()
            },
            disturbance_nm: config.plant.gravity_torque(&theta),
        };
        Self {
            law: FourChannelLaw::new(config.gains, config.plant.inertia_kgm2),
            master,
            slave,
            applied_master_nm: config.plant.gravity_torque(&first.master_theta_rad),
            applied_slave_nm: config.plant.gravity_torque(&first.slave_theta_rad),
            last_master: rest(first.master_theta_rad),
            last_slave: rest(first.slave_theta_rad),
            last_cycle: None,
            last_timestamp_ns: first.timestamp_ns,
            stale_run: 0,
            safe_stop: None,
            pending_faults: FaultFlags::NONE,
            joint_limit_run: 0,
            saturated_run: 0,
            perturbation: match (config.autonomous, config.perturbation) {
                (None, Some(p)) => Some(SlavePerturbation::new(p, CONTROL_PERIOD_S)),
                _ => None,
            },
            perturbation_nm: [0.0; JOINTS],
            model: config.autonomous.map(|a| {
                let start = Response {
                    theta_rad: first.slave_theta_rad,
                    ..Default::default()
                };
                ModelTrack {
                    config: a,
                    start,
                    current: None,
                    previous: start,
                    first_cycle: first.cycle,
                    taken: 0,
                }
            }),
            config,
        }
    }

    /// The safe stop, if the controller is in it.
    pub fn safe_stop(&self) -> Option<&SafeStop> {
        self.safe_stop.as_ref()
    }

    /// Cycle of the last sample accepted.
    pub fn last_cycle(&self) -> Option<u64> {
        self.last_cycle
    }

    /// Scales the 4ch gains Kp, Kd, Kf by `scale` (1 = Table I). The deadline-miss policy's
    /// "degrade" uses a softer coupling while cycles run late: a late cycle is a longer
    /// effective sampling delay, and lower gains keep the loop stable under it.
    pub fn set_gain_scale(&mut self, scale: f64) {
        let g = self.config.gains;
        let scaled = shared::params::ControlGains {
            kp: g.kp * scale,
            kd: g.kd * scale,
            kf: g.kf * scale,
            ..g
        };
        self.law = FourChannelLaw::new(scaled, self.config.plant.inertia_kgm2);
    }

    /// Forces a safe stop (e.g. the supervisor's policy after a run of deadline misses).
    pub fn request_safe_stop(&mut self, cause: FaultFlags) -> Option<FaultFlags> {
        self.enter_safe_stop(cause, self.last_cycle.unwrap_or(0))
    }

    /// Takes a model command (autonomous mode; ignored in teleoperation). An invalid one, or
    /// one from before the newest already taken, latches safe stop.
    pub fn set_model_command(&mut self, command: &ModelCommand) -> Option<FaultFlags> {
        let cycle = self.last_cycle.unwrap_or(0);
        self.model?;
        if !command.is_valid() || !self.plausible(command) {
            return self.enter_safe_stop(FaultFlags::MODEL_INVALID, cycle);
        }
        let track = self.model.as_mut()?;
        if let Some((current, from)) = track.current {
            if command.cycle <= from {
                return None;
            }
            track.previous = current;
        }
        track.current = Some((command.command.into(), command.cycle));
        track.taken += 1;
        None
    }

    /// Whether a model command is one the slave can follow: finite, its position inside the
    /// soft joint limits, its force within `max_force_command_ratio` of the motor limit. (The
    /// inference process checks it against the model's own trained range; this checks it
    /// against the robot, whatever range a model file declares.)
    fn plausible(&self, command: &ModelCommand) -> bool {
        let Some(a) = self.config.autonomous else {
            return true;
        };
        let l = &self.config.limits;
        let c = &command.command;
        (0..JOINTS).all(|j| {
            c.theta_rad[j].is_finite()
                && c.dtheta_rad_s[j].is_finite()
                && c.tau_nm[j].is_finite()
                && (l.joint_min_rad[j]..=l.joint_max_rad[j]).contains(&c.theta_rad[j])
                && c.tau_nm[j].abs() <= a.max_force_command_ratio * l.max_torque_nm[j]
        })
    }

    /// The autonomous-mode settings, `None` in teleoperation.
    pub fn autonomous(&self) -> Option<AutonomousConfig> {
        self.config.autonomous
    }

    /// The cycle of the newest model command taken, if any.
    pub fn model_command_cycle(&self) -> Option<u64> {
        self.model.and_then(|m| m.current.map(|(_, c)| c))
    }

    /// One control cycle on a new sensor sample.
    pub fn step(&mut self, sample: &SensorSample) -> StepOutput {
        let mut faults = FaultFlags::NONE;
        let mut entered = None;
        if let Some(last) = self.last_cycle {
            if sample.cycle <= last {
                // A sample from the past: the transport or the driver is broken. Do not feed
                // it to the observers; hold on what we knew.
                faults |= FaultFlags::OUT_OF_ORDER;
                entered = self.enter_safe_stop(faults, last);
                return self.output(last, self.last_timestamp_ns, faults, entered);
            }
            if sample.cycle > last + 1 {
                faults |= FaultFlags::SENSOR_GAP;
            }
        }
        if sample.flags & SensorSample::FLAG_WATCHDOG_TRIPPED != 0 {
            faults |= FaultFlags::HARDWARE_WATCHDOG;
        }
        let finite = sample
            .master_theta_rad
            .iter()
            .chain(sample.slave_theta_rad.iter())
            .all(|v| v.is_finite());
        if !finite {
            faults |= FaultFlags::NON_FINITE;
            entered = self.enter_safe_stop(faults, sample.cycle);
            self.last_cycle = Some(sample.cycle);
            return self.output(sample.cycle, sample.timestamp_ns, faults, entered);
        }
        // Once latched, the model's commands are no longer taken: their age says nothing.
        if self.safe_stop.is_none() && self.model.is_some_and(|m| m.stale(sample.cycle)) {
            faults |= FaultFlags::INFERENCE_STALE;
            entered = entered.or(self.enter_safe_stop(faults, sample.cycle));
        }
        self.stale_run = 0;
        self.last_cycle = Some(sample.cycle);
        self.last_timestamp_ns = sample.timestamp_ns;
        self.last_master = self
            .master
            .step(&sample.master_theta_rad, &self.applied_master_nm);
        self.last_slave = self
            .slave
            .step(&sample.slave_theta_rad, &self.applied_slave_nm);
        if let Some(p) = &mut self.perturbation {
            self.perturbation_nm = p.step();
        }
        self.output(sample.cycle, sample.timestamp_ns, faults, entered)
    }

    /// A realtime tick without a new sensor sample. The command repeats the hold of the last
    /// sample's cycle (the hardware ignores a command for a cycle it already applied); no new
    /// state exists for the recorder. After `max_stale_cycles` in a row: safe stop.
    pub fn missed(&mut self) -> StepOutput {
        self.stale_run = self.stale_run.saturating_add(1);
        let faults = FaultFlags::STALE_SENSOR;
        let cycle = self.last_cycle.unwrap_or(0);
        let entered = if self.stale_run > self.config.limits.max_stale_cycles {
            self.enter_safe_stop(faults, cycle)
        } else {
            None
        };
        // No state is published for this tick, so a safe stop's cause latched on it (or just
        // before it, by the deadline-miss policy) must reach the next recorded state instead:
        // the record's first safe-stop sample has to say why.
        let carried = self.pending_faults;
        let out = self.output(cycle, self.last_timestamp_ns, faults, entered);
        self.pending_faults |= carried;
        out
    }

    fn enter_safe_stop(&mut self, cause: FaultFlags, cycle: u64) -> Option<FaultFlags> {
        self.pending_faults |= cause;
        if self.safe_stop.is_some() {
            return None;
        }
        self.safe_stop = Some(SafeStop {
            hold_theta_rad: self.last_slave.response.theta_rad,
            cause,
            cycle,
        });
        Some(cause)
    }

    fn output(
        &mut self,
        cycle: u64,
        timestamp_ns: u64,
        mut faults: FaultFlags,
        entered: Option<FaultFlags>,
    ) -> StepOutput {
        faults |= std::mem::take(&mut self.pending_faults);
        let m = self.last_master;
        let s = self.last_slave;
        let (mode, master_ref, slave_command, master_dob) = match (self.safe_stop, &self.model) {
            (None, Some(model)) => (
                ControlMode::Autonomous,
                [0.0; JOINTS],
                model.command_at(cycle),
                // Nobody holds the master: gravity only, so it rests where it is.
                self.config.plant.gravity_torque(&m.response.theta_rad),
            ),
            (None, None) => (
                ControlMode::Teleoperation,
                self.law.master_reference(&m.response, &s.response),
                m.response,
                m.disturbance_nm,
            ),
            (Some(stop), _) => (
                ControlMode::SafeStop,
                [0.0; JOINTS],
                Response {
                    theta_rad: stop.hold_theta_rad,
                    ..Default::default()
                },
                // Gravity only: no DOB, so the master yields to the hand.
                self.config.plant.gravity_torque(&m.response.theta_rad),
            ),
        };
        let slave_ref = self.law.slave_reference(&slave_command, &s.response);
        // Into the reference, where the observers see it as commanded (module doc).
        let slave_ref = if mode == ControlMode::Teleoperation {
            add(&slave_ref, &self.perturbation_nm)
        } else {
            slave_ref
        };
        let (model_prediction, model_steps) = match &self.model {
            Some(ModelTrack {
                current: Some((prediction, _)),
                taken,
                ..
            }) => ((*prediction).into(), *taken),
            _ => (RobotState::NAN, 0),
        };
        let (master_nm, fm) = self.limit(&m.response, add(&master_ref, &master_dob));
        let (slave_nm, fs) = self.limit(&s.response, add(&slave_ref, &s.disturbance_nm));
        faults |= fm | fs;
        let entered = entered.or_else(|| self.sustained_limits(fs, cycle));
        let (master_nm, slave_nm) = if master_nm
            .iter()
            .chain(slave_nm.iter())
            .all(|v| v.is_finite())
        {
            (master_nm, slave_nm)
        } else {
            faults |= FaultFlags::NON_FINITE;
            ([0.0; JOINTS], [0.0; JOINTS])
        };
        self.applied_master_nm = master_nm;
        self.applied_slave_nm = slave_nm;
        let safe = self.safe_stop.is_some();
        StepOutput {
            command: MotorCommand {
                cycle,
                sensor_timestamp_ns: timestamp_ns,
                master_torque_nm: master_nm,
                slave_torque_nm: slave_nm,
                flags: if safe {
                    MotorCommand::FLAG_SAFE_STOP
                } else {
                    0
                },
                tick_ns_low32: 0,
            },
            state: BilateralState {
                cycle,
                sensor_timestamp_ns: timestamp_ns,
                slave: s.response.into(),
                master: m.response.into(),
                slave_command: slave_command.into(),
                model_prediction,
                model_steps,
                slave_motor_torque_nm: slave_nm,
                master_motor_torque_nm: master_nm,
                mode: mode as u32,
                faults: faults.bits(),
            },
            entered_safe_stop: entered,
        }
    }

    /// Autonomous mode: counts the cycles in a row the slave spends against a soft limit and
    /// saturated, and latches safe stop when either run is too long (a model that drives the
    /// slave into its limits must not run on, nor its trial pass as clean).
    fn sustained_limits(&mut self, slave_faults: FaultFlags, cycle: u64) -> Option<FaultFlags> {
        let a = self.config.autonomous?;
        if self.safe_stop.is_some() {
            return None;
        }
        let run = |n: &mut u64, on: bool| {
            *n = if on { *n + 1 } else { 0 };
            *n
        };
        let limit = run(
            &mut self.joint_limit_run,
            slave_faults.contains(FaultFlags::JOINT_LIMIT),
        );
        let saturated = run(
            &mut self.saturated_run,
            slave_faults.contains(FaultFlags::TORQUE_LIMITED),
        );
        if limit >= a.max_joint_limit_cycles {
            self.enter_safe_stop(FaultFlags::JOINT_LIMIT, cycle)
        } else if saturated >= a.max_saturated_cycles {
            self.enter_safe_stop(FaultFlags::TORQUE_LIMITED, cycle)
        } else {
            None
        }
    }

    /// Soft joint limits (virtual wall) then torque saturation.
    #[allow(clippy::needless_range_loop)] // four arrays indexed by joint in lockstep
    fn limit(&self, r: &Response, mut tau: JointVec) -> (JointVec, FaultFlags) {
        let l = &self.config.limits;
        let mut faults = FaultFlags::NONE;
        for j in 0..JOINTS {
            let q = r.theta_rad[j];
            let beyond = if q < l.joint_min_rad[j] {
                q - l.joint_min_rad[j]
            } else if q > l.joint_max_rad[j] {
                q - l.joint_max_rad[j]
            } else {
                0.0
            };
            if beyond != 0.0 {
                faults |= FaultFlags::JOINT_LIMIT;
                tau[j] += -l.limit_stiffness_nm_rad * beyond
                    - l.limit_damping_nms_rad * r.dtheta_rad_s[j];
            }
            let max = l.max_torque_nm[j];
            if tau[j].abs() > max {
                faults |= FaultFlags::TORQUE_LIMITED;
                tau[j] = tau[j].clamp(-max, max);
            }
        }
        (tau, faults)
    }
}

#[inline]
fn add(a: &JointVec, b: &JointVec) -> JointVec {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

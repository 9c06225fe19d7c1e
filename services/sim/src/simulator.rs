//! The simulator: both arms, the slave's environment and the operator, stepped one control
//! period at a time by the torques the controller sent.
//!
//! `step` allocates nothing, reads no clock and draws randomness only from the seeded stream,
//! so a config and seed give the same trial bit for bit.

use crate::config::SimConfig;
use crate::error::SimError;
use crate::operator::Operator;
use crate::plan::{Plan, PlanVariation};
use crate::plant::{quantise, saturate, substep, ArmParams, ArmState};
use crate::world::{Environment, TraceMark};
use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared::kinematics::{JointTrig, TouchKinematics};
use shared::msg::{MotorCommand, SensorSample, WorldSample};
use shared::params::{JointVec, CONTROL_PERIOD_NS, CONTROL_PERIOD_S};

/// What one [`Simulator::step`] did, beyond moving the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepReport {
    /// The cycle now current (the one [`Simulator::sensor`] reports).
    pub cycle: u64,
    /// The amplifiers clipped at least one torque.
    pub saturated: bool,
    /// A command torque was NaN or infinite; that robot got zero torque this period.
    pub non_finite_command: bool,
    /// The command answered another cycle than the current one (applied anyway).
    pub cycle_mismatch: bool,
    /// The integration went non-finite; the state was rolled back and the arms stopped.
    pub state_recovered: bool,
    /// The tool marked (pen) or erased (eraser) the paper this period.
    pub marking: bool,
    /// The trial's duration is reached (the sample now current carries `FLAG_LAST`).
    pub finished: bool,
}

/// Means over the last period, for [`WorldSample`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct PeriodMeans {
    operator_force_n: Vector3<f64>,
    environment_force_n: Vector3<f64>,
    paper_normal_n: f64,
    ruler_normal_n: f64,
    marking: bool,
    saturated: bool,
}

/// Two Touch-like arms, the table and the person (see the crate docs).
#[derive(Debug, Clone)]
pub struct Simulator {
    config: SimConfig,
    kinematics: TouchKinematics,
    master_params: ArmParams,
    slave_params: ArmParams,
    master: ArmState,
    slave: ArmState,
    /// The sines and cosines of `master`'s and `slave`'s joint angles, kept with the state
    /// (computed once per sub-step, when the angles change): the next sub-step, the world
    /// sample's tips, the person's look at the slave and the ink mark all read them.
    master_trig: JointTrig,
    slave_trig: JointTrig,
    env: Environment,
    operator: Operator,
    cycle: u64,
    duration_cycles: u64,
    marks: Vec<TraceMark>,
    marks_dropped: u64,
    last: PeriodMeans,
    /// The next period's command-independent start, computed early by [`Simulator::prepare`].
    prepared: Option<PeriodStart>,
}

/// What one sub-step needs before the torques are applied: the external torque on each arm
/// (the person's hand on the master, the table on the slave). None of it depends on the
/// command.
#[derive(Debug, Clone, Copy)]
struct SubstepInputs {
    hand_n: Vector3<f64>,
    tau_hand_nm: JointVec,
    contact: crate::world::EnvironmentForce,
    tau_env_nm: JointVec,
}

/// The start of a period up to its first sub-step's inputs: the person has looked at the
/// slave (`Operator::begin_cycle`) and the environment has answered the first contact.
#[derive(Debug, Clone, Copy)]
struct PeriodStart {
    /// The cycle it was computed for.
    cycle: u64,
    /// The environment before the first contact (the NaN roll-back restores it).
    saved_env: Environment,
    first: SubstepInputs,
}

impl Simulator {
    /// A trial at its first instant: both arms at rest at the plan's first point.
    pub fn new(config: SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let master_params = ArmParams::draw(&config.plant, &mut rng);
        let slave_params = ArmParams::draw(&config.plant, &mut rng);
        let env = Environment::new(&config.condition);
        let o = &config.operator;
        let spread = |rng: &mut ChaCha8Rng, s: f64| {
            if s > 0.0 {
                rng.gen_range(-s..=s)
            } else {
                0.0
            }
        };
        let task = config.condition.task();
        // Writing moves the whole letter, so its offset is its own (the outline is ±4 mm);
        // drawing's direction error is the person's idea of the ruler's direction.
        let (offset_m, direction_error_deg) = match task {
            shared::task::Task::Writing => (o.letter_offset_m, o.direction_error_deg),
            shared::task::Task::Drawing => (o.drawing_start_offset_m, o.stroke_direction_error_deg),
            shared::task::Task::Erasing => (o.start_offset_m, o.direction_error_deg),
        };
        let variation = PlanVariation {
            speed: 1.0 + spread(&mut rng, o.speed_spread),
            offset_m: Vector2::new(spread(&mut rng, offset_m), spread(&mut rng, offset_m)),
            direction_error_rad: spread(&mut rng, direction_error_deg).to_radians(),
        };
        let force_factor = 1.0 + spread(&mut rng, o.force_spread);
        let duration_s = config.duration();
        let plan = Plan::build(&config.condition, &env, &variation, duration_s, &mut rng);
        let kinematics = TouchKinematics::TOUCH;
        let q0 = kinematics.inverse(&plan.start_m())?;
        let operator = Operator::new(o, plan, &env, task, force_factor, &mut rng);
        let duration_cycles = (duration_s / CONTROL_PERIOD_S).round() as u64;
        Ok(Self {
            config,
            kinematics,
            master_params,
            slave_params,
            master: ArmState::at_rest(q0),
            slave: ArmState::at_rest(q0),
            master_trig: JointTrig::of(&q0),
            slave_trig: JointTrig::of(&q0),
            env,
            operator,
            cycle: 0,
            duration_cycles,
            marks: Vec::with_capacity(duration_cycles as usize + 1),
            marks_dropped: 0,
            last: PeriodMeans::default(),
            prepared: None,
        })
    }

    /// The config this trial was built from.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The current cycle.
    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// The trial's length in cycles.
    pub fn duration_cycles(&self) -> u64 {
        self.duration_cycles
    }

    /// The operator (plan, drawn delay and stiffness), for tests and reports.
    pub fn operator(&self) -> &Operator {
        &self.operator
    }

    /// The slave's environment (tool, paper, ruler).
    pub fn environment(&self) -> &Environment {
        &self.env
    }

    /// True joint states (master, slave), unquantised.
    pub fn arm_states(&self) -> (ArmState, ArmState) {
        (self.master, self.slave)
    }

    /// The drawn plant parameters (master, slave).
    pub fn arm_params(&self) -> (ArmParams, ArmParams) {
        (self.master_params, self.slave_params)
    }

    /// Marks that did not fit the preallocated buffer (the trial ran past its duration).
    pub fn marks_dropped(&self) -> u64 {
        self.marks_dropped
    }

    /// The encoder sample of the current instant.
    pub fn sensor(&self) -> SensorSample {
        let mut flags = 0;
        if self.last.saturated {
            flags |= SensorSample::FLAG_TORQUE_SATURATED;
        }
        if self.cycle >= self.duration_cycles {
            flags |= SensorSample::FLAG_LAST;
        }
        SensorSample {
            cycle: self.cycle,
            timestamp_ns: self.cycle * CONTROL_PERIOD_NS,
            master_theta_rad: quantise(&self.master_params, &self.master.theta_rad),
            slave_theta_rad: quantise(&self.slave_params, &self.slave.theta_rad),
            flags,
            reserved: 0,
        }
    }

    /// Ground truth of the current instant (forces are means over the period that led here).
    pub fn world(&self) -> WorldSample {
        let arr = |v: Vector3<f64>| [v.x, v.y, v.z];
        let plan = self.operator.plan_sample();
        WorldSample {
            cycle: self.cycle,
            timestamp_ns: self.cycle * CONTROL_PERIOD_NS,
            operator_force_n: arr(self.last.operator_force_n),
            environment_force_n: arr(self.last.environment_force_n),
            master_tip_m: arr(self.kinematics.forward_trig(&self.master_trig)),
            slave_tip_m: arr(self.kinematics.forward_trig(&self.slave_trig)),
            planned_tip_m: arr(plan.position_m),
            paper_normal_force_n: self.last.paper_normal_n,
            marking: u32::from(self.last.marking),
            plan_segment: plan.segment,
        }
    }

    /// Mean ruler normal force over the last period, N (drawing; 0 elsewhere).
    pub fn ruler_normal_force_n(&self) -> f64 {
        self.last.ruler_normal_n
    }

    /// Ink or erase marks so far, at most one per cycle.
    pub fn marks(&self) -> &[TraceMark] {
        &self.marks
    }

    /// Computes the part of the next [`step`](Self::step) that no command changes (the
    /// person's look at the slave, the first sub-step's tip motion and contact), so that a
    /// lockstep simulator does it while the controller computes its command instead of after.
    /// `step` gives the same result bit for bit with or without it.
    pub fn prepare(&mut self) {
        if self.prepared.is_none_or(|p| p.cycle != self.cycle) {
            self.prepared = Some(self.period_start());
        }
    }

    fn period_start(&mut self) -> PeriodStart {
        let t_s = self.cycle as f64 * CONTROL_PERIOD_S;
        let slave_tip = self.kinematics.forward_trig(&self.slave_trig);
        self.operator.begin_cycle(t_s, &slave_tip);
        let saved_env = self.env;
        PeriodStart {
            cycle: self.cycle,
            saved_env,
            first: self.substep_inputs(),
        }
    }

    /// The next sub-step's inputs from the arms' state now (the contact advances its own
    /// stick/slip state).
    #[inline]
    fn substep_inputs(&mut self) -> SubstepInputs {
        let k = self.kinematics;
        let (p, v, jac) = tip_motion(&k, &self.master, &self.master_trig);
        let hand_n = self.operator.hand_force(&p, &v);
        let tau_hand = jac.transpose() * hand_n;
        let (p, v, jac) = tip_motion(&k, &self.slave, &self.slave_trig);
        let contact = self.env.force(&p, &v);
        let tau_env = jac.transpose() * contact.force_n;
        SubstepInputs {
            hand_n,
            tau_hand_nm: [tau_hand.x, tau_hand.y, tau_hand.z],
            contact,
            tau_env_nm: [tau_env.x, tau_env.y, tau_env.z],
        }
    }

    /// Applies `command`'s torques for one control period and advances the cycle.
    pub fn step(&mut self, command: &MotorCommand) -> StepReport {
        let mut report = StepReport {
            cycle_mismatch: command.cycle != self.cycle,
            ..StepReport::default()
        };
        let finite = |t: &JointVec| t.iter().all(|v| v.is_finite());
        let mut master_cmd = command.master_torque_nm;
        let mut slave_cmd = command.slave_torque_nm;
        for cmd in [&mut master_cmd, &mut slave_cmd] {
            if !finite(cmd) {
                *cmd = [0.0; 3];
                report.non_finite_command = true;
            }
        }
        let (master_tau, clip_m) = saturate(&self.master_params, &master_cmd);
        let (slave_tau, clip_s) = saturate(&self.slave_params, &slave_cmd);
        report.saturated = clip_m || clip_s;

        let start = match self.prepared.take() {
            Some(start) if start.cycle == self.cycle => start,
            _ => self.period_start(),
        };
        let (saved_master, saved_slave, saved_env) = (self.master, self.slave, start.saved_env);
        let saved_trig = (self.master_trig, self.slave_trig);
        let n = self.config.substeps;
        let dt = CONTROL_PERIOD_S / f64::from(n);
        let mut means = PeriodMeans {
            saturated: report.saturated,
            ..PeriodMeans::default()
        };
        for i in 0..n {
            let inputs = if i == 0 {
                start.first
            } else {
                self.substep_inputs()
            };
            substep(
                &self.master_params,
                &mut self.master,
                &self.master_trig,
                &master_tau,
                &inputs.tau_hand_nm,
                dt,
            );
            substep(
                &self.slave_params,
                &mut self.slave,
                &self.slave_trig,
                &slave_tau,
                &inputs.tau_env_nm,
                dt,
            );
            self.master_trig = JointTrig::of(&self.master.theta_rad);
            self.slave_trig = JointTrig::of(&self.slave.theta_rad);
            means.operator_force_n += inputs.hand_n;
            means.environment_force_n += inputs.contact.force_n;
            means.paper_normal_n += inputs.contact.paper_normal_n;
            means.ruler_normal_n += inputs.contact.ruler_normal_n;
        }
        let inv = 1.0 / f64::from(n);
        means.operator_force_n *= inv;
        means.environment_force_n *= inv;
        means.paper_normal_n *= inv;
        means.ruler_normal_n *= inv;

        if !(self.master.is_finite() && self.slave.is_finite()) {
            // Roll back to the start of the period and stop the arms (rapier's habit): a NaN
            // must never reach the encoders.
            self.master = ArmState::at_rest(saved_master.theta_rad);
            self.slave = ArmState::at_rest(saved_slave.theta_rad);
            (self.master_trig, self.slave_trig) = saved_trig;
            self.env = saved_env;
            means = PeriodMeans {
                saturated: report.saturated,
                ..PeriodMeans::default()
            };
            report.state_recovered = true;
        }

        self.cycle += 1;
        // A mark after the last recorded instant (the step answering the last sample) would
        // join no row of samples.npy: the trial has ended.
        if means.paper_normal_n > self.env.tool.mark_threshold_n
            && self.cycle <= self.duration_cycles
        {
            let tip = self.kinematics.forward_trig(&self.slave_trig);
            let at = self.env.paper_point(&tip);
            if self.marks.len() < self.marks.capacity() {
                // Stamped with the instant the period ends, as the world sample that reports
                // the same tip and paper force is: trace.npy joins samples.npy on `cycle`.
                self.marks.push(TraceMark {
                    cycle: self.cycle,
                    x_m: at.x,
                    y_m: at.y,
                    z_m: at.z,
                    normal_force_n: means.paper_normal_n,
                });
            } else {
                self.marks_dropped += 1;
            }
            means.marking = true;
        }
        self.operator.end_cycle(&means.operator_force_n);
        self.last = means;
        report.marking = means.marking;
        report.cycle = self.cycle;
        report.finished = self.cycle >= self.duration_cycles;
        report
    }
}

/// Tip position, velocity and Jacobian of an arm in state `s`, from `trig`, the sines and
/// cosines of its joint angles.
#[inline]
fn tip_motion(
    k: &TouchKinematics,
    s: &ArmState,
    trig: &JointTrig,
) -> (Vector3<f64>, Vector3<f64>, nalgebra::Matrix3<f64>) {
    let jac = k.jacobian_trig(trig);
    let dq = Vector3::new(s.dtheta_rad_s[0], s.dtheta_rad_s[1], s.dtheta_rad_s[2]);
    (k.forward_trig(trig), jac * dq, jac)
}

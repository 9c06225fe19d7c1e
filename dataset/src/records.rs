//! The two record types of a trial: `samples.npy` (one [`SampleRecord`] per 1 ms cycle) and
//! `trace.npy` (one [`TraceRecord`] per cycle the tool marked the paper).

use crate::npy_record;
use shared::msg::{BilateralState, WorldSample};
use shared::task::geometry::{self, DRAWING_LINE_SHIFT_M};
use shared::task::{Condition, ReferenceLine};

npy_record! {
    /// Everything recorded in one control cycle. The 18 response values come first in the
    /// paper's order (slave, then master; θ, θ̇, τ per joint) so the learning side can slice
    /// them by name; simulator ground truth follows and is NaN where the hardware cannot know
    /// it; the environment condition is repeated per row so one file is self-describing.
    pub struct SampleRecord {
        /// Control cycle.
        #[npy("", Index)]
        pub cycle: u64,
        /// Time since the start of the trial, s.
        #[npy("s", Time)]
        pub time_s: f64,
        /// Slave θres joint 1, rad.
        #[npy("rad", Observation)]
        pub theta_s1: f64,
        /// Slave θres joint 2, rad.
        #[npy("rad", Observation)]
        pub theta_s2: f64,
        /// Slave θres joint 3 (absolute, from the vertical), rad.
        #[npy("rad", Observation)]
        pub theta_s3: f64,
        /// Slave θ̇res joint 1, rad/s.
        #[npy("rad/s", Observation)]
        pub dtheta_s1: f64,
        /// Slave θ̇res joint 2, rad/s.
        #[npy("rad/s", Observation)]
        pub dtheta_s2: f64,
        /// Slave θ̇res joint 3, rad/s.
        #[npy("rad/s", Observation)]
        pub dtheta_s3: f64,
        /// Slave τres joint 1, N·m.
        #[npy("N·m", Observation)]
        pub tau_s1: f64,
        /// Slave τres joint 2, N·m.
        #[npy("N·m", Observation)]
        pub tau_s2: f64,
        /// Slave τres joint 3, N·m.
        #[npy("N·m", Observation)]
        pub tau_s3: f64,
        /// Master θres joint 1, rad.
        #[npy("rad", Action)]
        pub theta_m1: f64,
        /// Master θres joint 2, rad.
        #[npy("rad", Action)]
        pub theta_m2: f64,
        /// Master θres joint 3, rad.
        #[npy("rad", Action)]
        pub theta_m3: f64,
        /// Master θ̇res joint 1, rad/s.
        #[npy("rad/s", Action)]
        pub dtheta_m1: f64,
        /// Master θ̇res joint 2, rad/s.
        #[npy("rad/s", Action)]
        pub dtheta_m2: f64,
        /// Master θ̇res joint 3, rad/s.
        #[npy("rad/s", Action)]
        pub dtheta_m3: f64,
        /// Master τres joint 1, N·m.
        #[npy("N·m", Action)]
        pub tau_m1: f64,
        /// Master τres joint 2, N·m.
        #[npy("N·m", Action)]
        pub tau_m2: f64,
        /// Master τres joint 3, N·m.
        #[npy("N·m", Action)]
        pub tau_m3: f64,
        /// Slave motor torque joint 1, N·m.
        #[npy("N·m", Motor)]
        pub motor_s1: f64,
        /// Slave motor torque joint 2, N·m.
        #[npy("N·m", Motor)]
        pub motor_s2: f64,
        /// Slave motor torque joint 3, N·m.
        #[npy("N·m", Motor)]
        pub motor_s3: f64,
        /// Master motor torque joint 1, N·m.
        #[npy("N·m", Motor)]
        pub motor_m1: f64,
        /// Master motor torque joint 2, N·m.
        #[npy("N·m", Motor)]
        pub motor_m2: f64,
        /// Master motor torque joint 3, N·m.
        #[npy("N·m", Motor)]
        pub motor_m3: f64,
        /// Operator hand force at the master tip, x, N.
        #[npy("N", GroundTruth)]
        pub f_op_x: f64,
        /// Operator hand force at the master tip, y, N.
        #[npy("N", GroundTruth)]
        pub f_op_y: f64,
        /// Operator hand force at the master tip, z, N.
        #[npy("N", GroundTruth)]
        pub f_op_z: f64,
        /// Environment force on the slave tool, x, N.
        #[npy("N", GroundTruth)]
        pub f_env_x: f64,
        /// Environment force on the slave tool, y, N.
        #[npy("N", GroundTruth)]
        pub f_env_y: f64,
        /// Environment force on the slave tool, z, N.
        #[npy("N", GroundTruth)]
        pub f_env_z: f64,
        /// Slave tool tip, x, m.
        #[npy("m", GroundTruth)]
        pub tip_s_x: f64,
        /// Slave tool tip, y, m.
        #[npy("m", GroundTruth)]
        pub tip_s_y: f64,
        /// Slave tool tip, z, m.
        #[npy("m", GroundTruth)]
        pub tip_s_z: f64,
        /// Master tip, x, m.
        #[npy("m", GroundTruth)]
        pub tip_m_x: f64,
        /// Master tip, y, m.
        #[npy("m", GroundTruth)]
        pub tip_m_y: f64,
        /// Master tip, z, m.
        #[npy("m", GroundTruth)]
        pub tip_m_z: f64,
        /// Operator's planned tip, x, m.
        #[npy("m", GroundTruth)]
        pub plan_x: f64,
        /// Operator's planned tip, y, m.
        #[npy("m", GroundTruth)]
        pub plan_y: f64,
        /// Operator's planned tip, z, m.
        #[npy("m", GroundTruth)]
        pub plan_z: f64,
        /// Normal force between tool and paper, N.
        #[npy("N", GroundTruth)]
        pub f_paper: f64,
        /// Paper height above the table, m.
        #[npy("m", Condition)]
        pub paper_height_m: f64,
        /// Ruler inclination (drawing only, else NaN), degrees.
        #[npy("deg", Condition)]
        pub inclination_deg: f64,
        /// Depth shift of the ruler's reference line from B (drawing only, else NaN), m.
        #[npy("m", Condition)]
        pub line_shift_m: f64,
        /// `ControlMode` as u32.
        #[npy("", Status)]
        pub mode: u32,
        /// `FaultFlags` bits of the cycle.
        #[npy("", Status)]
        pub faults: u32,
        /// 1 if the tool marked (or erased) the paper this cycle.
        #[npy("", GroundTruth)]
        pub marking: u32,
        /// Index of the operator's plan segment.
        #[npy("", GroundTruth)]
        pub plan_segment: u32,
    }
    appended {
        /// Slave command θ joint 1 (what the slave half of the 4ch law tracked: the master's
        /// response in teleoperation, the model's command autonomously), rad.
        #[npy("rad", Command)]
        pub theta_cmd1: f64,
        /// Slave command θ joint 2, rad.
        #[npy("rad", Command)]
        pub theta_cmd2: f64,
        /// Slave command θ joint 3, rad.
        #[npy("rad", Command)]
        pub theta_cmd3: f64,
        /// Slave command θ̇ joint 1, rad/s.
        #[npy("rad/s", Command)]
        pub dtheta_cmd1: f64,
        /// Slave command θ̇ joint 2, rad/s.
        #[npy("rad/s", Command)]
        pub dtheta_cmd2: f64,
        /// Slave command θ̇ joint 3, rad/s.
        #[npy("rad/s", Command)]
        pub dtheta_cmd3: f64,
        /// Slave command τ joint 1, N·m.
        #[npy("N·m", Command)]
        pub tau_cmd1: f64,
        /// Slave command τ joint 2, N·m.
        #[npy("N·m", Command)]
        pub tau_cmd2: f64,
        /// Slave command τ joint 3, N·m.
        #[npy("N·m", Command)]
        pub tau_cmd3: f64,
        /// The model's newest prediction θ joint 1 (NaN before its first and in
        /// teleoperation), rad.
        #[npy("rad", Prediction)]
        pub theta_pred1: f64,
        /// Model prediction θ joint 2, rad.
        #[npy("rad", Prediction)]
        pub theta_pred2: f64,
        /// Model prediction θ joint 3, rad.
        #[npy("rad", Prediction)]
        pub theta_pred3: f64,
        /// Model prediction θ̇ joint 1, rad/s.
        #[npy("rad/s", Prediction)]
        pub dtheta_pred1: f64,
        /// Model prediction θ̇ joint 2, rad/s.
        #[npy("rad/s", Prediction)]
        pub dtheta_pred2: f64,
        /// Model prediction θ̇ joint 3, rad/s.
        #[npy("rad/s", Prediction)]
        pub dtheta_pred3: f64,
        /// Model prediction τ joint 1, N·m.
        #[npy("N·m", Prediction)]
        pub tau_pred1: f64,
        /// Model prediction τ joint 2, N·m.
        #[npy("N·m", Prediction)]
        pub tau_pred2: f64,
        /// Model prediction τ joint 3, N·m.
        #[npy("N·m", Prediction)]
        pub tau_pred3: f64,
        /// Model predictions taken so far (0 before the first and in teleoperation): where it
        /// changes, a new 20 ms prediction applies from that cycle on.
        #[npy("", Prediction)]
        pub model_steps: u64,
    }
}

npy_record! {
    /// One mark on the paper: a cycle in which the tool (pen, pencil or eraser) touched it
    /// and left (or removed) ink. Saved by the simulator as `trace.npy`; the judges read it.
    pub struct TraceRecord {
        /// Control cycle of the mark: the instant that ends the period in which the tool
        /// marked, so the mark joins `samples.npy`'s row of the same `cycle` (its tip and
        /// `f_paper` are this mark's position and force).
        #[npy("", Index)]
        pub cycle: u64,
        /// Tool-tip position, x, m.
        #[npy("m", GroundTruth)]
        pub x_m: f64,
        /// Tool-tip position, y, m.
        #[npy("m", GroundTruth)]
        pub y_m: f64,
        /// Tool-tip position, z, m.
        #[npy("m", GroundTruth)]
        pub z_m: f64,
        /// Normal force on the paper, N.
        #[npy("N", GroundTruth)]
        pub normal_force_n: f64,
    }
}

// A record without padding has the same layout in Rust and in the file.
const _: () = assert!(core::mem::size_of::<SampleRecord>() == 528);
const _: () = assert!(core::mem::size_of::<TraceRecord>() == 40);

/// `(paper_height_m, inclination_deg, line_shift_m)` of a condition, NaN where the task has no
/// such parameter.
pub fn condition_columns(c: &Condition) -> [f64; 3] {
    match *c {
        Condition::Drawing {
            inclination_deg,
            line,
        } => {
            let shift = match line {
                ReferenceLine::A => -DRAWING_LINE_SHIFT_M,
                ReferenceLine::B => 0.0,
                ReferenceLine::C => DRAWING_LINE_SHIFT_M,
            };
            [geometry::paper_height_m(c), inclination_deg, shift]
        }
        Condition::Erasing { .. } | Condition::Writing { .. } => {
            [geometry::paper_height_m(c), f64::NAN, f64::NAN]
        }
    }
}

impl SampleRecord {
    /// The row of one cycle: the controller's state, the simulator's ground truth if there is
    /// one (NaN columns and zero flags otherwise), the trial condition and its time.
    pub fn new(
        time_s: f64,
        state: &BilateralState,
        world: Option<&WorldSample>,
        condition: &Condition,
    ) -> Self {
        let (s, m) = (&state.slave, &state.master);
        let nan3 = [f64::NAN; 3];
        let w = world.copied();
        let v3 = |f: fn(&WorldSample) -> [f64; 3]| w.as_ref().map_or(nan3, f);
        let (fo, fe) = (v3(|w| w.operator_force_n), v3(|w| w.environment_force_n));
        let (ts, tm, pl) = (
            v3(|w| w.slave_tip_m),
            v3(|w| w.master_tip_m),
            v3(|w| w.planned_tip_m),
        );
        let [paper_height_m, inclination_deg, line_shift_m] = condition_columns(condition);
        Self {
            cycle: state.cycle,
            time_s,
            theta_s1: s.theta_rad[0],
            theta_s2: s.theta_rad[1],
            theta_s3: s.theta_rad[2],
            dtheta_s1: s.dtheta_rad_s[0],
            dtheta_s2: s.dtheta_rad_s[1],
            dtheta_s3: s.dtheta_rad_s[2],
            tau_s1: s.tau_nm[0],
            tau_s2: s.tau_nm[1],
            tau_s3: s.tau_nm[2],
            theta_m1: m.theta_rad[0],
            theta_m2: m.theta_rad[1],
            theta_m3: m.theta_rad[2],
            dtheta_m1: m.dtheta_rad_s[0],
            dtheta_m2: m.dtheta_rad_s[1],
            dtheta_m3: m.dtheta_rad_s[2],
            tau_m1: m.tau_nm[0],
            tau_m2: m.tau_nm[1],
            tau_m3: m.tau_nm[2],
            motor_s1: state.slave_motor_torque_nm[0],
            motor_s2: state.slave_motor_torque_nm[1],
            motor_s3: state.slave_motor_torque_nm[2],
            motor_m1: state.master_motor_torque_nm[0],
            motor_m2: state.master_motor_torque_nm[1],
            motor_m3: state.master_motor_torque_nm[2],
            f_op_x: fo[0],
            f_op_y: fo[1],
            f_op_z: fo[2],
            f_env_x: fe[0],
            f_env_y: fe[1],
            f_env_z: fe[2],
            tip_s_x: ts[0],
            tip_s_y: ts[1],
            tip_s_z: ts[2],
            tip_m_x: tm[0],
            tip_m_y: tm[1],
            tip_m_z: tm[2],
            plan_x: pl[0],
            plan_y: pl[1],
            plan_z: pl[2],
            f_paper: w.map_or(f64::NAN, |w| w.paper_normal_force_n),
            paper_height_m,
            inclination_deg,
            line_shift_m,
            mode: state.mode,
            faults: state.faults,
            marking: w.map_or(0, |w| w.marking),
            plan_segment: w.map_or(0, |w| w.plan_segment),
            theta_cmd1: state.slave_command.theta_rad[0],
            theta_cmd2: state.slave_command.theta_rad[1],
            theta_cmd3: state.slave_command.theta_rad[2],
            dtheta_cmd1: state.slave_command.dtheta_rad_s[0],
            dtheta_cmd2: state.slave_command.dtheta_rad_s[1],
            dtheta_cmd3: state.slave_command.dtheta_rad_s[2],
            tau_cmd1: state.slave_command.tau_nm[0],
            tau_cmd2: state.slave_command.tau_nm[1],
            tau_cmd3: state.slave_command.tau_nm[2],
            theta_pred1: state.model_prediction.theta_rad[0],
            theta_pred2: state.model_prediction.theta_rad[1],
            theta_pred3: state.model_prediction.theta_rad[2],
            dtheta_pred1: state.model_prediction.dtheta_rad_s[0],
            dtheta_pred2: state.model_prediction.dtheta_rad_s[1],
            dtheta_pred3: state.model_prediction.dtheta_rad_s[2],
            tau_pred1: state.model_prediction.tau_nm[0],
            tau_pred2: state.model_prediction.tau_nm[1],
            tau_pred3: state.model_prediction.tau_nm[2],
            model_steps: state.model_steps,
        }
    }

    /// Slave θres, rad.
    pub fn theta_s(&self) -> [f64; 3] {
        [self.theta_s1, self.theta_s2, self.theta_s3]
    }
    /// Master θres, rad.
    pub fn theta_m(&self) -> [f64; 3] {
        [self.theta_m1, self.theta_m2, self.theta_m3]
    }
    /// Slave τres, N·m.
    pub fn tau_s(&self) -> [f64; 3] {
        [self.tau_s1, self.tau_s2, self.tau_s3]
    }
    /// Master τres, N·m.
    pub fn tau_m(&self) -> [f64; 3] {
        [self.tau_m1, self.tau_m2, self.tau_m3]
    }
    /// Slave motor torque sent, N·m.
    pub fn motor_s(&self) -> [f64; 3] {
        [self.motor_s1, self.motor_s2, self.motor_s3]
    }
    /// Slave command θ (what the slave tracked), rad.
    pub fn theta_cmd(&self) -> [f64; 3] {
        [self.theta_cmd1, self.theta_cmd2, self.theta_cmd3]
    }
    /// Slave command τ, N·m.
    pub fn tau_cmd(&self) -> [f64; 3] {
        [self.tau_cmd1, self.tau_cmd2, self.tau_cmd3]
    }
    /// The model's prediction θ (NaN before the first and in teleoperation), rad.
    pub fn theta_pred(&self) -> [f64; 3] {
        [self.theta_pred1, self.theta_pred2, self.theta_pred3]
    }
    /// The model's prediction τ, N·m.
    pub fn tau_pred(&self) -> [f64; 3] {
        [self.tau_pred1, self.tau_pred2, self.tau_pred3]
    }
    /// The row of each model prediction, the cycle it applied from (none in teleoperation).
    pub fn prediction_rows(samples: &[Self]) -> impl Iterator<Item = &Self> {
        samples
            .chunk_by(|a, b| a.model_steps == b.model_steps)
            .map(|c| &c[0])
            .filter(|r| r.model_steps > 0)
    }
    /// What the slave tracked in position, rad: the recorded command, or the master's θres in
    /// a recording from before the command was recorded (teleoperation, where they are equal).
    pub fn theta_command(&self) -> [f64; 3] {
        if self.theta_cmd1.is_nan() {
            self.theta_m()
        } else {
            self.theta_cmd()
        }
    }
    /// What the slave tracked in force, N·m (as [`Self::theta_command`]).
    pub fn tau_command(&self) -> [f64; 3] {
        if self.tau_cmd1.is_nan() {
            self.tau_m()
        } else {
            self.tau_cmd()
        }
    }
    /// Slave tool tip (simulator ground truth; NaN on hardware), m.
    pub fn tip_s(&self) -> [f64; 3] {
        [self.tip_s_x, self.tip_s_y, self.tip_s_z]
    }
}

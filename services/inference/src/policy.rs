//! What each model kind reads and commands (PAPER-NOTES, "Autonomous operation"):
//! S2S predicts the slave and commands it, S2M predicts the master from the measured slave,
//! SM2SM predicts both and feeds its own master prediction back as the virtual master.

use crate::contract::ModelKind;
use crate::session::{ModelSession, StepError};
use shared::msg::RobotState;

/// A model that takes one step: physical input values in, physical predictions out.
pub trait StepModel {
    /// The model's kind.
    fn kind(&self) -> ModelKind;
    /// One step.
    fn step(&mut self, input: &[f64]) -> Result<&[f64], StepError>;
    /// Zero the recurrent state.
    fn reset(&mut self);
    /// Times the first input of a trial is fed before the step whose output is the first
    /// command (the contract's `bilateral.prime_steps`; 0: none).
    fn prime_steps(&self) -> u32 {
        0
    }
}

impl StepModel for ModelSession {
    fn kind(&self) -> ModelKind {
        self.contract().kind
    }
    fn step(&mut self, input: &[f64]) -> Result<&[f64], StepError> {
        ModelSession::step(self, input)
    }
    fn reset(&mut self) {
        ModelSession::reset(self)
    }
    fn prime_steps(&self) -> u32 {
        self.contract().prime_steps
    }
}

fn put(robot: &RobotState, out: &mut [f64]) {
    out[0..3].copy_from_slice(&robot.theta_rad);
    out[3..6].copy_from_slice(&robot.dtheta_rad_s);
    out[6..9].copy_from_slice(&robot.tau_nm);
}

fn take(values: &[f64]) -> RobotState {
    RobotState {
        theta_rad: [values[0], values[1], values[2]],
        dtheta_rad_s: [values[3], values[4], values[5]],
        tau_nm: [values[6], values[7], values[8]],
    }
}

/// The mirror of a slave state: same motion, the opposite force (action = reaction).
fn mirrored(slave: &RobotState) -> RobotState {
    RobotState {
        tau_nm: slave.tau_nm.map(|t| -t),
        ..*slave
    }
}

/// A model and the state it carries between steps.
#[derive(Debug)]
pub struct Policy<M> {
    model: M,
    input: [f64; 18],
    virtual_master: Option<RobotState>,
    steps: u64,
}

impl<M: StepModel> Policy<M> {
    /// A policy at the start of a trial.
    pub fn new(model: M) -> Self {
        Self {
            model,
            input: [0.0; 18],
            virtual_master: None,
            steps: 0,
        }
    }

    /// Back to the start of a trial.
    pub fn reset(&mut self) {
        self.model.reset();
        self.virtual_master = None;
        self.steps = 0;
    }

    /// Steps taken since the start.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// One step from the measured slave state; returns the slave's command values.
    pub fn step(&mut self, slave: &RobotState) -> Result<RobotState, StepError> {
        let kind = self.model.kind();
        put(slave, &mut self.input[0..9]);
        let n = if kind == ModelKind::Sm2sm {
            // The first step has no prediction yet: the master of a synchronised pair at rest
            // is where the slave is, pushing back with the opposite force.
            let master = self.virtual_master.unwrap_or_else(|| mirrored(slave));
            put(&master, &mut self.input[9..18]);
            18
        } else {
            9
        };
        if self.steps == 0 {
            // Priming (onnx/CONTRACT.md): from zero state, the first input P times, outputs
            // unused, so the first command comes from a settled state as in training.
            for _ in 0..self.model.prime_steps() {
                self.model.step(&self.input[..n])?;
            }
        }
        let prediction = self.model.step(&self.input[..n])?;
        let command = match kind {
            ModelKind::S2s => mirrored(&take(&prediction[0..9])),
            ModelKind::S2m => take(&prediction[0..9]),
            ModelKind::Sm2sm => take(&prediction[9..18]),
        };
        if kind == ModelKind::Sm2sm {
            self.virtual_master = Some(command);
        }
        self.steps += 1;
        Ok(command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records its inputs and answers input + 1 (checks what the policy feeds and takes; the
    /// ONNX path itself is tested against real models in tests/).
    struct Echo {
        kind: ModelKind,
        seen: Vec<Vec<f64>>,
        out: Vec<f64>,
        prime: u32,
    }

    impl StepModel for Echo {
        fn kind(&self) -> ModelKind {
            self.kind
        }
        fn step(&mut self, input: &[f64]) -> Result<&[f64], StepError> {
            self.seen.push(input.to_vec());
            self.out = input.iter().map(|x| x + 1.0).collect();
            Ok(&self.out)
        }
        fn reset(&mut self) {}
        fn prime_steps(&self) -> u32 {
            self.prime
        }
    }

    fn slave() -> RobotState {
        RobotState {
            theta_rad: [0.1, 0.2, 0.3],
            dtheta_rad_s: [1.0, 2.0, 3.0],
            tau_nm: [0.01, 0.02, 0.03],
        }
    }

    fn policy(kind: ModelKind) -> Policy<Echo> {
        Policy::new(Echo {
            kind,
            seen: vec![],
            out: vec![],
            prime: 0,
        })
    }

    #[test]
    fn priming_feeds_the_first_input_before_the_first_command_once_per_trial() {
        let mut p = policy(ModelKind::Sm2sm);
        p.model.prime = 3;
        let first = p.step(&slave()).unwrap();
        // 3 priming steps and the commanding one, all on the first input (virtual master =
        // mirrored slave: the priming outputs are not fed back).
        assert_eq!(p.model().seen.len(), 4);
        assert!(p.model().seen.iter().all(|s| s == &p.model().seen[0]));
        assert_eq!(&p.model().seen[0][15..18], &[-0.01, -0.02, -0.03]);
        assert_eq!(first.theta_rad, [1.1, 1.2, 1.3]);
        assert_eq!(p.steps(), 1);
        p.step(&slave()).unwrap();
        assert_eq!(p.model().seen.len(), 5, "no priming after the first step");
        p.reset();
        p.step(&slave()).unwrap();
        assert_eq!(p.model().seen.len(), 9, "a new trial is primed again");
    }

    #[test]
    fn s2s_commands_the_predicted_slave_with_the_mirrored_force() {
        let mut p = policy(ModelKind::S2s);
        let c = p.step(&slave()).unwrap();
        assert_eq!(c.theta_rad, [1.1, 1.2, 1.3]);
        assert_eq!(c.tau_nm, [-1.01, -1.02, -1.03]);
        assert_eq!(p.model().seen[0].len(), 9);
    }

    #[test]
    fn s2m_commands_the_predicted_master() {
        let mut p = policy(ModelKind::S2m);
        let c = p.step(&slave()).unwrap();
        assert_eq!(c.dtheta_rad_s, [2.0, 3.0, 4.0]);
        assert_eq!(c.tau_nm, [1.01, 1.02, 1.03]);
    }

    #[test]
    fn sm2sm_feeds_its_master_prediction_back() {
        let mut p = policy(ModelKind::Sm2sm);
        let first = p.step(&slave()).unwrap();
        // First step: virtual master = slave motion with the opposite force.
        assert_eq!(&p.model().seen[0][9..12], &[0.1, 0.2, 0.3]);
        assert_eq!(&p.model().seen[0][15..18], &[-0.01, -0.02, -0.03]);
        // Echo predicts master = virtual master + 1.
        assert_eq!(first.theta_rad, [1.1, 1.2, 1.3]);
        p.step(&slave()).unwrap();
        assert_eq!(&p.model().seen[1][9..12], &first.theta_rad);
        assert_eq!(&p.model().seen[1][0..3], &[0.1, 0.2, 0.3]);
        p.reset();
        p.step(&slave()).unwrap();
        assert_eq!(&p.model().seen[2][9..12], &[0.1, 0.2, 0.3]);
    }
}

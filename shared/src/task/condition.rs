//! Tasks and their environment conditions, parsed from `key=value[,key=value]`.

use super::geometry;
use crate::kinematics::TouchKinematics;
use crate::params::SafetyLimits;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Letters in a row a demonstration trial writes (PAPER-NOTES: 4 per trial).
pub const DEMONSTRATION_LETTERS: usize = 4;
/// Letters in a row a validation run must write (PAPER-NOTES: 5).
pub const VALIDATION_LETTERS: usize = 5;

/// The paper's three tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Experiment 1: draw a line along a ruler with a mechanical pencil.
    Drawing,
    /// Experiment 2: erase a line by reciprocating an eraser.
    Erasing,
    /// Experiment 3: write "A" or "B" repeatedly with a ballpoint pen.
    Writing,
}

/// A letter of the writing task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Letter {
    /// "A": left diagonal, right diagonal, crossbar.
    A,
    /// "B": vertical stem, then both bowls in one stroke.
    B,
}

/// Ruler position of the drawing task: B is the learned one, A and C are shifted ∓0.8 cm in
/// depth (towards / away from the robot base).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ReferenceLine {
    /// 0.8 cm nearer the base than B.
    A,
    /// The learned position.
    B,
    /// 0.8 cm farther from the base than B.
    C,
}

/// The environment of one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "task", rename_all = "lowercase")]
pub enum Condition {
    /// Ruler inclination (degrees, counter-clockwise seen from above) and position.
    Drawing {
        /// Inclination of the ruler edge, degrees.
        inclination_deg: f64,
        /// Which reference line the ruler's pivot sits on.
        line: ReferenceLine,
    },
    /// Paper height above the table.
    Erasing {
        /// Paper height, m.
        paper_height_m: f64,
    },
    /// Paper height and the letter to write.
    Writing {
        /// Paper height, m.
        paper_height_m: f64,
        /// Letter.
        letter: Letter,
    },
}

/// Why a task name or condition string was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConditionError {
    /// Unknown task name.
    #[error("unknown task {0:?}: expected drawing, erasing or writing")]
    UnknownTask(String),
    /// A part of the condition is not `key=value`.
    #[error("condition part {0:?} is not key=value")]
    Syntax(String),
    /// A key the task does not have.
    #[error("the {task} task has no condition key {key:?} (it takes {expected})")]
    UnknownKey {
        /// Task name.
        task: Task,
        /// Offending key.
        key: String,
        /// Keys the task takes.
        expected: &'static str,
    },
    /// A key given twice (which one was meant?).
    #[error("condition key {0:?} is given twice: give each key once")]
    DuplicateKey(String),
    /// A value that does not parse or is outside its range.
    #[error("{key}={value:?} is invalid: {reason}")]
    BadValue {
        /// Key.
        key: &'static str,
        /// Given value.
        value: String,
        /// Why.
        reason: String,
    },
    /// The condition puts the task outside the robot's workspace.
    #[error("{condition} is outside the slave's workspace: {reason}")]
    OutOfWorkspace {
        /// The condition, as `key=value`.
        condition: String,
        /// Which point cannot be reached and why.
        reason: String,
    },
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Task::Drawing => "drawing",
            Task::Erasing => "erasing",
            Task::Writing => "writing",
        })
    }
}

impl std::str::FromStr for Task {
    type Err = ConditionError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "drawing" => Ok(Task::Drawing),
            "erasing" => Ok(Task::Erasing),
            "writing" => Ok(Task::Writing),
            other => Err(ConditionError::UnknownTask(other.to_string())),
        }
    }
}

impl Task {
    /// Length of one demonstration trial (PAPER-NOTES), s.
    pub fn demonstration_duration_s(self) -> f64 {
        match self {
            Task::Drawing => 3.0,
            Task::Erasing => 10.0,
            Task::Writing => 15.0,
        }
    }

    /// Length of one validation trial, s (PAPER-NOTES: drawing as demonstrated, erasing 8 s,
    /// writing long enough for five letters in a row).
    pub fn validation_duration_s(self) -> f64 {
        match self {
            Task::Drawing => 3.0,
            Task::Erasing => 8.0,
            Task::Writing => 20.0,
        }
    }

    /// The paper's validation protocol in one sentence.
    pub fn validation_protocol(self) -> &'static str {
        match self {
            Task::Drawing => "ruler at −30° … 80° every 10°, on reference lines A, B (learned) and C (∓0.8 cm); success = a line of ≥ 5 cm along the ruler edge",
            Task::Erasing => "paper at 35, 45, 55, 65, 75 mm (45 and 65 unseen), 8 s; success = every reversal inside the success band and no stop",
            Task::Writing => "paper at 55 and 65 mm, letters A and B; success = the letter five times in a row inside its outline in stroke order",
        }
    }

    /// The paper's validation conditions, in sweep order.
    pub fn validation_conditions(self) -> Vec<Condition> {
        match self {
            Task::Drawing => (-3..=8)
                .flat_map(|k| {
                    [ReferenceLine::A, ReferenceLine::B, ReferenceLine::C].map(|line| {
                        Condition::Drawing {
                            inclination_deg: f64::from(k * 10),
                            line,
                        }
                    })
                })
                .collect(),
            Task::Erasing => [0.035, 0.045, 0.055, 0.065, 0.075]
                .iter()
                .map(|&h| Condition::Erasing { paper_height_m: h })
                .collect(),
            Task::Writing => [0.055, 0.065]
                .iter()
                .flat_map(|&h| {
                    [Letter::A, Letter::B].map(|letter| Condition::Writing {
                        paper_height_m: h,
                        letter,
                    })
                })
                .collect(),
        }
    }

    /// The paper's demonstration conditions; trials cycle through them in this order.
    pub fn demonstration_conditions(self) -> Vec<Condition> {
        match self {
            Task::Drawing => [0.0, 20.0, 40.0]
                .iter()
                .map(|&a| Condition::Drawing {
                    inclination_deg: a,
                    line: ReferenceLine::B,
                })
                .collect(),
            Task::Erasing => [0.035, 0.055, 0.075]
                .iter()
                .map(|&h| Condition::Erasing { paper_height_m: h })
                .collect(),
            Task::Writing => [0.035, 0.055, 0.075]
                .iter()
                .flat_map(|&h| {
                    [Letter::A, Letter::B].map(|letter| Condition::Writing {
                        paper_height_m: h,
                        letter,
                    })
                })
                .collect(),
        }
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Condition::Drawing {
                inclination_deg,
                line,
            } => write!(f, "inclination={inclination_deg},line={line:?}"),
            Condition::Erasing { paper_height_m } => {
                write!(f, "height={}", fmt_mm(*paper_height_m))
            }
            Condition::Writing {
                paper_height_m,
                letter,
            } => write!(f, "height={},letter={letter:?}", fmt_mm(*paper_height_m)),
        }
    }
}

fn fmt_mm(m: f64) -> String {
    let mm = m * 1000.0;
    if (mm - mm.round()).abs() < 1e-9 {
        format!("{}", mm.round() as i64)
    } else {
        format!("{mm}")
    }
}

fn parse_f64(key: &'static str, value: &str) -> Result<f64, ConditionError> {
    let v: f64 = value.trim().parse().map_err(|_| ConditionError::BadValue {
        key,
        value: value.to_string(),
        reason: "not a number".into(),
    })?;
    if !v.is_finite() {
        return Err(ConditionError::BadValue {
            key,
            value: value.to_string(),
            reason: "not finite".into(),
        });
    }
    Ok(v)
}

fn range(
    key: &'static str,
    value: &str,
    v: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), ConditionError> {
    if v < lo || v > hi {
        return Err(ConditionError::BadValue {
            key,
            value: value.to_string(),
            reason: format!("must lie in {lo}..{hi} {unit}"),
        });
    }
    Ok(())
}

impl Condition {
    /// The task this condition belongs to.
    pub fn task(&self) -> Task {
        match self {
            Condition::Drawing { .. } => Task::Drawing,
            Condition::Erasing { .. } => Task::Erasing,
            Condition::Writing { .. } => Task::Writing,
        }
    }

    /// Parses `key=value[,key=value]` for `task`. Keys left out take the learned condition
    /// (drawing: inclination=0, line=B; erasing and writing: height=55, letter=A).
    /// Heights are in mm, inclinations in degrees. The result is checked against the workspace.
    pub fn parse(task: Task, text: &str) -> Result<Self, ConditionError> {
        let mut cond = match task {
            Task::Drawing => Condition::Drawing {
                inclination_deg: 0.0,
                line: ReferenceLine::B,
            },
            Task::Erasing => Condition::Erasing {
                paper_height_m: 0.055,
            },
            Task::Writing => Condition::Writing {
                paper_height_m: 0.055,
                letter: Letter::A,
            },
        };
        let mut seen: Vec<&str> = Vec::with_capacity(4);
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| ConditionError::Syntax(part.to_string()))?;
            let (key, value) = (key.trim(), value.trim());
            if seen.contains(&key) {
                return Err(ConditionError::DuplicateKey(key.to_string()));
            }
            seen.push(key);
            match (&mut cond, key) {
                (
                    Condition::Drawing {
                        inclination_deg, ..
                    },
                    "inclination",
                ) => {
                    let v = parse_f64("inclination", value)?;
                    range("inclination", value, v, -90.0, 90.0, "degrees")?;
                    *inclination_deg = v;
                }
                (Condition::Drawing { line, .. }, "line") => {
                    *line = match value {
                        "A" | "a" => ReferenceLine::A,
                        "B" | "b" => ReferenceLine::B,
                        "C" | "c" => ReferenceLine::C,
                        _ => {
                            return Err(ConditionError::BadValue {
                                key: "line",
                                value: value.to_string(),
                                reason: "expected A, B or C".into(),
                            })
                        }
                    };
                }
                (Condition::Erasing { paper_height_m }, "height")
                | (Condition::Writing { paper_height_m, .. }, "height") => {
                    let v = parse_f64("height", value)?;
                    range("height", value, v, 0.0, 300.0, "mm")?;
                    *paper_height_m = v / 1000.0;
                }
                (Condition::Writing { letter, .. }, "letter") => {
                    *letter = match value {
                        "A" | "a" => Letter::A,
                        "B" | "b" => Letter::B,
                        _ => {
                            return Err(ConditionError::BadValue {
                                key: "letter",
                                value: value.to_string(),
                                reason: "expected A or B".into(),
                            })
                        }
                    };
                }
                (_, key) => {
                    return Err(ConditionError::UnknownKey {
                        task,
                        key: key.to_string(),
                        expected: match task {
                            Task::Drawing => "inclination=DEG, line=A|B|C",
                            Task::Erasing => "height=MM",
                            Task::Writing => "height=MM, letter=A|B",
                        },
                    })
                }
            }
        }
        cond.check_workspace(&TouchKinematics::TOUCH, &SafetyLimits::DEFAULT)?;
        Ok(cond)
    }

    /// Checks that every point the task needs (start, ruler edge, line ends, letter outline)
    /// is reachable inside the soft joint limits.
    pub fn check_workspace(
        &self,
        kin: &TouchKinematics,
        limits: &SafetyLimits,
    ) -> Result<(), ConditionError> {
        for (what, p) in geometry::key_points(self) {
            let fail = |reason: String| ConditionError::OutOfWorkspace {
                condition: self.to_string(),
                reason: format!("{what} at ({:.3}, {:.3}, {:.3}) m: {reason}", p.x, p.y, p.z),
            };
            let q = kin.inverse(&p).map_err(|e| fail(e.to_string()))?;
            for (j, &qj) in q.iter().enumerate() {
                if qj < limits.joint_min_rad[j] || qj > limits.joint_max_rad[j] {
                    return Err(fail(format!(
                        "joint {} would be at {qj:.3} rad, limits {:.2}..{:.2}",
                        j + 1,
                        limits.joint_min_rad[j],
                        limits.joint_max_rad[j]
                    )));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_validation_condition_is_reachable_and_round_trips() {
        for task in [Task::Drawing, Task::Erasing, Task::Writing] {
            let all = task.validation_conditions();
            let expected = match task {
                Task::Drawing => 36,
                Task::Erasing => 5,
                Task::Writing => 4,
            };
            assert_eq!(all.len(), expected, "{task}");
            for c in all {
                let back = Condition::parse(task, &c.to_string())
                    .unwrap_or_else(|e| panic!("{task} {c}: {e}"));
                assert_eq!(back, c);
            }
        }
    }

    #[test]
    fn parses_each_task() {
        assert_eq!(
            Condition::parse(Task::Drawing, "inclination=20,line=C").unwrap(),
            Condition::Drawing {
                inclination_deg: 20.0,
                line: ReferenceLine::C
            }
        );
        assert_eq!(
            Condition::parse(Task::Erasing, "height=45").unwrap(),
            Condition::Erasing {
                paper_height_m: 0.045
            }
        );
        assert_eq!(
            Condition::parse(Task::Writing, "height=65,letter=B").unwrap(),
            Condition::Writing {
                paper_height_m: 0.065,
                letter: Letter::B
            }
        );
    }

    #[test]
    fn display_round_trips() {
        for task in [Task::Drawing, Task::Erasing, Task::Writing] {
            for c in task.demonstration_conditions() {
                assert_eq!(Condition::parse(task, &c.to_string()).unwrap(), c);
            }
        }
    }

    #[test]
    fn rejects_bad_input_with_the_offending_part() {
        assert!(matches!(
            "painting".parse::<Task>(),
            Err(ConditionError::UnknownTask(_))
        ));
        assert!(matches!(
            Condition::parse(Task::Erasing, "letter=A"),
            Err(ConditionError::UnknownKey { .. })
        ));
        assert!(matches!(
            Condition::parse(Task::Drawing, "inclination"),
            Err(ConditionError::Syntax(_))
        ));
        assert!(matches!(
            Condition::parse(Task::Drawing, "inclination=abc"),
            Err(ConditionError::BadValue { .. })
        ));
        assert!(matches!(
            Condition::parse(Task::Drawing, "inclination=120"),
            Err(ConditionError::BadValue { .. })
        ));
        // A key given twice is refused, not silently the last one.
        let e = Condition::parse(Task::Drawing, "inclination=0,line=A,inclination=40").unwrap_err();
        assert!(
            matches!(&e, ConditionError::DuplicateKey(k) if k == "inclination"),
            "{e}"
        );
    }

    #[test]
    fn unreachable_heights_are_out_of_workspace() {
        let e = Condition::parse(Task::Erasing, "height=290").unwrap_err();
        assert!(matches!(e, ConditionError::OutOfWorkspace { .. }), "{e}");
    }

    #[test]
    fn validation_conditions_of_the_paper_are_reachable() {
        for a in (-30..=80).step_by(10) {
            for l in ["A", "B", "C"] {
                Condition::parse(Task::Drawing, &format!("inclination={a},line={l}")).unwrap();
            }
        }
        for h in [35, 45, 55, 65, 75] {
            Condition::parse(Task::Erasing, &format!("height={h}")).unwrap();
            Condition::parse(Task::Writing, &format!("height={h},letter=B")).unwrap();
        }
    }
}

//! The tool fixed to the slave's tip, per task. Tools differ in how they touch the paper:
//! tip radius, contact stiffness, friction, and what counts as leaving a mark.

use shared::task::Task;

/// Which tool the slave holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToolKind {
    /// Mechanical pencil (drawing).
    Pencil,
    /// Eraser block (erasing).
    Eraser,
    /// Ballpoint pen (writing).
    Ballpoint,
}

/// Contact and marking properties of a tool.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tool {
    /// Which tool.
    pub kind: ToolKind,
    /// Radius of the sphere that stands for the tool's tip; the arm's tip point is its centre, m.
    pub tip_radius_m: f64,
    /// Normal contact stiffness against paper on a table, N/m.
    pub stiffness_n_m: f64,
    /// Normal contact damping, N·s/m.
    pub damping_n_s_m: f64,
    /// Coulomb friction coefficient on paper.
    pub paper_friction: f64,
    /// Coulomb friction coefficient against the ruler's plastic.
    pub ruler_friction: f64,
    /// Paper normal force above which the tool leaves a mark (ink) or erases, N.
    pub mark_threshold_n: f64,
}

impl Tool {
    /// The tool of `task` (PAPER-NOTES: pencil, eraser, ballpoint).
    pub fn for_task(task: Task) -> Self {
        match task {
            // Graphite needs a little pressure to leave a line.
            Task::Drawing => Self {
                kind: ToolKind::Pencil,
                tip_radius_m: 0.0005,
                stiffness_n_m: 4000.0,
                damping_n_s_m: 40.0,
                paper_friction: 0.2,
                ruler_friction: 0.15,
                mark_threshold_n: 0.1,
            },
            // Rubber on paper: soft contact, lots of friction (the paper: the robot had to use
            // inertia to keep the eraser moving).
            Task::Erasing => Self {
                kind: ToolKind::Eraser,
                tip_radius_m: 0.003,
                stiffness_n_m: 2500.0,
                damping_n_s_m: 40.0,
                paper_friction: 0.7,
                ruler_friction: 0.5,
                mark_threshold_n: 0.05,
            },
            // A ball rolls: little friction, ink at light pressure.
            Task::Writing => Self {
                kind: ToolKind::Ballpoint,
                tip_radius_m: 0.0005,
                stiffness_n_m: 4000.0,
                damping_n_s_m: 40.0,
                paper_friction: 0.1,
                ruler_friction: 0.1,
                mark_threshold_n: 0.1,
            },
        }
    }
}

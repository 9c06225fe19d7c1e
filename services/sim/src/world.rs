//! The objects on the slave's table, built from `shared::task::geometry` (the single source of
//! where things are): the paper plane, the ruler block in the drawing task, and the tool that
//! touches them.

use crate::contact::{sphere_plane, Block, ContactLaw, ContactState};
use crate::tool::Tool;
use nalgebra::{Vector2, Vector3};
use shared::task::geometry::{
    self, Ruler, RULER_BEFORE_PIVOT_M, RULER_HEIGHT_M, RULER_LENGTH_M, RULER_WIDTH_M,
};
use shared::task::Condition;

/// One ink or erase mark: where the tool touched the paper at the end of a cycle (the
/// dataset's `trace.npy` record, so the judges read the simulator's marks as they are).
pub type TraceMark = dataset::TraceRecord;

/// The slave's environment: paper, maybe a ruler, and the tool.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Environment {
    /// The slave's tool.
    pub tool: Tool,
    /// Height of the paper surface, m.
    pub paper_height_m: f64,
    /// The ruler (drawing only).
    pub ruler: Option<Block>,
    paper_law: ContactLaw,
    ruler_law: ContactLaw,
    paper_contact: ContactState,
    ruler_contact: ContactState,
}

/// Forces the environment put on the tool in one sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnvironmentForce {
    /// Total force on the tool tip, N.
    pub force_n: Vector3<f64>,
    /// Normal force of the paper alone, N.
    pub paper_normal_n: f64,
    /// Normal force of the ruler alone, N.
    pub ruler_normal_n: f64,
}

impl Environment {
    /// The table of `condition`.
    pub fn new(condition: &Condition) -> Self {
        let tool = Tool::for_task(condition.task());
        let paper_height_m = geometry::paper_height_m(condition);
        let ruler = match *condition {
            Condition::Drawing {
                inclination_deg,
                line,
            } => {
                let r = Ruler::new(inclination_deg, line);
                Some(Block {
                    origin_m: r.pivot_m,
                    along: r.direction,
                    across: r.normal,
                    along_range_m: [-RULER_BEFORE_PIVOT_M, RULER_LENGTH_M - RULER_BEFORE_PIVOT_M],
                    width_m: RULER_WIDTH_M,
                    base_m: paper_height_m,
                    height_m: RULER_HEIGHT_M,
                })
            }
            _ => None,
        };
        let paper_law = ContactLaw {
            stiffness_n_m: tool.stiffness_n_m,
            damping_n_s_m: tool.damping_n_s_m,
            friction: tool.paper_friction,
        };
        Self {
            tool,
            paper_height_m,
            ruler,
            paper_law,
            ruler_law: ContactLaw {
                friction: tool.ruler_friction,
                ..paper_law
            },
            paper_contact: ContactState::default(),
            ruler_contact: ContactState::default(),
        }
    }

    /// Contact forces on a tool tip centred at `tip` moving at `velocity`.
    #[inline]
    pub fn force(&mut self, tip: &Vector3<f64>, velocity: &Vector3<f64>) -> EnvironmentForce {
        let r = self.tool.tip_radius_m;
        let paper = self.paper_contact.force(
            &self.paper_law,
            sphere_plane(tip, r, self.paper_height_m),
            tip,
            velocity,
        );
        let ruler_touch = self.ruler.as_ref().and_then(|b| b.sphere(tip, r));
        let ruler = self
            .ruler_contact
            .force(&self.ruler_law, ruler_touch, tip, velocity);
        EnvironmentForce {
            force_n: paper.force_n + ruler.force_n,
            paper_normal_n: paper.normal_n,
            ruler_normal_n: ruler.normal_n,
        }
    }

    /// Where a tip centred at `tip` touches the paper, m.
    pub fn paper_point(&self, tip: &Vector3<f64>) -> Vector3<f64> {
        Vector3::new(tip.x, tip.y, self.paper_height_m)
    }

    /// Height of the tip centre when the tool just touches the paper, m.
    pub fn surface_tip_height_m(&self) -> f64 {
        self.paper_height_m + self.tool.tip_radius_m
    }

    /// Horizontal point of a tip centre that just touches the ruler edge at `edge_point`, m.
    pub fn ruler_touch_point(&self, ruler: &Ruler, edge_point: Vector2<f64>) -> Vector2<f64> {
        edge_point - ruler.normal * self.tool.tip_radius_m
    }
}

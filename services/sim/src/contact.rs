//! Penalty contact between the tool's tip sphere and the objects on the table.
//!
//! Normal: spring-damper on the penetration, clamped at zero (objects push, never pull).
//! Tangential: Coulomb friction with true stiction through a tangential spring to an anchor
//! point ("bristle" model): while |F_t| ≤ μ·F_n the tip sticks to its anchor; beyond, the anchor
//! slides so that |F_t| = μ·F_n. Why not a plain tanh-regularised Coulomb law: that creeps at
//! any sub-slip force, so an eraser would never really stop on paper, and stopping under
//! friction is exactly what the paper's erasing failures are.

use nalgebra::{Vector2, Vector3};

/// Tangential stiffness of the stiction spring, N/m (a fraction of a millimetre of pre-slip).
const TANGENTIAL_STIFFNESS_N_M: f64 = 3000.0;
/// Tangential damping while sticking, N·s/m.
const TANGENTIAL_DAMPING_N_S_M: f64 = 8.0;

/// Where a sphere touches an object: unit normal out of the object and penetration depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// Unit normal pointing out of the object, towards the tip centre.
    pub normal: Vector3<f64>,
    /// Penetration depth, m (> 0 when touching).
    pub depth_m: f64,
}

/// Sphere of `radius_m` at `centre` against the half-space z ≤ `height_m` (the paper).
#[inline]
pub fn sphere_plane(centre: &Vector3<f64>, radius_m: f64, height_m: f64) -> Option<Touch> {
    let depth_m = height_m + radius_m - centre.z;
    (depth_m > 0.0).then(|| Touch {
        normal: Vector3::z(),
        depth_m,
    })
}

/// A box standing on the paper, rotated about z: the ruler.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// A corner on the paper's surface, m (x, y).
    pub origin_m: Vector2<f64>,
    /// Unit vector along the box's length.
    pub along: Vector2<f64>,
    /// Unit vector across it (into the body from the edge at `origin`).
    pub across: Vector2<f64>,
    /// Extent along `along`, from the origin, m: [start, end].
    pub along_range_m: [f64; 2],
    /// Width across, m.
    pub width_m: f64,
    /// Height of the base (paper surface), m.
    pub base_m: f64,
    /// Height of the top above the base, m.
    pub height_m: f64,
}

impl Block {
    /// Sphere against this box: the closest point of the box when the centre is outside it,
    /// the shallowest face when it is inside.
    pub fn sphere(&self, centre: &Vector3<f64>, radius_m: f64) -> Option<Touch> {
        let d = Vector2::new(centre.x, centre.y) - self.origin_m;
        let local = Vector3::new(
            d.dot(&self.along),
            d.dot(&self.across),
            centre.z - self.base_m,
        );
        let lo = Vector3::new(self.along_range_m[0], 0.0, 0.0);
        let hi = Vector3::new(self.along_range_m[1], self.width_m, self.height_m);
        let clamped = local.zip_zip_map(&lo, &hi, |v, a, b| v.clamp(a, b));
        let out = local - clamped;
        let dist = out.norm();
        let (normal_local, depth_m) = if dist > 1e-12 {
            if dist >= radius_m {
                return None;
            }
            (out / dist, radius_m - dist)
        } else {
            // Inside: leave through the nearest face (never through the bottom, it is on paper).
            let faces = [
                (local.x - lo.x, Vector3::new(-1.0, 0.0, 0.0)),
                (hi.x - local.x, Vector3::new(1.0, 0.0, 0.0)),
                (local.y - lo.y, Vector3::new(0.0, -1.0, 0.0)),
                (hi.y - local.y, Vector3::new(0.0, 1.0, 0.0)),
                (hi.z - local.z, Vector3::new(0.0, 0.0, 1.0)),
            ];
            let mut best = faces[0];
            for f in &faces[1..] {
                if f.0 < best.0 {
                    best = *f;
                }
            }
            (best.1, best.0 + radius_m)
        };
        let n2 = self.along * normal_local.x + self.across * normal_local.y;
        Some(Touch {
            normal: Vector3::new(n2.x, n2.y, normal_local.z),
            depth_m,
        })
    }
}

/// Normal and friction parameters of one tool–object pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    /// Normal stiffness, N/m.
    pub stiffness_n_m: f64,
    /// Normal damping, N·s/m.
    pub damping_n_s_m: f64,
    /// Coulomb coefficient.
    pub friction: f64,
}

/// The state one contact keeps between sub-steps: its stiction anchor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactState {
    anchor_m: Option<Vector3<f64>>,
}

/// What a contact did in one sub-step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    /// Total force on the tool, N.
    pub force_n: Vector3<f64>,
    /// Normal force magnitude, N (≥ 0).
    pub normal_n: f64,
    /// Whether the tip is sliding (friction at its limit).
    pub slipping: bool,
}

impl ContactState {
    /// Force on a tip at `centre` moving at `velocity` against `touch` (None: not touching,
    /// which releases the anchor).
    pub fn force(
        &mut self,
        law: &ContactLaw,
        touch: Option<Touch>,
        centre: &Vector3<f64>,
        velocity: &Vector3<f64>,
    ) -> ContactForce {
        let Some(t) = touch else {
            self.anchor_m = None;
            return ContactForce::default();
        };
        let vn = velocity.dot(&t.normal);
        let normal_n = (law.stiffness_n_m * t.depth_m - law.damping_n_s_m * vn).max(0.0);
        let anchor = *self.anchor_m.get_or_insert(*centre);
        let mut offset = centre - anchor;
        offset -= t.normal * offset.dot(&t.normal);
        let vt = velocity - t.normal * vn;
        let trial = -offset * TANGENTIAL_STIFFNESS_N_M - vt * TANGENTIAL_DAMPING_N_S_M;
        let limit = law.friction * normal_n;
        let trial_norm = trial.norm();
        let (tangential, slipping) = if trial_norm <= limit {
            (trial, false)
        } else {
            let f = if trial_norm > 0.0 {
                trial * (limit / trial_norm)
            } else {
                Vector3::zeros()
            };
            (f, true)
        };
        if slipping {
            // Re-seat the anchor so the spring alone carries the sliding force.
            self.anchor_m = Some(centre + tangential / TANGENTIAL_STIFFNESS_N_M);
        }
        ContactForce {
            force_n: t.normal * normal_n + tangential,
            normal_n,
            slipping,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ruler() -> Block {
        Block {
            origin_m: Vector2::new(0.0, 0.0),
            along: Vector2::new(1.0, 0.0),
            across: Vector2::new(0.0, 1.0),
            along_range_m: [-0.03, 0.12],
            width_m: 0.03,
            base_m: 0.05,
            height_m: 0.004,
        }
    }

    #[test]
    fn plane_pushes_up_only_when_penetrated() {
        assert!(sphere_plane(&Vector3::new(0.0, 0.0, 0.06), 0.001, 0.05).is_none());
        let t = sphere_plane(&Vector3::new(0.0, 0.0, 0.0505), 0.001, 0.05).unwrap();
        assert!((t.depth_m - 0.0005).abs() < 1e-12 && t.normal == Vector3::z());
    }

    #[test]
    fn ruler_edge_pushes_back_towards_the_open_side() {
        let t = ruler()
            .sphere(&Vector3::new(0.02, -0.0003, 0.0505), 0.0005)
            .unwrap();
        assert!((t.depth_m - 0.0002).abs() < 1e-9);
        assert!((t.normal - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-9);
        // On the open side beyond the radius: no contact.
        assert!(ruler()
            .sphere(&Vector3::new(0.02, -0.001, 0.0505), 0.0005)
            .is_none());
        // Above the top: pushed up.
        let top = ruler()
            .sphere(&Vector3::new(0.02, 0.01, 0.0542), 0.0005)
            .unwrap();
        assert!((top.normal - Vector3::z()).norm() < 1e-9);
    }

    #[test]
    fn friction_sticks_below_the_limit_and_slides_at_it() {
        let law = ContactLaw {
            stiffness_n_m: 3000.0,
            damping_n_s_m: 0.0,
            friction: 0.5,
        };
        let touch = Some(Touch {
            normal: Vector3::z(),
            depth_m: 0.001,
        });
        let mut c = ContactState::default();
        let v = Vector3::zeros();
        c.force(&law, touch, &Vector3::zeros(), &v);
        let small = c.force(&law, touch, &Vector3::new(0.0002, 0.0, 0.0), &v);
        assert!(!small.slipping && (small.force_n.x + 0.6).abs() < 1e-9);
        let big = c.force(&law, touch, &Vector3::new(0.01, 0.0, 0.0), &v);
        assert!(big.slipping && (big.force_n.x + 1.5).abs() < 1e-9);
        // Just after sliding, a small move back leaves the tip stuck at the new anchor.
        let back = c.force(&law, touch, &Vector3::new(0.0099, 0.0, 0.0), &v);
        assert!(!back.slipping && back.force_n.x.abs() < 1.5);
    }
}

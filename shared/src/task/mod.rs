//! The paper's three tasks: conditions (`key=value` syntax shared by every command), the
//! geometry of the table, and (in `judge`) the automatic success criteria.

pub mod condition;
pub mod geometry;
pub mod judge;

pub use condition::{Condition, ConditionError, Letter, ReferenceLine, Task};

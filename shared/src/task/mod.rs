//! The paper's three tasks: conditions (`key=value` syntax shared by every command) and the
//! geometry of the table. The automatic success criteria (the judges) read finished trials and
//! live in the offline `analysis` crate.

pub mod condition;
pub mod geometry;

pub use condition::{
    Condition, ConditionError, Letter, ReferenceLine, Task, DEMONSTRATION_LETTERS,
    VALIDATION_LETTERS,
};

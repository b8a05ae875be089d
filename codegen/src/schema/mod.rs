//! Model files: the raw serde parse tree ([`raw`]), the position index
//! ([`position`]), the expression parser ([`formula`]) and the validated
//! [`Model`] that the mechanics works on ([`validate`]).

pub mod formula;
mod load;
mod model;
pub mod position;
pub mod raw;
mod validate;

pub use model::{
    Body, Condition, Constraint, Coord, CoordKind, Force, Frame, Joint, Model, Output, Param, Point, Quantity,
    Relation, Target, Tolerance,
};
pub use raw::{Axis, ConstraintKind, Distribution, JointKind};
pub use validate::validate;

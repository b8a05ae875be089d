//! The validated model: what the mechanics works on.

use super::position;
use super::raw::{Axis, ConstraintKind, Distribution, JointKind};
use crate::expr::{ExprId, ExprPool, SymId};

/// A tolerance as the model file states it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Half-width: absolute, or in percent of nominal when `percent`.
    pub amount: f64,
    pub percent: bool,
    pub distribution: Distribution,
    /// Probability that a normal parameter lies within ±T (default 0.9973).
    pub reliability: f64,
}

#[derive(Debug, Clone)]
pub struct Param {
    pub name: String,
    pub nominal: f64,
    pub tolerance: Option<Tolerance>,
    pub unit: Option<String>,
    pub description: Option<String>,
    pub sym: SymId,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordKind {
    Angle,
    Length,
}

#[derive(Debug, Clone)]
pub struct Coord {
    pub name: String,
    pub initial: f64,
    pub driven: bool,
    /// A driven coordinate's constant rate, a formula in Ω and the
    /// parameters (Ω itself for `driven: true` without `rate`).
    pub rate: Option<ExprId>,
    pub kind: CoordKind,
    pub sym: SymId,
    /// Index of the joint that introduced it.
    pub joint: usize,
}

#[derive(Debug, Clone)]
pub struct Body {
    pub name: String,
    pub mass: ExprId,
    pub com: [ExprId; 3],
    pub inertia: [[ExprId; 3]; 3],
}

/// A frame: ground or a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    Ground,
    Body(usize),
}

#[derive(Debug, Clone)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: Frame,
    pub child: usize,
    pub at: [ExprId; 3],
    /// Unit axis in the parent frame (zero for fixed joints).
    pub axis: [ExprId; 3],
    /// Joint angle or travel (zero for fixed joints).
    pub displacement: ExprId,
    pub driven: bool,
    /// Source path, for diagnostics that point at the joint.
    pub path: String,
}

#[derive(Debug, Clone)]
pub struct Point {
    pub name: String,
    pub frame: Frame,
    pub at: [ExprId; 3],
}

#[derive(Debug, Clone)]
pub struct Constraint {
    pub name: String,
    pub kind: ConstraintKind,
    pub points: [usize; 2],
    pub length: Option<ExprId>,
    pub axes: Vec<Axis>,
    /// Source path, for diagnostics that point at the constraint.
    pub path: String,
}

impl Constraint {
    /// The names of this constraint's multipliers: its own name for a
    /// distance, `NAME_x` etc. per axis for a coincidence.
    pub fn multiplier_names(&self) -> Vec<String> {
        match self.kind {
            ConstraintKind::Distance => vec![self.name.clone()],
            ConstraintKind::Coincident => self.axes.iter().map(|a| format!("{}_{}", self.name, a.label())).collect(),
        }
    }
}

/// A condition on the parameters that the model file implies: `expr > 0`,
/// `expr ≥ 0` or `expr ≠ 0`. Checked at build time for the nominal values
/// and emitted as the model's `parameter_domain` for any other values (or,
/// for a condition that involves Ω, its `speed_domain`).
#[derive(Debug, Clone)]
pub struct Condition {
    pub expr: ExprId,
    pub relation: Relation,
    /// What must hold, in words, e.g. "mass of body `ball` > 0".
    pub what: String,
    /// Whether `expr` involves Ω (a rate formula's domain), not only the
    /// parameters.
    pub speed: bool,
}

/// How a [`Condition`]'s expression compares with zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Relation {
    Positive,
    NonNegative,
    NonZero,
}

impl Relation {
    /// Whether `v` meets the relation (NaN never does).
    pub fn holds(self, v: f64) -> bool {
        match self {
            Relation::Positive => v > 0.0,
            Relation::NonNegative => v >= 0.0,
            Relation::NonZero => v.abs() > 0.0,
        }
    }

    /// The relation's symbol: `>`, `≥` or `≠`.
    pub fn symbol(self) -> &'static str {
        match self {
            Relation::Positive => ">",
            Relation::NonNegative => "≥",
            Relation::NonZero => "≠",
        }
    }
}

#[derive(Debug, Clone)]
pub enum Force {
    Spring {
        points: [usize; 2],
        stiffness: ExprId,
        free_length: ExprId,
    },
    TorsionSpring {
        joint: usize,
        stiffness: ExprId,
        free_angle: ExprId,
    },
    /// Potential −Q·(joint displacement).
    JointLoad {
        joint: usize,
        value: ExprId,
    },
    /// Potential −F·r_point.
    PointForce {
        point: usize,
        force: [ExprId; 3],
    },
}

/// What an output formula names as a point: a declared point or a body's
/// centre of mass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    Point(usize),
    BodyCom(usize),
}

/// A kinematic or force quantity that an output formula calls for, built
/// by the mechanics (it needs the poses) and substituted for the
/// placeholder symbol the formula was parsed with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// World coordinate `axis` of a point.
    Position(Target, usize),
    Distance(Target, Target),
    /// Distance from the axis of driven joint `joint`.
    Radius(Target, usize),
    /// Steady inertial velocity: component `Some(axis)` or the magnitude.
    Velocity(Target, Option<usize>),
    /// Steady inertial acceleration: component or magnitude.
    Acceleration(Target, Option<usize>),
    /// Length of spring `force`.
    SpringLength(usize),
    /// Tension of spring `force`, k (|d| − L₀).
    SpringForce(usize),
    /// The multiplier of constraint equation `k` (z index NQ + k).
    Multiplier(usize),
    /// Component of the reaction at tree joint `joint` in its child's
    /// frame: 0..3 force, 3..6 moment about the joint origin.
    Reaction(usize, usize),
}

/// A named output of the model file.
#[derive(Debug, Clone)]
pub struct Output {
    pub name: String,
    /// The formula, with placeholder symbols for its quantities.
    pub expr: ExprId,
    pub unit: String,
    pub description: String,
    pub path: String,
    /// The spec (half-width ±T about the nominal value, reliability).
    pub spec: Option<(f64, f64)>,
}

/// A validated mechanism: names resolved, values as expressions over the
/// parameter symbols, the joint tree checked. Positions survive as paths for
/// the diagnostics of later stages.
#[derive(Clone)]
pub struct Model {
    /// Module name (the file stem).
    pub name: String,
    /// File name as given to the generator.
    pub file: String,
    pub description: String,
    pub pool: ExprPool,
    pub params: Vec<Param>,
    /// Every tree coordinate, driven ones included, in joint order.
    pub coords: Vec<Coord>,
    pub omega: SymId,
    pub bodies: Vec<Body>,
    /// Joints in an order where a parent body's joint comes before its children's.
    pub joints: Vec<Joint>,
    pub points: Vec<Point>,
    pub constraints: Vec<Constraint>,
    pub forces: Vec<Force>,
    /// Source path of each force, like `forces`.
    pub force_paths: Vec<String>,
    /// The force elements' names, if given, like `forces`.
    pub force_names: Vec<Option<String>>,
    /// Named outputs, in file order.
    pub outputs: Vec<Output>,
    /// The placeholder symbols of output formulas and what each stands for.
    pub quantities: Vec<(SymId, Quantity)>,
    /// Conditions the parameters must meet (see [`Condition`]).
    pub conditions: Vec<Condition>,
    /// The path and size of the largest |value| in the file at the nominal
    /// parameters (where an overflow of the equations is reported).
    pub largest_value: Option<(String, f64)>,
    pub gravity: [ExprId; 3],
    /// Where gravity is stated (or the top of the file).
    pub gravity_path: String,
    pub index: position::PositionIndex,
    pub source: String,
}

impl Model {
    /// A diagnostic at the value of `path`.
    pub fn diag_at(&self, path: &str, message: impl Into<String>) -> crate::diag::Diagnostic {
        let pos = self.index.value(path);
        let mut d = crate::diag::Diagnostic::new(&self.file, pos.line, pos.column, message);
        d.attach_source(&self.source);
        d
    }

    /// The diagnostic of a model whose expressions outgrew the pool's
    /// limits (see [`crate::expr::ExprPool::with_limit`]).
    pub fn too_large(&self) -> crate::diag::Diagnostic {
        self.diag_at(
            "",
            format!(
                "the model's equations and their derivatives need more than {} expression nodes or {:e} simplification steps, expected a smaller model",
                self.pool.limit(),
                crate::expr::DEFAULT_WORK_LIMIT as f64
            ),
        )
    }

    /// Names of the equations' multipliers, one per constraint equation.
    pub fn multiplier_names(&self) -> Vec<String> {
        self.constraints.iter().flat_map(Constraint::multiplier_names).collect()
    }

    /// The parameters' nominal values, indexed by symbol id, with coordinates
    /// at their initial guesses and Ω = 1, for numeric checks.
    pub fn nominal_symbols(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.pool.symbol_count()];
        for p in &self.params {
            v[p.sym.0 as usize] = p.nominal;
        }
        for c in &self.coords {
            v[c.sym.0 as usize] = c.initial;
        }
        v[self.omega.0 as usize] = 1.0;
        v
    }
}

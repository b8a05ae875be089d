//! The parse tree of a model file: plain serde structs that mirror the YAML
//! one to one (`deny_unknown_fields` everywhere, so a misspelt key is an error
//! that lists the expected ones). Nothing here is checked beyond its type;
//! [`super::validate`] turns this into a [`super::Model`].

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use std::fmt;

/// A number or an expression string such as `"L1/2"`.
#[derive(Debug, Clone, PartialEq)]
pub enum RawValue {
    Num(f64),
    Text(String),
}

impl<'de> Deserialize<'de> for RawValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = RawValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or an expression string")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawValue, E> {
                Ok(RawValue::Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawValue, E> {
                Ok(RawValue::Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawValue, E> {
                Ok(RawValue::Num(v as f64))
            }
            fn visit_i128<E: de::Error>(self, v: i128) -> Result<RawValue, E> {
                Ok(RawValue::Num(v as f64))
            }
            fn visit_u128<E: de::Error>(self, v: u128) -> Result<RawValue, E> {
                Ok(RawValue::Num(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawValue, E> {
                Ok(RawValue::Text(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

/// A mapping whose order of entries is kept (parameters, bodies and points
/// are numbered in the order the file gives them).
#[derive(Debug, Clone)]
pub struct Ordered<T>(pub Vec<(String, T)>);

impl<T> Default for Ordered<T> {
    fn default() -> Self {
        Ordered(Vec::new())
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Ordered<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Ordered<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a mapping from names to entries")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Ordered<T>, A::Error> {
                let mut out: Vec<(String, T)> = Vec::new();
                let mut seen = std::collections::HashSet::new();
                while let Some(key) = map.next_key::<String>()? {
                    if !seen.insert(key.clone()) {
                        return Err(de::Error::custom(format!("duplicate name `{key}`, expected each name once")));
                    }
                    let value = map.next_value()?;
                    out.push((key, value));
                }
                Ok(Ordered(out))
            }
        }
        d.deserialize_map(V(std::marker::PhantomData))
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawModel {
    pub description: Option<String>,
    pub gravity: Option<Vec<RawValue>>,
    #[serde(default)]
    pub parameters: Ordered<RawParam>,
    pub bodies: Ordered<RawBody>,
    pub joints: Vec<RawJoint>,
    #[serde(default)]
    pub points: Ordered<RawPoint>,
    #[serde(default)]
    pub constraints: Vec<RawConstraint>,
    #[serde(default)]
    pub forces: Vec<RawForce>,
    #[serde(default)]
    pub outputs: Ordered<RawOutput>,
}

/// A named response: a formula over coordinates, multipliers, parameters,
/// `omega`, earlier outputs and the kinematic and force functions of
/// names (`radius(ball)`, `force(spring)`, `fy(pivot)`).
#[derive(Debug)]
pub struct RawOutput {
    pub value: RawValue,
    pub unit: Option<String>,
    pub description: Option<String>,
    /// The spec: Y within ±`spec` of its nominal value, in its unit.
    pub spec: Option<RawNumber>,
    /// The fraction of parts the spec must hold for (default 0.9973).
    pub reliability: Option<RawNumber>,
    /// Written as a bare formula (`r: "radius(ball)"`), not a mapping: its
    /// formula's position is the entry's value itself.
    pub bare: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutputMap {
    value: RawValue,
    unit: Option<String>,
    description: Option<String>,
    spec: Option<RawNumber>,
    reliability: Option<RawNumber>,
}

impl<'de> Deserialize<'de> for RawOutput {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawOutput;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "a formula, or a mapping with `value` and optional `unit`, `description`, `spec`, `reliability`",
                )
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawOutput, E> {
                Ok(RawOutput::bare(RawValue::Num(v)))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawOutput, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawOutput, E> {
                self.visit_f64(v as f64)
            }
            fn visit_i128<E: de::Error>(self, v: i128) -> Result<RawOutput, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u128<E: de::Error>(self, v: u128) -> Result<RawOutput, E> {
                self.visit_f64(v as f64)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawOutput, E> {
                Ok(RawOutput::bare(RawValue::Text(v.to_string())))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawOutput, A::Error> {
                let m = RawOutputMap::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(RawOutput {
                    value: m.value,
                    unit: m.unit,
                    description: m.description,
                    spec: m.spec,
                    reliability: m.reliability,
                    bare: false,
                })
            }
        }
        d.deserialize_any(V)
    }
}

impl RawOutput {
    fn bare(value: RawValue) -> Self {
        RawOutput { value, unit: None, description: None, spec: None, reliability: None, bare: true }
    }
}

/// A plain number (a parameter's value). YAML integers of any base are
/// accepted; a number too large for f64 (which YAML leaves as a string)
/// is an error that says so.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawNumber(pub f64);

impl<'de> Deserialize<'de> for RawNumber {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = RawNumber;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawNumber, E> {
                Ok(RawNumber(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawNumber, E> {
                Ok(RawNumber(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawNumber, E> {
                Ok(RawNumber(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawNumber, E> {
                number_text(v).map(RawNumber).map_err(E::custom)
            }
        }
        d.deserialize_any(V)
    }
}

/// A number written as text that YAML did not read as one: too large for
/// f64, or an expression where only a number may stand.
fn number_text(v: &str) -> Result<f64, String> {
    let t = v.trim();
    match t.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) if !t.to_ascii_lowercase().contains("inf") && !t.to_ascii_lowercase().contains("nan") => {
            Err(format!("number `{t}` is too large, expected a magnitude below 1.8e308 (f64)"))
        }
        _ => Err(format!("invalid value `{t}`, expected a finite number (parameter values cannot be expressions)")),
    }
}

/// A parameter: a bare number, or a mapping with a tolerance.
#[derive(Debug, Clone)]
pub struct RawParam {
    pub value: f64,
    pub tolerance: Option<RawValue>,
    pub distribution: Option<Distribution>,
    pub reliability: Option<f64>,
    pub unit: Option<String>,
    pub description: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParamMap {
    value: RawNumber,
    tolerance: Option<RawValue>,
    distribution: Option<Distribution>,
    reliability: Option<f64>,
    unit: Option<String>,
    description: Option<String>,
}

impl<'de> Deserialize<'de> for RawParam {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawParam;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or a mapping with `value` and optional `tolerance`, `distribution`, `reliability`, `unit`, `description`")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawParam, E> {
                Ok(RawParam {
                    value: v,
                    tolerance: None,
                    distribution: None,
                    reliability: None,
                    unit: None,
                    description: None,
                })
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawParam, E> {
                self.visit_f64(v as f64)
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawParam, E> {
                self.visit_f64(v as f64)
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawParam, E> {
                number_text(v).map_err(E::custom).and_then(|x| self.visit_f64(x))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawParam, A::Error> {
                let m = RawParamMap::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(RawParam {
                    value: m.value.0,
                    tolerance: m.tolerance,
                    distribution: m.distribution,
                    reliability: m.reliability,
                    unit: m.unit,
                    description: m.description,
                })
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    Normal,
    Uniform,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBody {
    pub mass: RawValue,
    pub com: Option<Vec<RawValue>>,
    /// `[Ixx, Iyy, Izz]` or `[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]` about the centre
    /// of mass, in the body frame.
    pub inertia: Option<Vec<RawValue>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    Revolute,
    Prismatic,
    Fixed,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawJoint {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: JointKind,
    pub parent: String,
    pub child: String,
    /// Joint origin in the parent frame.
    pub at: Option<Vec<RawValue>>,
    /// Joint axis in the parent frame (revolute and prismatic).
    pub axis: Option<Vec<RawValue>>,
    /// `true`: turns at the spin rate Ω (absent means not driven, unless
    /// `rate` is given).
    pub driven: Option<bool>,
    /// Constant rate of a driven joint relative to its parent, a formula in
    /// `omega` and the parameters (default `omega`); implies `driven`.
    pub rate: Option<RawValue>,
    /// Name of the coordinate the joint introduces (default: the joint name).
    pub coordinate: Option<String>,
    /// Joint angle or travel as a formula in coordinates and parameters
    /// (default: the joint's own coordinate). Lets a model use absolute
    /// angles while the joint measures relative ones.
    pub displacement: Option<RawValue>,
    /// Initial guess of the coordinate.
    pub initial: Option<RawValue>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPoint {
    pub body: String,
    pub at: Vec<RawValue>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConstraintKind {
    Distance,
    Coincident,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn label(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConstraint {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: ConstraintKind,
    pub between: Vec<String>,
    /// Distance constraints: the fixed length.
    pub length: Option<RawValue>,
    /// Coincidence: which world components to constrain (default x, y, z).
    pub axes: Option<Vec<Axis>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceKind {
    Spring,
    TorsionSpring,
    /// A constant generalized force on a joint's coordinate (N on a
    /// prismatic joint, N·m on a revolute one).
    JointLoad,
    /// A constant force, fixed in the world, on a point.
    PointForce,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawForce {
    pub name: Option<String>,
    #[serde(rename = "type")]
    pub kind: ForceKind,
    /// Linear springs: the two points.
    pub between: Option<Vec<String>>,
    /// Torsion springs and joint loads: the joint.
    pub joint: Option<String>,
    /// Springs: the stiffness.
    pub stiffness: Option<RawValue>,
    /// Joint loads: the generalized force, N or N·m.
    pub value: Option<RawValue>,
    /// Point forces: the point.
    pub point: Option<String>,
    /// Point forces: the force [x, y, z] in world axes, N.
    pub force: Option<Vec<RawValue>>,
    /// Linear springs: unstretched length (default 0).
    pub free_length: Option<RawValue>,
    /// Torsion springs: unloaded joint angle (default 0).
    pub free_angle: Option<RawValue>,
    /// Accept a negative stiffness at the nominal parameters (an unstable
    /// element on purpose, such as a magnetic spring); rejected otherwise.
    #[serde(default)]
    pub allow_negative_stiffness: bool,
}

#[cfg(test)]
mod tests {
    /// An integer too large for 64 bits is a number (YAML gives it as a
    /// 128-bit integer), not a type error that names Rust's u128 (read
    /// through the one module that loads model files).
    #[test]
    fn a_huge_integer_is_a_number() {
        let src = "parameters:\n  m: 1.0\nbodies:\n  b: { mass: m }\njoints:\n  - { name: s, type: revolute, parent: ground, child: b, axis: [0, 0, 1], driven: true }\noutputs:\n  big: 123456789012345678901234567890\n  neg: { value: -123456789012345678901234567890 }\n";
        let (raw, _) = crate::schema::load::load("t.yaml", src).expect("loads");
        let values: Vec<&super::RawValue> = raw.outputs.0.iter().map(|(_, o)| &o.value).collect();
        assert_eq!(values[0], &super::RawValue::Num(123456789012345678901234567890.0));
        assert_eq!(values[1], &super::RawValue::Num(-123456789012345678901234567890.0));
    }
}

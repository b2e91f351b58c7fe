//! A node's ROS 2 parameters: declared with type, default, description, range and
//! read-only flag (what `rcl_interfaces/ParameterDescriptor` carries), loaded from
//! `--params-file` files and `-p` assignments, and set at run time with the same checks.
//!
//! Loading order: the declared defaults, then every `--params-file` in command-line
//! order (in each, every entry whose key names the node, rcl's wildcards included, from
//! the most general to the node's own: `/**`, `/**/policy`, `/*/policy`, `/s1/**`, then
//! its fully qualified name with or without the leading `/`, e.g. `trainer`, `/trainer`,
//! `ranger/policy`, `/ranger/policy`), then the untargeted `-p name:=value`, then
//! `-p node:name:=value` for this node. Later sources win.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use maddpg_params::{ParamKind, ParamRange, ParamSpec, Params};
use serde_json::Value;

use crate::names::NodeIdentity;
use crate::ros_args::{RosArgs, validate_param_name};

/// A parameter's type: `rcl_interfaces/msg/ParameterType`, with its wire codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParameterType {
    /// `PARAMETER_NOT_SET` (0).
    NotSet = 0,
    /// `PARAMETER_BOOL` (1).
    Bool = 1,
    /// `PARAMETER_INTEGER` (2): a 64-bit signed integer.
    Integer = 2,
    /// `PARAMETER_DOUBLE` (3).
    Double = 3,
    /// `PARAMETER_STRING` (4).
    String = 4,
    /// `PARAMETER_BYTE_ARRAY` (5).
    ByteArray = 5,
    /// `PARAMETER_BOOL_ARRAY` (6).
    BoolArray = 6,
    /// `PARAMETER_INTEGER_ARRAY` (7).
    IntegerArray = 7,
    /// `PARAMETER_DOUBLE_ARRAY` (8).
    DoubleArray = 8,
    /// `PARAMETER_STRING_ARRAY` (9).
    StringArray = 9,
}

impl ParameterType {
    /// The `ParameterType.msg` code.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The type with `ParameterType.msg` code `code`.
    pub fn from_code(code: u8) -> Option<Self> {
        use ParameterType::*;
        [
            NotSet,
            Bool,
            Integer,
            Double,
            String,
            ByteArray,
            BoolArray,
            IntegerArray,
            DoubleArray,
            StringArray,
        ]
        .get(usize::from(code))
        .copied()
    }

    /// The name `ros2 param describe` shows, e.g. `integer`, `double array`.
    pub fn name(self) -> &'static str {
        match self {
            Self::NotSet => "not set",
            Self::Bool => "boolean",
            Self::Integer => "integer",
            Self::Double => "double",
            Self::String => "string",
            Self::ByteArray => "byte array",
            Self::BoolArray => "boolean array",
            Self::IntegerArray => "integer array",
            Self::DoubleArray => "double array",
            Self::StringArray => "string array",
        }
    }
}

impl fmt::Display for ParameterType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A parameter value: `rcl_interfaces/msg/ParameterValue` (the type tag is the variant).
#[derive(Debug, Clone, PartialEq)]
pub enum ParameterValue {
    /// No value.
    NotSet,
    /// `bool_value`.
    Bool(bool),
    /// `integer_value`.
    Integer(i64),
    /// `double_value`.
    Double(f64),
    /// `string_value`.
    String(String),
    /// `byte_array_value`.
    ByteArray(Vec<u8>),
    /// `bool_array_value`.
    BoolArray(Vec<bool>),
    /// `integer_array_value`.
    IntegerArray(Vec<i64>),
    /// `double_array_value`.
    DoubleArray(Vec<f64>),
    /// `string_array_value`.
    StringArray(Vec<String>),
}

impl ParameterValue {
    /// The type tag.
    pub fn parameter_type(&self) -> ParameterType {
        match self {
            Self::NotSet => ParameterType::NotSet,
            Self::Bool(_) => ParameterType::Bool,
            Self::Integer(_) => ParameterType::Integer,
            Self::Double(_) => ParameterType::Double,
            Self::String(_) => ParameterType::String,
            Self::ByteArray(_) => ParameterType::ByteArray,
            Self::BoolArray(_) => ParameterType::BoolArray,
            Self::IntegerArray(_) => ParameterType::IntegerArray,
            Self::DoubleArray(_) => ParameterType::DoubleArray,
            Self::StringArray(_) => ParameterType::StringArray,
        }
    }

    /// The value a YAML/JSON value stands for, its type inferred as rcl does: `true` is
    /// a bool, `3` an integer, `0.5` a double, a list of one kind an array (integers and
    /// doubles mixed make a double array). `null`, a mapping, a mixed or empty list, or
    /// an integer beyond 64-bit signed is an error saying so.
    pub fn from_json(value: &Value) -> Result<Self, String> {
        Ok(match value {
            Value::Null => return Err("null is not a parameter value".into()),
            Value::Bool(b) => Self::Bool(*b),
            Value::Number(n) => match n.as_i64() {
                Some(i) => Self::Integer(i),
                None if n.is_u64() => {
                    return Err(format!("{n} is beyond the 64-bit signed integer range"));
                }
                None => Self::Double(n.as_f64().unwrap_or(f64::NAN)),
            },
            Value::String(s) => Self::String(s.clone()),
            Value::Object(_) => return Err("a mapping is not a parameter value".into()),
            Value::Array(items) => {
                let first = items
                    .first()
                    .ok_or_else(|| "an empty list has no element type".to_string())?;
                if items.iter().any(|v| v.is_array() || v.is_object()) {
                    return Err(format!("nested list {value} is not a parameter value"));
                }
                let kinds: Vec<ParameterValue> = items
                    .iter()
                    .map(Self::from_json)
                    .collect::<Result<_, _>>()?;
                let all = |t: ParameterType| kinds.iter().all(|k| k.parameter_type() == t);
                if all(ParameterType::Bool) {
                    Self::BoolArray(items.iter().filter_map(Value::as_bool).collect())
                } else if all(ParameterType::Integer) {
                    Self::IntegerArray(items.iter().filter_map(Value::as_i64).collect())
                } else if kinds.iter().all(|k| {
                    matches!(
                        k.parameter_type(),
                        ParameterType::Integer | ParameterType::Double
                    )
                }) {
                    Self::DoubleArray(items.iter().filter_map(Value::as_f64).collect())
                } else if all(ParameterType::String) {
                    Self::StringArray(
                        items
                            .iter()
                            .filter_map(|v| v.as_str().map(str::to_string))
                            .collect(),
                    )
                } else {
                    return Err(format!(
                        "list {value} mixes element types (first is {first})"
                    ));
                }
            }
        })
    }

    /// The value a YAML/JSON value stands for as a parameter of type `expected`: like
    /// [`Self::from_json`], but an integer is accepted as a double, integers as a double
    /// array, an empty list as any array, and a list of 0..=255 integers as a byte array.
    pub fn from_json_as(value: &Value, expected: ParameterType) -> Result<Self, String> {
        use ParameterType as T;
        if let Value::Array(items) = value
            && items.is_empty()
        {
            return match expected {
                T::ByteArray => Ok(Self::ByteArray(Vec::new())),
                T::BoolArray => Ok(Self::BoolArray(Vec::new())),
                T::IntegerArray => Ok(Self::IntegerArray(Vec::new())),
                T::DoubleArray => Ok(Self::DoubleArray(Vec::new())),
                T::StringArray => Ok(Self::StringArray(Vec::new())),
                _ => Err(format!("expected {expected}, got an empty list")),
            };
        }
        let inferred = Self::from_json(value)
            .map_err(|reason| format!("expected {expected}, got {value} ({reason})"))?;
        let coerced = match (expected, inferred) {
            (T::Double, Self::Integer(i)) => Self::Double(i as f64),
            (T::DoubleArray, Self::IntegerArray(v)) => {
                Self::DoubleArray(v.into_iter().map(|i| i as f64).collect())
            }
            (T::ByteArray, Self::IntegerArray(v)) => Self::ByteArray(
                v.iter()
                    .map(|i| u8::try_from(*i))
                    .collect::<Result<_, _>>()
                    .map_err(|_| format!("expected {expected} (integers 0 to 255), got {value}"))?,
            ),
            (_, v) => v,
        };
        if coerced.parameter_type() == expected {
            Ok(coerced)
        } else {
            Err(format!(
                "expected {expected}, got {} {value}",
                coerced.parameter_type()
            ))
        }
    }

    /// The value as JSON (`NotSet` is `null`; a non-finite double is `null` too).
    pub fn to_json(&self) -> Value {
        match self {
            Self::NotSet => Value::Null,
            Self::Bool(b) => Value::from(*b),
            Self::Integer(i) => Value::from(*i),
            Self::Double(d) => Value::from(*d),
            Self::String(s) => Value::from(s.as_str()),
            Self::ByteArray(v) => Value::from(v.clone()),
            Self::BoolArray(v) => Value::from(v.clone()),
            Self::IntegerArray(v) => Value::from(v.clone()),
            Self::DoubleArray(v) => Value::from(v.clone()),
            Self::StringArray(v) => Value::from(v.clone()),
        }
    }
}

impl TryFrom<&Value> for ParameterValue {
    type Error = String;

    fn try_from(value: &Value) -> Result<Self, String> {
        Self::from_json(value)
    }
}

impl fmt::Display for ParameterValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotSet => f.write_str("(not set)"),
            Self::String(s) => write!(f, "{s:?}"),
            other => write!(f, "{}", other.to_json()),
        }
    }
}

/// `rcl_interfaces/msg/IntegerRange`: `from_value..=to_value`, on multiples of `step`
/// counted from `from_value` (0: any integer); `to_value` itself is always allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntegerRange {
    /// Smallest allowed value.
    pub from_value: i64,
    /// Largest allowed value.
    pub to_value: i64,
    /// Step; 0 for none.
    pub step: u64,
}

impl IntegerRange {
    /// Whether `v` is allowed.
    pub fn contains(&self, v: i64) -> bool {
        if v < self.from_value || v > self.to_value {
            return false;
        }
        self.step == 0
            || v == self.to_value
            || (i128::from(v) - i128::from(self.from_value)) % i128::from(self.step) == 0
    }
}

impl fmt::Display for IntegerRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "integers from {} to {}", self.from_value, self.to_value)?;
        if self.step > 1 {
            write!(f, " in steps of {}", self.step)?;
        }
        Ok(())
    }
}

/// `rcl_interfaces/msg/FloatingPointRange`: `from_value..=to_value`, on multiples of
/// `step` counted from `from_value` (0.0: continuous), compared with a small tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloatingPointRange {
    /// Smallest allowed value.
    pub from_value: f64,
    /// Largest allowed value.
    pub to_value: f64,
    /// Step; 0.0 for none.
    pub step: f64,
}

fn nearly_equal(a: f64, b: f64) -> bool {
    // rclcpp's __are_doubles_equal: within 100 ULPs of the magnitude.
    if !a.is_finite() || !b.is_finite() {
        return a == b;
    }
    (a - b).abs() <= f64::EPSILON * (a + b).abs() * 100.0
}

impl FloatingPointRange {
    /// Whether `v` is allowed (NaN never is).
    pub fn contains(&self, v: f64) -> bool {
        if v.is_nan() {
            return false;
        }
        if nearly_equal(v, self.from_value) || nearly_equal(v, self.to_value) {
            return true;
        }
        if v < self.from_value || v > self.to_value {
            return false;
        }
        if self.step == 0.0 {
            return true;
        }
        let n = ((v - self.from_value) / self.step).round();
        nearly_equal(v, self.from_value + n * self.step)
    }
}

impl fmt::Display for FloatingPointRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "numbers from {} to {}", self.from_value, self.to_value)?;
        if self.step > 0.0 {
            write!(f, " in steps of {}", self.step)?;
        }
        Ok(())
    }
}

/// What values a parameter allows beyond its type (for arrays: every element).
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Constraint {
    /// Any value of the type.
    #[default]
    None,
    /// An integer range (integer and integer-array parameters).
    Integer(IntegerRange),
    /// A floating-point range (double and double-array parameters).
    FloatingPoint(FloatingPointRange),
    /// One of these strings (string and string-array parameters); shown to ROS tools
    /// in `additional_constraints`, which is where ROS 2 puts what ranges cannot say.
    OneOf(Vec<String>),
}

impl fmt::Display for Constraint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::None => f.write_str("any value"),
            Self::Integer(r) => r.fmt(f),
            Self::FloatingPoint(r) => r.fmt(f),
            Self::OneOf(v) => write!(f, "one of: {}", v.join(", ")),
        }
    }
}

/// `rcl_interfaces/msg/ParameterDescriptor`, as the describe service answers it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterDescriptor {
    /// `name`.
    pub name: String,
    /// `type`.
    pub parameter_type: ParameterType,
    /// `description`.
    pub description: String,
    /// `additional_constraints`: the allowed strings, plus any text given at declaration.
    pub additional_constraints: String,
    /// `read_only`: cannot be set once the node runs (files and `-p` still apply).
    pub read_only: bool,
    /// `dynamic_typing`: always `false` here; a parameter keeps its declared type.
    pub dynamic_typing: bool,
    /// `integer_range` (at most one in ROS 2).
    pub integer_range: Option<IntegerRange>,
    /// `floating_point_range` (at most one in ROS 2).
    pub floating_point_range: Option<FloatingPointRange>,
}

/// One parameter's declaration. Its type is its default's type.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDecl {
    /// The name, dot-separated tokens (`a.b` is `a: {b: ...}` in a file).
    pub name: String,
    /// The default value.
    pub default: ParameterValue,
    /// What it means, shown by `ros2 param describe`.
    pub description: String,
    /// The allowed values.
    pub constraint: Constraint,
    /// Free text on further constraints.
    pub additional_constraints: String,
    /// Whether the parameter services may change it.
    pub read_only: bool,
    /// What a [`Constraint::OneOf`] string names (e.g. `game`): a string outside it is
    /// then "unknown game 'x'; known games: ...", the words the command line uses.
    pub one_of_noun: Option<&'static str>,
}

impl ParamDecl {
    /// A parameter with this name and default, no description, no constraint, writable.
    pub fn new(name: impl Into<String>, default: ParameterValue) -> Self {
        Self {
            name: name.into(),
            default,
            description: String::new(),
            constraint: Constraint::None,
            additional_constraints: String::new(),
            read_only: false,
            one_of_noun: None,
        }
    }

    /// The declaration of one parameter of a [`maddpg_params::params!`] table: its
    /// default, description, range or choices and read-only flag, as declared there.
    pub fn from_spec(spec: &ParamSpec) -> Result<Self, DeclareError> {
        let default =
            ParameterValue::from_json_as(&spec.default, ros_type(spec.kind)).map_err(|reason| {
                DeclareError {
                    name: spec.name.into(),
                    reason: format!("default {}: {reason}", spec.default),
                }
            })?;
        let mut decl = Self::new(spec.name, tidy_f32(default))
            .description(spec.description.clone())
            .read_only(spec.read_only);
        decl = match spec.range {
            Some(ParamRange::Integer { from, to }) => decl.integer_range(from, to, 1),
            Some(ParamRange::Double { from, to }) => decl.double_range(from, to, 0.0),
            None => decl,
        };
        if let Some(choices) = &spec.choices {
            decl = match spec.noun {
                Some(noun) => decl.one_of_named(noun, choices),
                None => decl.one_of(choices),
            };
        }
        Ok(decl)
    }

    /// With this description.
    pub fn description(mut self, text: impl Into<String>) -> Self {
        self.description = text.into();
        self
    }

    /// Allowing only integers `from..=to` (step 0: any).
    pub fn integer_range(mut self, from: i64, to: i64, step: u64) -> Self {
        self.constraint = Constraint::Integer(IntegerRange {
            from_value: from,
            to_value: to,
            step,
        });
        self
    }

    /// Allowing only numbers `from..=to` (step 0.0: continuous).
    pub fn double_range(mut self, from: f64, to: f64, step: f64) -> Self {
        self.constraint = Constraint::FloatingPoint(FloatingPointRange {
            from_value: from,
            to_value: to,
            step,
        });
        self
    }

    /// Allowing only these strings.
    pub fn one_of<S: AsRef<str>>(mut self, values: &[S]) -> Self {
        self.constraint = Constraint::OneOf(values.iter().map(|s| s.as_ref().into()).collect());
        self
    }

    /// Allowing only these strings, each a `noun` (e.g. `game`), which a refusal names.
    pub fn one_of_named<S: AsRef<str>>(mut self, noun: &'static str, values: &[S]) -> Self {
        self.one_of_noun = Some(noun);
        self.one_of(values)
    }

    /// With this free-text constraint note.
    pub fn additional_constraints(mut self, text: impl Into<String>) -> Self {
        self.additional_constraints = text.into();
        self
    }

    /// Read-only (or not).
    pub fn read_only(mut self, read_only: bool) -> Self {
        self.read_only = read_only;
        self
    }

    /// The declared type.
    pub fn parameter_type(&self) -> ParameterType {
        self.default.parameter_type()
    }

    /// The descriptor the describe service returns.
    pub fn descriptor(&self) -> ParameterDescriptor {
        let mut extra = Vec::new();
        if let Constraint::OneOf(_) = &self.constraint {
            extra.push(self.constraint.to_string());
        }
        if !self.additional_constraints.is_empty() {
            extra.push(self.additional_constraints.clone());
        }
        ParameterDescriptor {
            name: self.name.clone(),
            parameter_type: self.parameter_type(),
            description: self.description.clone(),
            additional_constraints: extra.join("; "),
            read_only: self.read_only,
            dynamic_typing: false,
            integer_range: match &self.constraint {
                Constraint::Integer(r) => Some(*r),
                _ => None,
            },
            floating_point_range: match &self.constraint {
                Constraint::FloatingPoint(r) => Some(*r),
                _ => None,
            },
        }
    }

    /// Why `value` (already of the declared type) is outside the constraint, if it is.
    fn out_of_range(&self, value: &ParameterValue) -> Option<String> {
        if let (Constraint::OneOf(allowed), Some(noun)) = (&self.constraint, self.one_of_noun) {
            let strings: &[String] = match value {
                ParameterValue::String(s) => std::slice::from_ref(s),
                ParameterValue::StringArray(v) => v,
                _ => &[],
            };
            if let Some(s) = strings.iter().find(|s| !allowed.contains(s)) {
                return Some(format!(
                    "{s:?} is out of range: unknown {noun} '{s}'; known {noun}s: {}",
                    allowed.join(", ")
                ));
            }
        }
        let bad = match (&self.constraint, value) {
            (Constraint::None, _) => None,
            (Constraint::Integer(r), ParameterValue::Integer(i)) => {
                (!r.contains(*i)).then(|| i.to_string())
            }
            (Constraint::Integer(r), ParameterValue::IntegerArray(v)) => {
                v.iter().find(|i| !r.contains(**i)).map(i64::to_string)
            }
            (Constraint::FloatingPoint(r), ParameterValue::Double(d)) => {
                (!r.contains(*d)).then(|| d.to_string())
            }
            (Constraint::FloatingPoint(r), ParameterValue::DoubleArray(v)) => {
                v.iter().find(|d| !r.contains(**d)).map(f64::to_string)
            }
            (Constraint::OneOf(allowed), ParameterValue::String(s)) => {
                (!allowed.contains(s)).then(|| format!("{s:?}"))
            }
            (Constraint::OneOf(allowed), ParameterValue::StringArray(v)) => v
                .iter()
                .find(|s| !allowed.contains(s))
                .map(|s| format!("{s:?}")),
            (_, other) => Some(other.to_string()),
        };
        bad.map(|v| format!("{v} is out of range: allowed are {}", self.constraint))
    }
}

/// A declaration that cannot be accepted (a bug in the node, not in its input).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot declare parameter '{name}': {reason}")]
pub struct DeclareError {
    /// The parameter.
    pub name: String,
    /// What is wrong.
    pub reason: String,
}

/// A parameter source that cannot be used; the node must not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// The file is missing, not YAML, not `node: ros__parameters:` shaped, or has no
    /// entry for this node.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What is wrong and what is expected.
        message: String,
    },
    /// A name the node does not declare.
    #[error("{origin}: unknown parameter '{name}'; known parameters: {}", known.join(", "))]
    Unknown {
        /// The file or `command line`.
        origin: String,
        /// The name given.
        name: String,
        /// Every declared name.
        known: Vec<String>,
    },
    /// A value of the wrong type.
    #[error("{origin}: parameter '{name}' has the wrong type: {message}")]
    WrongType {
        /// The file or `command line`.
        origin: String,
        /// The parameter.
        name: String,
        /// The declared type.
        expected: ParameterType,
        /// Expected and found.
        message: String,
    },
    /// A value outside the allowed range or set.
    #[error("{origin}: parameter '{name}' = {message}")]
    OutOfRange {
        /// The file or `command line`.
        origin: String,
        /// The parameter.
        name: String,
        /// The value and what is allowed.
        message: String,
    },
    /// The table's values do not make the node's typed parameters (a bug: the table was
    /// declared from the same specs).
    #[error("parameters do not match their declaration: {reason}")]
    Typed {
        /// What serde found.
        reason: String,
    },
}

/// The answer to `rcl_interfaces/srv/ListParameters`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ListResult {
    /// Matching parameter names.
    pub names: Vec<String>,
    /// The distinct `a.b` prefixes (up to the last `.`) of those names.
    pub prefixes: Vec<String>,
}

/// The name of the parameter every ROS 2 node has.
pub const USE_SIM_TIME: &str = "use_sim_time";

/// A node's declared parameters and their current values.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamTable {
    entries: BTreeMap<String, (ParamDecl, ParameterValue)>,
    /// Where each value set at start-up came from (a file, or `command line`), for errors
    /// about combinations that only the whole table can reveal.
    origins: BTreeMap<String, String>,
}

impl ParamTable {
    /// A table holding `use_sim_time` (bool, default false), which every ROS 2 node
    /// has and ros2-client declares by itself.
    pub fn new() -> Self {
        Self::with_use_sim_time(false, "Use the /clock topic as the time source")
    }

    /// A table holding `use_sim_time` with this default and description: the simulator,
    /// which is the /clock source, runs on it unless told otherwise.
    pub fn with_use_sim_time(default: bool, description: &str) -> Self {
        let mut t = Self::empty();
        t.entries.insert(
            USE_SIM_TIME.into(),
            (
                ParamDecl::new(USE_SIM_TIME, ParameterValue::Bool(default))
                    .description(description),
                ParameterValue::Bool(default),
            ),
        );
        t
    }

    /// A table with nothing declared (not even `use_sim_time`).
    pub fn empty() -> Self {
        Self {
            entries: BTreeMap::new(),
            origins: BTreeMap::new(),
        }
    }

    /// Declares a parameter at its default.
    pub fn declare(&mut self, decl: ParamDecl) -> Result<(), DeclareError> {
        let bad = |reason: String| DeclareError {
            name: decl.name.clone(),
            reason,
        };
        validate_param_name(&decl.name).map_err(bad)?;
        if self.entries.contains_key(&decl.name) {
            return Err(bad("it is already declared".into()));
        }
        let ty = decl.parameter_type();
        if ty == ParameterType::NotSet {
            return Err(bad("the default must have a type".into()));
        }
        use ParameterType as T;
        let fits = match &decl.constraint {
            Constraint::None => true,
            Constraint::Integer(r) => {
                matches!(ty, T::Integer | T::IntegerArray) && r.from_value <= r.to_value
            }
            Constraint::FloatingPoint(r) => {
                matches!(ty, T::Double | T::DoubleArray)
                    && r.from_value.is_finite()
                    && r.to_value.is_finite()
                    && r.from_value <= r.to_value
                    && r.step.is_finite()
                    && r.step >= 0.0
            }
            Constraint::OneOf(v) => matches!(ty, T::String | T::StringArray) && !v.is_empty(),
        };
        if !fits {
            return Err(bad(format!(
                "constraint '{}' does not fit type {ty} (or its bounds are inverted, empty or not finite)",
                decl.constraint
            )));
        }
        if let Some(why) = decl.out_of_range(&decl.default) {
            return Err(bad(format!("the default {why}")));
        }
        let value = decl.default.clone();
        self.entries.insert(decl.name.clone(), (decl, value));
        Ok(())
    }

    /// Declares every parameter of a [`maddpg_params::params!`] table.
    pub fn declare_specs(&mut self, specs: &[ParamSpec]) -> Result<(), DeclareError> {
        for spec in specs {
            self.declare(ParamDecl::from_spec(spec)?)?;
        }
        Ok(())
    }

    /// The table's values of `P`'s parameters as the typed struct the node reads.
    pub fn read<P: Params>(&self) -> Result<P, ParamsError> {
        let values: BTreeMap<String, Value> = P::names()
            .into_iter()
            .filter_map(|n| self.get(n).map(|v| (n.to_string(), v.to_json())))
            .collect();
        P::from_values(&values).map_err(|reason| ParamsError::Typed { reason })
    }

    /// Declares `decl` and returns the table (for chaining).
    pub fn with(mut self, decl: ParamDecl) -> Result<Self, DeclareError> {
        self.declare(decl)?;
        Ok(self)
    }

    /// Declares one parameter per member of the flat object `defaults` (e.g. a settings
    /// struct serialized with serde_json), its type inferred from the value. Doubles that
    /// are exactly `f32` values are stored by their shortest `f32` spelling (`0.01`, not
    /// `0.009999999776482582`), which reads back into an `f32` unchanged.
    pub fn declare_json_defaults(&mut self, defaults: &Value) -> Result<(), DeclareError> {
        let Value::Object(members) = defaults else {
            return Err(DeclareError {
                name: String::new(),
                reason: format!("defaults must be a flat object, got {defaults}"),
            });
        };
        for (name, value) in members {
            let default = ParameterValue::from_json(value).map_err(|reason| DeclareError {
                name: name.clone(),
                reason: format!("cannot infer a type from default {value}: {reason}"),
            })?;
            self.declare(ParamDecl::new(name.clone(), tidy_f32(default)))?;
        }
        Ok(())
    }

    /// Gives `name` a description (after [`Self::declare_json_defaults`], say).
    pub fn describe_as(&mut self, name: &str, description: &str) -> Result<(), DeclareError> {
        self.modify(name, |d| d.description = description.to_string())
    }

    /// Makes `name` read-only once the node runs (files and `-p` still set it).
    pub fn fix_at_start(&mut self, name: &str) -> Result<(), DeclareError> {
        self.modify(name, |d| d.read_only = true)
    }

    /// Gives `name` a constraint; its current value must satisfy it.
    pub fn constrain(&mut self, name: &str, constraint: Constraint) -> Result<(), DeclareError> {
        let (decl, value) = self.entries.get(name).ok_or_else(|| DeclareError {
            name: name.into(),
            reason: "it is not declared".into(),
        })?;
        let mut trial = Self::empty();
        trial.declare(ParamDecl {
            constraint,
            default: value.clone(),
            ..decl.clone()
        })?;
        self.entries.extend(trial.entries);
        Ok(())
    }

    /// Names what `name`'s allowed strings are (see [`ParamDecl::one_of_named`]).
    pub fn name_choices(&mut self, name: &str, noun: &'static str) -> Result<(), DeclareError> {
        self.modify(name, |d| d.one_of_noun = Some(noun))
    }

    fn modify(&mut self, name: &str, f: impl FnOnce(&mut ParamDecl)) -> Result<(), DeclareError> {
        let (decl, _) = self.entries.get_mut(name).ok_or_else(|| DeclareError {
            name: name.into(),
            reason: "it is not declared".into(),
        })?;
        f(decl);
        Ok(())
    }

    /// Every declared name, sorted.
    pub fn names(&self) -> Vec<String> {
        self.entries.keys().cloned().collect()
    }

    /// Whether `name` is declared.
    pub fn has(&self, name: &str) -> bool {
        self.entries.contains_key(name)
    }

    /// The current value of `name`.
    pub fn get(&self, name: &str) -> Option<&ParameterValue> {
        self.entries.get(name).map(|(_, v)| v)
    }

    /// The current value of a bool parameter.
    pub fn get_bool(&self, name: &str) -> Option<bool> {
        match self.get(name)? {
            ParameterValue::Bool(b) => Some(*b),
            _ => None,
        }
    }

    /// The current value of an integer parameter.
    pub fn get_integer(&self, name: &str) -> Option<i64> {
        match self.get(name)? {
            ParameterValue::Integer(i) => Some(*i),
            _ => None,
        }
    }

    /// The current value of a double parameter.
    pub fn get_double(&self, name: &str) -> Option<f64> {
        match self.get(name)? {
            ParameterValue::Double(d) => Some(*d),
            _ => None,
        }
    }

    /// The current value of a string parameter.
    pub fn get_string(&self, name: &str) -> Option<&str> {
        match self.get(name)? {
            ParameterValue::String(s) => Some(s),
            _ => None,
        }
    }

    /// The declaration of `name`.
    pub fn declaration(&self, name: &str) -> Option<&ParamDecl> {
        self.entries.get(name).map(|(d, _)| d)
    }

    /// The descriptor of `name`, as the describe service answers.
    pub fn describe(&self, name: &str) -> Option<ParameterDescriptor> {
        self.declaration(name).map(ParamDecl::descriptor)
    }

    /// Every name and current value, sorted by name.
    pub fn values(&self) -> impl Iterator<Item = (&str, &ParameterValue)> {
        self.entries.iter().map(|(n, (_, v))| (n.as_str(), v))
    }

    /// The table as a ROS 2 parameter file for node `node` (`--params-file` reads it back):
    /// every parameter at its current value, under a comment saying what it is, what it
    /// allows and whether it is read-only at run time.
    pub fn reference_yaml(&self, node: &str) -> String {
        let mut y = format!("{node}:\n  ros__parameters:\n");
        for (name, (decl, value)) in &self.entries {
            let mut notes = vec![decl.description.clone()];
            if decl.constraint != Constraint::None {
                notes.push(format!("allowed: {}", decl.constraint));
            }
            if !decl.additional_constraints.is_empty() {
                notes.push(decl.additional_constraints.clone());
            }
            if decl.read_only {
                notes.push("read-only once running".into());
            }
            let notes: Vec<String> = notes.into_iter().filter(|n| !n.is_empty()).collect();
            if !notes.is_empty() {
                y.push_str(&format!("    # {}\n", notes.join("; ")));
            }
            let empty = |v: &ParameterValue| v.to_json().as_array().is_some_and(Vec::is_empty);
            if empty(value) && empty(&decl.default) {
                y.push_str(&maddpg_params::empty_array_default_line("    ", name));
                y.push('\n');
            } else {
                y.push_str(&format!("    {name}: {}\n", value.to_json()));
            }
        }
        y
    }

    /// The current values as a flat JSON object.
    pub fn to_json(&self) -> Value {
        Value::Object(
            self.values()
                .map(|(n, v)| (n.to_string(), v.to_json()))
                .collect(),
        )
    }

    /// The current values of just `names` (those declared) as a flat JSON object, e.g.
    /// to deserialize a settings struct with `deny_unknown_fields`.
    pub fn to_json_of<S: AsRef<str>>(&self, names: &[S]) -> Value {
        Value::Object(
            names
                .iter()
                .filter_map(|n| {
                    let n = n.as_ref();
                    self.get(n).map(|v| (n.to_string(), v.to_json()))
                })
                .collect(),
        )
    }

    /// Answers `ListParameters` as rclcpp does: with no prefixes, the names with fewer
    /// than `depth` dots (`depth` 0: all); otherwise the names equal to a prefix or
    /// under `prefix.` within `depth` further levels.
    pub fn list(&self, prefixes: &[String], depth: u64) -> ListResult {
        let within = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
        let mut out = ListResult::default();
        for name in self.entries.keys() {
            let all = prefixes.is_empty() && within(name);
            let under = prefixes.iter().any(|p| {
                name == p
                    || name
                        .strip_prefix(p.as_str())
                        .and_then(|rest| rest.strip_prefix('.'))
                        .is_some_and(|rest| within(&format!(".{rest}")))
            });
            if all || under {
                out.names.push(name.clone());
                if let Some((prefix, _)) = name.rsplit_once('.')
                    && !out.prefixes.iter().any(|p| p == prefix)
                {
                    out.prefixes.push(prefix.to_string());
                }
            }
        }
        out
    }

    /// Whether the parameter services may set `name` to `value`: it must be declared,
    /// writable, of the declared type (no conversion, as in ROS 2) and in range. The
    /// error is the `SetParametersResult.reason`.
    pub fn check(&self, name: &str, value: &ParameterValue) -> Result<(), String> {
        let (decl, _) = self
            .entries
            .get(name)
            .ok_or_else(|| format!("parameter '{name}' is not declared"))?;
        if decl.read_only {
            return Err(format!("parameter '{name}' is read-only"));
        }
        if *value == ParameterValue::NotSet {
            return Err(format!(
                "parameter '{name}' cannot be unset: declared parameters stay declared"
            ));
        }
        let ty = decl.parameter_type();
        if value.parameter_type() != ty {
            return Err(format!(
                "parameter '{name}' is of type {ty}; {} {value} is not allowed",
                value.parameter_type()
            ));
        }
        match decl.out_of_range(value) {
            Some(why) => Err(format!("parameter '{name}': {why}")),
            None => Ok(()),
        }
    }

    /// Sets one parameter after [`Self::check`]; on refusal nothing changes.
    pub fn set(&mut self, name: &str, value: ParameterValue) -> Result<(), String> {
        self.check(name, &value)?;
        if let Some((_, v)) = self.entries.get_mut(name) {
            *v = value;
        }
        Ok(())
    }

    /// Sets several parameters, all or none (`SetParametersAtomically`).
    pub fn set_atomically(&mut self, values: &[(String, ParameterValue)]) -> Result<(), String> {
        for (name, value) in values {
            self.check(name, value)?;
        }
        for (name, value) in values {
            if let Some((_, v)) = self.entries.get_mut(name) {
                *v = value.clone();
            }
        }
        Ok(())
    }

    /// Applies the node's `--params-file`s and `-p` assignments, in the module's order.
    /// On error the table is unchanged.
    pub fn load(&mut self, args: &RosArgs, node: &NodeIdentity) -> Result<(), ParamsError> {
        let mut next = self.clone();
        for path in &args.params_files {
            next.load_file(path, node)?;
        }
        for p in args.params_for(&node.name) {
            next.apply_json(&p.name, &p.value, "command line")?;
        }
        *self = next;
        Ok(())
    }

    /// Applies one parameter file's `/**` and node entries. A file with no entry for the
    /// node is an error (it names the entries it has). On error the table may be partly
    /// changed; [`Self::load`] keeps it whole.
    pub fn load_file(&mut self, path: &Path, node: &NodeIdentity) -> Result<(), ParamsError> {
        let origin = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| ParamsError::File {
            path: origin.clone(),
            message: format!("cannot read: {e}"),
        })?;
        self.load_file_bytes(&bytes, &origin, node)
    }

    /// [`Self::load_file`] on a file's bytes; `origin` names the file in errors.
    pub fn load_file_bytes(
        &mut self,
        bytes: &[u8],
        origin: &str,
        node: &NodeIdentity,
    ) -> Result<(), ParamsError> {
        let fqn = node.fully_qualified_name();
        // parse_ros_params(.., key) reads the `/**`, `key` and `/key` entries, so the
        // relative spelling of the fully qualified name covers both forms of the key.
        let values =
            maddpg_learn::settings::parse_ros_params(bytes, origin, &fqn[1..]).map_err(|e| {
                use maddpg_learn::settings::ParamError;
                match e {
                    ParamError::File { path, message } => ParamsError::File { path, message },
                    other => ParamsError::File {
                        path: origin.to_string(),
                        message: other.to_string(),
                    },
                }
            })?;
        for (name, value) in &values {
            self.apply_json(name, value, origin)?;
        }
        Ok(())
    }

    /// Sets `name` from a file or command-line value, checking name, type and range
    /// (integers are accepted for doubles); `origin` is the file or `command line`.
    /// Read-only parameters can be set this way, as ROS 2 overrides can.
    pub fn apply_json(
        &mut self,
        name: &str,
        value: &Value,
        origin: &str,
    ) -> Result<(), ParamsError> {
        let known = self.names();
        let Some((decl, current)) = self.entries.get_mut(name) else {
            return Err(ParamsError::Unknown {
                origin: origin.into(),
                name: name.into(),
                known,
            });
        };
        let expected = decl.parameter_type();
        let v = ParameterValue::from_json_as(value, expected).map_err(|message| {
            ParamsError::WrongType {
                origin: origin.into(),
                name: name.into(),
                expected,
                message,
            }
        })?;
        if let Some(message) = decl.out_of_range(&v) {
            return Err(ParamsError::OutOfRange {
                origin: origin.into(),
                name: name.into(),
                message,
            });
        }
        *current = v;
        self.origins.insert(name.to_string(), origin.to_string());
        Ok(())
    }

    /// The file or `command line` that set `name` at start-up; `None` for a default.
    pub fn origin(&self, name: &str) -> Option<&str> {
        self.origins.get(name).map(String::as_str)
    }
}

impl Default for ParamTable {
    /// The same as [`ParamTable::new`].
    fn default() -> Self {
        Self::new()
    }
}

/// A double that is exactly an `f32`, respelled by its shortest `f32` decimal.
/// The ROS 2 type of a declared kind.
fn ros_type(kind: ParamKind) -> ParameterType {
    match kind {
        ParamKind::Bool => ParameterType::Bool,
        ParamKind::Integer => ParameterType::Integer,
        ParamKind::Double => ParameterType::Double,
        ParamKind::String => ParameterType::String,
        ParamKind::IntegerArray => ParameterType::IntegerArray,
        ParamKind::DoubleArray => ParameterType::DoubleArray,
        ParamKind::StringArray => ParameterType::StringArray,
    }
}

fn tidy_f32(value: ParameterValue) -> ParameterValue {
    let tidy = |d: f64| {
        let f = d as f32;
        if f64::from(f) == d && f.is_finite() {
            f.to_string().parse::<f64>().unwrap_or(d)
        } else {
            d
        }
    };
    match value {
        ParameterValue::Double(d) => ParameterValue::Double(tidy(d)),
        ParameterValue::DoubleArray(v) => {
            ParameterValue::DoubleArray(v.into_iter().map(tidy).collect())
        }
        other => other,
    }
}

#[cfg(test)]
mod tests;

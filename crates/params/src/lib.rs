//! Parameters declared once. [`params!`] takes one table (name, type, default, range,
//! description, read-only-while-running, command-line flag) and makes from it the typed
//! struct the code reads, its defaults, its range checks and [`ParamSpec`]s, from which
//! the nodes build their ROS 2 declarations, the command line its flags and `--list-params`,
//! and the README its tables ([`markdown_table`]). Knows no ROS.
//!
//! ```
//! maddpg_params::params! {
//!     /// How a robot drives.
//!     #[derive(Clone, Debug, PartialEq)]
//!     pub struct Drive {
//!         /// Top speed, m/s.
//!         #[param(range(0.0, 10.0), flag)]
//!         speed: f64 = 1.5,
//!         /// Name of the robot.
//!         #[param(read_only)]
//!         name: String = "r1".to_string(),
//!     }
//! }
//! use maddpg_params::Params;
//! let d = Drive::defaults(());
//! assert_eq!(d.speed, 1.5);
//! assert_eq!(Drive::specs(())[0].description, "Top speed, m/s.");
//! assert!(Drive { speed: 11.0, ..d }.check_ranges().is_err());
//! ```

use std::collections::BTreeMap;
use std::fmt;

use serde::Serialize;
use serde::de::DeserializeOwned;
pub use serde_json::Value;

/// The kind of value a parameter holds, as ROS 2 parameter types name them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKind {
    /// `true` or `false`.
    Bool,
    /// A 64-bit signed integer.
    Integer,
    /// A 64-bit float.
    Double,
    /// A string (a choice among names, when [`ParamSpec::choices`] is set).
    String,
    /// A list of integers.
    IntegerArray,
    /// A list of floats.
    DoubleArray,
    /// A list of strings.
    StringArray,
}

impl ParamKind {
    /// The name ROS 2 gives the type (`integer`, `double_array`...).
    pub fn ros_name(self) -> &'static str {
        match self {
            ParamKind::Bool => "bool",
            ParamKind::Integer => "integer",
            ParamKind::Double => "double",
            ParamKind::String => "string",
            ParamKind::IntegerArray => "integer_array",
            ParamKind::DoubleArray => "double_array",
            ParamKind::StringArray => "string_array",
        }
    }

    fn is_integer(self) -> bool {
        matches!(self, ParamKind::Integer | ParamKind::IntegerArray)
    }
}

/// The values a numeric parameter (or each element of a numeric list) may take, both
/// ends included.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamRange {
    /// Integers from `from` to `to`.
    Integer {
        /// Smallest value.
        from: i64,
        /// Largest value.
        to: i64,
    },
    /// Floats from `from` to `to`.
    Double {
        /// Smallest value.
        from: f64,
        /// Largest value.
        to: f64,
    },
}

impl ParamRange {
    /// The range of a parameter of `kind`; integer ends are rounded toward the range and
    /// saturate (so `i64::MAX` stays itself).
    pub fn new(kind: ParamKind, from: f64, to: f64) -> Self {
        if kind.is_integer() {
            ParamRange::Integer {
                from: from.ceil() as i64,
                to: to.floor() as i64,
            }
        } else {
            ParamRange::Double { from, to }
        }
    }

    /// Whether a number (or every number of a list) lies in the range; other values do.
    pub fn contains(&self, value: &Value) -> bool {
        match value {
            Value::Array(items) => items.iter().all(|v| self.contains(v)),
            Value::Number(n) => match *self {
                ParamRange::Integer { from, to } => match n.as_i64() {
                    Some(v) => (from..=to).contains(&v),
                    // A fraction, or beyond i64: no integer range holds it.
                    None => false,
                },
                ParamRange::Double { from, to } => {
                    n.as_f64().is_some_and(|v| (from..=to).contains(&v))
                }
            },
            _ => true,
        }
    }

    /// What `name` must be: `episodes must be at least 1`, `rate must be in [0.1, 10000]`.
    pub fn requirement(&self, name: &str) -> String {
        match *self {
            ParamRange::Integer { from, to } if to == i64::MAX => {
                format!("{name} must be at least {from}")
            }
            ParamRange::Integer { from, to } => format!("{name} must be in [{from}, {to}]"),
            ParamRange::Double { from, to } if to == f64::MAX => {
                format!("{name} must be at least {from}")
            }
            ParamRange::Double { from, to } => format!("{name} must be in [{from}, {to}]"),
        }
    }
}

impl fmt::Display for ParamRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ParamRange::Integer { from, to } if to == i64::MAX => write!(f, ">= {from}"),
            ParamRange::Integer { from, to } => write!(f, "{from} to {to}"),
            ParamRange::Double { from, to } if to == f64::MAX => write!(f, ">= {from}"),
            ParamRange::Double { from, to } => write!(f, "{from} to {to}"),
        }
    }
}

/// One parameter: everything its declaration says.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSpec {
    /// Its name, the field's.
    pub name: &'static str,
    /// What it sets, from the field's doc comment (lines joined by spaces).
    pub description: String,
    /// Its default, in the context the specs were made for (a game, say).
    pub default: Value,
    /// The kind of value.
    pub kind: ParamKind,
    /// The values it may take, for numbers.
    pub range: Option<ParamRange>,
    /// The names it may take, for a choice.
    pub choices: Option<Vec<&'static str>>,
    /// What each choice names (`game`), for refusals: "unknown game 'tag'".
    pub noun: Option<&'static str>,
    /// Fixed once the program or node runs: a change would not take effect.
    pub read_only: bool,
    /// Also a named flag of the command line (`--max-episode-len` for `max_episode_len`).
    pub flag: bool,
}

impl ParamSpec {
    /// The command-line flag's long name: the parameter's, with `-` for `_`.
    pub fn flag_name(&self) -> String {
        self.name.replace('_', "-")
    }

    /// `Err` with the requirement when `value` is a number outside the range or a name
    /// outside the choices.
    pub fn check(&self, value: &Value) -> Result<(), String> {
        if let Some(range) = &self.range
            && !range.contains(value)
        {
            let beyond_i64 = |v: &Value| v.as_u64().is_some_and(|u| u > i64::MAX as u64);
            let too_wide = match value {
                Value::Array(items) => items.iter().any(beyond_i64),
                v => beyond_i64(v),
            };
            if too_wide {
                return Err(format!(
                    "{} must be at most {} (ROS 2 integers are 64-bit signed), got {value}",
                    self.name,
                    i64::MAX
                ));
            }
            return Err(format!("{}, got {}", range.requirement(self.name), value));
        }
        if let (Some(choices), Value::String(s)) = (&self.choices, value)
            && !choices.contains(&s.as_str())
        {
            return Err(format!(
                "{} must be one of {}, got '{s}'",
                self.name,
                choices.join(", ")
            ));
        }
        Ok(())
    }
}

/// A Rust type a parameter can have: what kind of ROS 2 value it is, and for a choice
/// among names, the names.
pub trait ParamType: Serialize {
    /// The ROS 2 kind of its values.
    const KIND: ParamKind;
    /// The value as JSON, as a person would write it (an `f32` by its shortest spelling,
    /// `0.01` rather than `0.009999999776482582`).
    fn to_json(&self) -> Value {
        serde_json::to_value(self).unwrap_or(Value::Null)
    }
    /// The names a choice may take, as the parameter spells them.
    fn choices() -> Option<Vec<&'static str>> {
        None
    }
    /// What each choice names (`game`), if refusals should say it.
    fn noun() -> Option<&'static str> {
        None
    }
}

macro_rules! param_types {
    ($($kind:ident: $($t:ty),+;)*) => {
        $($(impl ParamType for $t {
            const KIND: ParamKind = ParamKind::$kind;
        })+)*
    };
}

param_types! {
    Bool: bool;
    Integer: i8, i16, i32, i64, u8, u16, u32, u64, usize;
    Double: f64;
    String: String;
    IntegerArray: Vec<i64>, Vec<u32>, Vec<u64>, Vec<usize>;
    DoubleArray: Vec<f64>;
    StringArray: Vec<String>;
}

/// An `f32` as the `f64` of its shortest spelling: what it reads back from unchanged.
fn f32_json(v: f32) -> Value {
    v.to_string()
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

impl ParamType for f32 {
    const KIND: ParamKind = ParamKind::Double;
    fn to_json(&self) -> Value {
        f32_json(*self)
    }
}

impl ParamType for Vec<f32> {
    const KIND: ParamKind = ParamKind::DoubleArray;
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(|v| f32_json(*v)).collect())
    }
}

/// A struct declared with [`params!`]: typed fields with one declaration each.
pub trait Params: Sized + Serialize + DeserializeOwned {
    /// What the defaults depend on (a game), or `()`.
    type Context: Copy;

    /// Every field at its default for `ctx`.
    fn defaults(ctx: Self::Context) -> Self;

    /// Every parameter's declaration, in order, with its default for `ctx`.
    fn specs(ctx: Self::Context) -> Vec<ParamSpec>;

    /// Every parameter's name, in declaration order.
    fn names() -> Vec<&'static str>;

    /// Every value by name, as JSON values.
    fn to_values(&self) -> BTreeMap<String, Value> {
        match serde_json::to_value(self) {
            Ok(Value::Object(m)) => m.into_iter().collect(),
            _ => BTreeMap::new(),
        }
    }

    /// The struct from values by name; every field must be present and of its type.
    fn from_values(values: &BTreeMap<String, Value>) -> Result<Self, String> {
        let map: serde_json::Map<String, Value> =
            values.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        serde_json::from_value(Value::Object(map)).map_err(|e| e.to_string())
    }

    /// `Err` naming the first value outside its declared range or choices.
    fn check_ranges(&self) -> Result<(), String>;
}

/// A table of parameters in Markdown: name, type, default, range or choices, and what it
/// sets (read-only ones marked), for the README.
pub fn markdown_table(specs: &[ParamSpec]) -> String {
    let mut out = String::from("| parameter | type | default | values | what it sets |\n");
    out.push_str("|---|---|---|---|---|\n");
    for s in specs {
        let values = match (&s.range, &s.choices) {
            (_, Some(c)) => c.join(", "),
            (Some(r), None) => r.to_string(),
            (None, None) => String::new(),
        };
        let default = match &s.default {
            Value::String(v) if v.is_empty() => "\"\"".to_string(),
            Value::String(v) => v.clone(),
            other => other.to_string(),
        };
        let fixed = if s.read_only { " (read-only)" } else { "" };
        out.push_str(&format!(
            "| `{}` | {} | `{}` | {} | {}{} |\n",
            s.name,
            s.kind.ros_name(),
            default,
            values,
            s.description.replace('|', "\\|"),
            fixed
        ));
    }
    out
}

/// The line a ROS 2 parameter file holds for parameter `name`, at `indent`, when its
/// value is an empty array and so is its default: a comment. rcl gives `[]` no type and
/// rclpy then refuses to declare the parameter, so the entry is left out, and a reader
/// gives it its default. (An empty array that is not the default stays `[]`: leaving it
/// out would read back as the default.)
pub fn empty_array_default_line(indent: &str, name: &str) -> String {
    format!("{indent}# {name}: [] (the default; ROS 2 parameter files cannot type an empty array)")
}

/// The doc lines of a field as one description.
#[doc(hidden)]
pub fn join_doc(lines: &[&str]) -> String {
    lines
        .iter()
        .map(|l| l.trim())
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Declares a parameter struct once. Each field: its doc comment (the description), an
/// optional `#[param(...)]` with `range(from, to)`, `choices("a", "b")` (for a string),
/// `read_only` and `flag` in any order,
/// then `name: Type = default`. `struct Name for ctx: Context { ... }` lets defaults use
/// `ctx` (a game, say); without `for`, the context is `()`. Field types implement
/// [`ParamType`] and serde's traits; the caller's crate must depend on serde.
#[macro_export]
macro_rules! params {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident for $ctx:ident : $ctxty:ty {
            $(
                $(#[doc = $doc:expr])*
                $(#[param($($opt:tt)*)])?
                $field:ident : $ty:ty = $default:expr
            ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(::serde::Serialize, ::serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        $vis struct $name {
            $(
                $(#[doc = $doc])*
                pub $field: $ty,
            )*
        }

        impl $crate::Params for $name {
            type Context = $ctxty;

            #[allow(unused_variables)]
            fn defaults($ctx: $ctxty) -> Self {
                Self { $($field: $default,)* }
            }

            fn specs(ctx: $ctxty) -> Vec<$crate::ParamSpec> {
                let defaults = <Self as $crate::Params>::defaults(ctx);
                let mut specs = Self::declarations();
                let mut each = specs.iter_mut();
                $(
                    if let Some(spec) = each.next() {
                        spec.default = <$ty as $crate::ParamType>::to_json(&defaults.$field);
                    }
                )*
                specs
            }

            fn names() -> Vec<&'static str> {
                vec![$(stringify!($field)),*]
            }

            fn check_ranges(&self) -> Result<(), String> {
                // Ranges and choices do not depend on the context: no default is needed.
                let values = <Self as $crate::Params>::to_values(self);
                for spec in Self::declarations() {
                    if let Some(v) = values.get(spec.name) {
                        spec.check(v)?;
                    }
                }
                Ok(())
            }
        }

        impl $name {
            /// Every declaration but its default (null), which needs the context.
            fn declarations() -> Vec<$crate::ParamSpec> {
                vec![$({
                    let kind = <$ty as $crate::ParamType>::KIND;
                    #[allow(unused_mut)]
                    let mut spec = $crate::ParamSpec {
                        name: stringify!($field),
                        description: $crate::join_doc(&[$($doc),*]),
                        default: $crate::Value::Null,
                        kind,
                        range: None,
                        choices: <$ty as $crate::ParamType>::choices(),
                        noun: <$ty as $crate::ParamType>::noun(),
                        read_only: false,
                        flag: false,
                    };
                    $($crate::__param_options!(spec; $($opt)*);)?
                    spec
                }),*]
            }
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident { $($body:tt)* }
    ) => {
        $crate::params! {
            $(#[$meta])*
            $vis struct $name for _context: () { $($body)* }
        }
    };
}

/// The options of one `#[param(...)]`; an unknown option does not compile.
#[doc(hidden)]
#[macro_export]
macro_rules! __param_options {
    ($s:ident;) => {};
    ($s:ident; range($from:expr, $to:expr) $(, $($rest:tt)*)?) => {
        $s.range = Some($crate::ParamRange::new($s.kind, ($from) as f64, ($to) as f64));
        $crate::__param_options!($s; $($($rest)*)?);
    };
    ($s:ident; choices($($choice:expr),+) $(, $($rest:tt)*)?) => {
        $s.choices = Some(vec![$($choice),+]);
        $crate::__param_options!($s; $($($rest)*)?);
    };
    ($s:ident; read_only $(, $($rest:tt)*)?) => {
        $s.read_only = true;
        $crate::__param_options!($s; $($($rest)*)?);
    };
    ($s:ident; flag $(, $($rest:tt)*)?) => {
        $s.flag = true;
        $crate::__param_options!($s; $($($rest)*)?);
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        Fast,
        Slow,
    }

    impl ParamType for Mode {
        const KIND: ParamKind = ParamKind::String;
        fn choices() -> Option<Vec<&'static str>> {
            Some(vec!["fast", "slow"])
        }
    }

    params! {
        /// A test table whose defaults depend on a size.
        #[derive(Clone, Debug, PartialEq)]
        struct Sample for size: u32 {
            /// Steps of an episode;
            /// zero is refused.
            #[param(range(1, i64::MAX), flag)]
            steps: u32 = size * 2,
            /// Rate in hertz.
            #[param(read_only, range(0.5, 100.0))]
            rate: f64 = 10.0,
            /// A rate of learning.
            lr: f32 = 0.01,
            /// How it runs.
            mode: Mode = Mode::Fast,
            /// Its colour.
            #[param(choices("red", "blue"))]
            colour: String = "red".into(),
            /// Layers.
            #[param(range(1, 4096))]
            hidden: Vec<usize> = vec![64, 64],
        }
    }

    #[test]
    fn one_declaration_gives_defaults_specs_and_checks() {
        let d = Sample::defaults(5);
        assert_eq!(d.steps, 10);
        assert_eq!(
            Sample::names(),
            ["steps", "rate", "lr", "mode", "colour", "hidden"]
        );
        let specs = Sample::specs(5);
        assert_eq!(
            specs[0].description,
            "Steps of an episode; zero is refused."
        );
        assert_eq!(specs[0].default, serde_json::json!(10));
        assert_eq!(
            specs[0].range,
            Some(ParamRange::Integer {
                from: 1,
                to: i64::MAX
            })
        );
        assert!(specs[0].flag && !specs[0].read_only);
        assert_eq!(specs[0].flag_name(), "steps");
        assert!(specs[1].read_only && !specs[1].flag);
        assert_eq!(specs[1].kind, ParamKind::Double);
        assert_eq!(specs[2].default, serde_json::json!(0.01));
        assert_eq!(specs[3].choices, Some(vec!["fast", "slow"]));
        assert_eq!(specs[4].choices, Some(vec!["red", "blue"]));
        assert_eq!(specs[5].kind, ParamKind::IntegerArray);
        let green = Sample {
            colour: "green".into(),
            ..d.clone()
        };
        assert!(
            green
                .check_ranges()
                .unwrap_err()
                .contains("one of red, blue")
        );
        assert_eq!(d.check_ranges(), Ok(()));
        let zero = Sample {
            steps: 0,
            ..d.clone()
        };
        assert_eq!(
            zero.check_ranges(),
            Err("steps must be at least 1, got 0".to_string())
        );
        let fast = Sample {
            rate: 200.0,
            ..d.clone()
        };
        assert_eq!(
            fast.check_ranges(),
            Err("rate must be in [0.5, 100], got 200.0".to_string())
        );
        let wide = Sample {
            hidden: vec![64, 0],
            ..d.clone()
        };
        assert!(wide.check_ranges().is_err());
        let huge = serde_json::json!(u64::MAX);
        assert_eq!(
            Sample::specs(5)[0].check(&huge),
            Err(format!(
                "steps must be at most {} (ROS 2 integers are 64-bit signed), got {huge}",
                i64::MAX
            ))
        );
    }

    #[test]
    fn values_round_trip_and_unknown_names_are_refused() {
        let d = Sample::defaults(1);
        let mut values = d.to_values();
        assert_eq!(Sample::from_values(&values), Ok(d));
        values.insert("speed".into(), serde_json::json!(1));
        assert!(Sample::from_values(&values).unwrap_err().contains("speed"));
    }

    #[test]
    fn a_choice_outside_its_names_is_refused() {
        let spec = &Sample::specs(1)[3];
        assert!(spec.check(&serde_json::json!("fast")).is_ok());
        assert_eq!(
            spec.check(&serde_json::json!("warp")),
            Err("mode must be one of fast, slow, got 'warp'".to_string())
        );
    }

    #[test]
    fn the_markdown_table_has_a_row_per_parameter() {
        let t = markdown_table(&Sample::specs(3));
        let rows: Vec<&str> = t.lines().collect();
        assert_eq!(rows.len(), 2 + 6);
        assert_eq!(
            rows[2],
            "| `steps` | integer | `6` | >= 1 | Steps of an episode; zero is refused. |"
        );
        assert_eq!(
            rows[3],
            "| `rate` | double | `10.0` | 0.5 to 100 | Rate in hertz. (read-only) |"
        );
    }
}

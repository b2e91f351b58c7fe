//! Reading ROS 2 `.msg` files and comparing them with a [`RosMessage`](crate::RosMessage)
//! schema: what keeps the Rust structs and the ROS definitions from drifting apart.

use std::fmt;

/// One field of a `.msg` file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MsgField {
    /// The field's name.
    pub name: String,
    /// Its type in [`normalize_type`] form.
    pub ros_type: String,
    /// Its default value as written, if it has one.
    pub default: Option<String>,
}

/// One constant of a `.msg` file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MsgConstant {
    /// The constant's name.
    pub name: String,
    /// Its type in [`normalize_type`] form.
    pub ros_type: String,
    /// Its value as written.
    pub value: String,
}

/// The fields and constants of a `.msg` file, comments stripped.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MsgDefinition {
    /// The fields in declaration order.
    pub fields: Vec<MsgField>,
    /// The constants in declaration order.
    pub constants: Vec<MsgConstant>,
}

/// A line of a `.msg` file that is not a field, a constant, a comment or blank.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: cannot read `{text}`: {reason}")]
pub struct ParseError {
    /// 1-based line number.
    pub line: usize,
    /// The line without its comment.
    pub text: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// `name` without a leading `r#` (a Rust raw identifier such as `r#type` is the ROS field `type`).
pub const fn unraw(name: &'static str) -> &'static str {
    match name.as_bytes() {
        [b'r', b'#', rest @ ..] => match std::str::from_utf8(rest) {
            Ok(s) => s,
            Err(_) => name,
        },
        _ => name,
    }
}

/// A `.msg` type as this crate writes it: message types as `package/Name` (a bare `Name` is
/// in `package`, `Header` is `std_msgs/Header`, `package/msg/Name` loses its `msg`),
/// primitives and array suffixes (`[]`, `[36]`, `[<=5]`) unchanged.
pub fn normalize_type(package: &str, ty: &str) -> String {
    let (base, suffix) = match ty.find('[') {
        Some(i) => ty.split_at(i),
        None => (ty, ""),
    };
    let is_primitive =
        PRIMITIVES.contains(&base) || base.starts_with("string<=") || base.starts_with("wstring<=");
    let base = if is_primitive {
        base.to_string()
    } else {
        let parts: Vec<&str> = base.split('/').collect();
        match parts.as_slice() {
            [pkg, "msg", name] => format!("{pkg}/{name}"),
            [_, _] => base.to_string(),
            ["Header"] => "std_msgs/Header".to_string(),
            [name] => format!("{package}/{name}"),
            _ => base.to_string(),
        }
    };
    format!("{base}{suffix}")
}

/// `line` up to its first `#` outside a quoted string.
fn strip_comment(line: &str) -> &str {
    let mut quote: Option<char> = None;
    for (i, c) in line.char_indices() {
        match (quote, c) {
            (None, '#') => return &line[..i],
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            _ => {}
        }
    }
    line
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Reads the text of a `.msg` file of `package`.
pub fn parse_msg(package: &str, text: &str) -> Result<MsgDefinition, ParseError> {
    let mut def = MsgDefinition::default();
    for (k, raw) in text.lines().enumerate() {
        let line = strip_comment(raw).trim();
        if line.is_empty() {
            continue;
        }
        let err = |reason| ParseError {
            line: k + 1,
            text: line.to_string(),
            reason,
        };
        let (ty, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| err("a type without a name"))?;
        let rest = rest.trim();
        let ros_type = normalize_type(package, ty);
        // A constant is `TYPE NAME=VALUE` (spaces around `=` allowed); a default value
        // never has a bare identifier before an `=`.
        if let Some((name, value)) = rest.split_once('=') {
            let name = name.trim();
            if is_identifier(name) {
                def.constants.push(MsgConstant {
                    name: name.to_string(),
                    ros_type,
                    value: value.trim().to_string(),
                });
                continue;
            }
        }
        let (name, default) = match rest.split_once(char::is_whitespace) {
            Some((name, default)) => (name, Some(default.trim().to_string())),
            None => (rest, None),
        };
        if !is_identifier(name) {
            return Err(err("the field name is not an identifier"));
        }
        def.fields.push(MsgField {
            name: name.to_string(),
            ros_type,
            default,
        });
    }
    Ok(def)
}

struct Shown<'a>(Option<(&'a str, &'a str)>);

impl fmt::Display for Shown<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some((name, ty)) => write!(f, "`{ty} {name}`"),
            None => f.write_str("nothing"),
        }
    }
}

/// Every difference between a Rust schema and a `.msg` definition of `type_name`: fields
/// (name, type, order) and constants (name, type, value); empty when they agree.
pub fn compare_schema(
    type_name: &str,
    fields: &[crate::FieldSchema],
    constants: &[crate::ConstantSchema],
    def: &MsgDefinition,
) -> Vec<String> {
    let mut problems = Vec::new();
    for i in 0..fields.len().max(def.fields.len()) {
        let rust = fields.get(i).map(|&(n, t)| (n, t));
        let msg = def
            .fields
            .get(i)
            .map(|f| (f.name.as_str(), f.ros_type.as_str()));
        if rust != msg {
            problems.push(format!(
                "{type_name}: field {i}: the .msg has {}, the Rust struct has {}",
                Shown(msg),
                Shown(rust)
            ));
        }
    }
    for i in 0..constants.len().max(def.constants.len()) {
        let rust = constants.get(i).copied();
        let msg = def
            .constants
            .get(i)
            .map(|c| (c.name.as_str(), c.ros_type.as_str(), c.value.as_str()));
        if rust != msg {
            let show = |c: Option<(&str, &str, &str)>| match c {
                Some((n, t, v)) => format!("`{t} {n}={v}`"),
                None => "nothing".to_string(),
            };
            problems.push(format!(
                "{type_name}: constant {i}: the .msg has {}, the Rust struct has {}",
                show(msg),
                show(rust)
            ));
        }
    }
    problems
}

/// Every field whose schema type differs from the ROS type of its Rust type.
pub fn compare_rust_types(
    type_name: &str,
    fields: &[crate::FieldSchema],
    rust: &[(&'static str, String)],
) -> Vec<String> {
    let mut problems = Vec::new();
    if fields.len() != rust.len() {
        problems.push(format!(
            "{type_name}: the schema has {} fields, the struct {}",
            fields.len(),
            rust.len()
        ));
    }
    for (&(name, ty), (rust_name, rust_ty)) in fields.iter().zip(rust) {
        // `byte` is an octet on the wire, as `uint8` is, and both are `u8` in Rust.
        let same_type = ty == rust_ty || (ty == "byte" && rust_ty == "uint8");
        if name != *rust_name || !same_type {
            problems.push(format!(
                "{type_name}: the schema says `{ty} {name}`, the Rust type is `{rust_ty} {rust_name}`"
            ));
        }
    }
    problems
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"
# A header comment.
int32 ARROW=0
string NAME = "a # not a comment"   # a comment
Header header   # the legacy short name
float64 w 1
Point[] points
geometry_msgs/msg/Vector3 v
float64[36] covariance
string<=8 label "x=y"
uint8[<=4] small [1, 2]
"#;

    #[test]
    fn parses_fields_constants_defaults_and_comments() {
        let d = parse_msg("geometry_msgs", TEXT).unwrap();
        let fields: Vec<_> = d
            .fields
            .iter()
            .map(|f| (f.name.as_str(), f.ros_type.as_str(), f.default.as_deref()))
            .collect();
        assert_eq!(
            fields,
            [
                ("header", "std_msgs/Header", None),
                ("w", "float64", Some("1")),
                ("points", "geometry_msgs/Point[]", None),
                ("v", "geometry_msgs/Vector3", None),
                ("covariance", "float64[36]", None),
                ("label", "string<=8", Some("\"x=y\"")),
                ("small", "uint8[<=4]", Some("[1, 2]")),
            ]
        );
        let consts: Vec<_> = d
            .constants
            .iter()
            .map(|c| (c.name.as_str(), c.ros_type.as_str(), c.value.as_str()))
            .collect();
        assert_eq!(
            consts,
            [
                ("ARROW", "int32", "0"),
                ("NAME", "string", "\"a # not a comment\"")
            ]
        );
    }

    #[test]
    fn a_bad_line_is_an_error_with_its_number() {
        let e = parse_msg("p", "int32 x\nfloat64\n").unwrap_err();
        assert_eq!(e.line, 2);
        let e = parse_msg("p", "int32 3x\n").unwrap_err();
        assert_eq!(e.line, 1);
    }

    #[test]
    fn unraw_strips_only_the_raw_prefix() {
        assert_eq!(unraw("r#type"), "type");
        assert_eq!(unraw("rtype"), "rtype");
        assert_eq!(unraw("x"), "x");
    }

    #[test]
    fn matching_schema_has_no_problems() {
        let d = parse_msg("p", "uint8 A=1\nfloat64 x\nQ[] qs\n").unwrap();
        let fields: &[crate::FieldSchema] = &[("x", "float64"), ("qs", "p/Q[]")];
        assert!(compare_schema("p/msg/T", fields, &[("A", "uint8", "1")], &d).is_empty());
    }

    #[test]
    fn wrong_schemas_are_reported() {
        let d = parse_msg("p", "uint8 A=1\nfloat64 x\nfloat64 y\nQ[] qs\n").unwrap();
        let ok: &[crate::FieldSchema] = &[("x", "float64"), ("y", "float64"), ("qs", "p/Q[]")];
        let consts: &[crate::ConstantSchema] = &[("A", "uint8", "1")];
        // wrong type
        let wrong_type: &[crate::FieldSchema] =
            &[("x", "float32"), ("y", "float64"), ("qs", "p/Q[]")];
        let p = compare_schema("p/msg/T", wrong_type, consts, &d);
        assert_eq!(p.len(), 1, "{p:?}");
        assert!(
            p[0].contains("`float64 x`") && p[0].contains("`float32 x`"),
            "{p:?}"
        );
        // swapped order
        let swapped: &[crate::FieldSchema] = &[("y", "float64"), ("x", "float64"), ("qs", "p/Q[]")];
        assert_eq!(compare_schema("p/msg/T", swapped, consts, &d).len(), 2);
        // missing field
        let p = compare_schema("p/msg/T", &ok[..2], consts, &d);
        assert_eq!(p.len(), 1);
        assert!(p[0].contains("nothing"), "{p:?}");
        // wrong element type of a sequence
        let seq: &[crate::FieldSchema] = &[("x", "float64"), ("y", "float64"), ("qs", "p/Q")];
        assert_eq!(compare_schema("p/msg/T", seq, consts, &d).len(), 1);
        // wrong constant
        let p = compare_schema("p/msg/T", ok, &[("A", "uint8", "2")], &d);
        assert_eq!(p.len(), 1);
        assert!(p[0].contains("constant"), "{p:?}");
        assert!(compare_schema("p/msg/T", ok, consts, &d).is_empty());
    }
}

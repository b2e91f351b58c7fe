//! A node's command line, parsed the rcl way.
//!
//! Everything outside `--ros-args ... [--]` belongs to the node itself. Inside, rcl's
//! flags: `-p/--param [node:]name:=value`, `-r/--remap [node:]from:=to` (including
//! `__ns:=/x` and `__node:=y`), `--params-file FILE`, `--log-level [logger:=]LEVEL`,
//! `--log-config-file FILE`, `--log-file-name NAME`, `-e/--enclave NAME`,
//! `--enable-/--disable-{rosout,stdout,external-lib}-logs`. Several `--ros-args` blocks
//! may appear. Anything else inside a block is an error naming it.

use std::ffi::OsString;
use std::path::PathBuf;

use serde_json::Value;

use crate::names::{
    NameError, NodeIdentity, normalize_namespace, validate_node_name, validate_topic_name,
};

/// The flag that opens a block of ROS arguments.
pub const ROS_ARGS_FLAG: &str = "--ros-args";
/// The token that closes a block of ROS arguments.
pub const ROS_ARGS_END: &str = "--";

/// One `-p [node:]name:=value`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamArg {
    /// The node it is limited to (`my_node:` prefix), if any.
    pub node: Option<String>,
    /// The parameter name.
    pub name: String,
    /// The value, read as YAML (`true`, `3`, `0.5`, `text`, `"3"`, `[1, 2]`).
    pub value: Value,
}

/// What a remap rule renames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RemapKind {
    /// `__ns:=/x`: the node's namespace (made absolute).
    Namespace(String),
    /// `__node:=y` (or the older `__name:=y`): the node's name.
    NodeName(String),
    /// `from:=to`: a topic or service name, applied when the node creates one.
    Name {
        /// The name as the code spells it.
        from: String,
        /// The name to use instead.
        to: String,
    },
}

/// One `-r [node:]from:=to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// The node it is limited to (`my_node:` prefix), if any.
    pub node: Option<String>,
    /// What it renames.
    pub kind: RemapKind,
}

/// A log severity, as rcutils names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    /// `UNSET`: inherit.
    Unset,
    /// `DEBUG`.
    Debug,
    /// `INFO`.
    Info,
    /// `WARN`.
    Warn,
    /// `ERROR`.
    Error,
    /// `FATAL`.
    Fatal,
}

impl LogLevel {
    /// The level named `text`, case-insensitively.
    pub fn parse(text: &str) -> Option<Self> {
        Some(match text.to_ascii_uppercase().as_str() {
            "UNSET" => Self::Unset,
            "DEBUG" => Self::Debug,
            "INFO" => Self::Info,
            "WARN" => Self::Warn,
            "ERROR" => Self::Error,
            "FATAL" => Self::Fatal,
            _ => return None,
        })
    }
}

impl LogLevel {
    /// rcutils' severity number (`DEBUG` 10 ... `FATAL` 50; `UNSET` 0), what `/rosout`
    /// messages carry in `level`.
    pub fn severity(self) -> u8 {
        match self {
            Self::Unset => 0,
            Self::Debug => 10,
            Self::Info => 20,
            Self::Warn => 30,
            Self::Error => 40,
            Self::Fatal => 50,
        }
    }
}

/// Where a node's log lines go and from what severity, as its `--ros-args` ask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogOutput {
    /// Lines below this severity are dropped (rcl's default is info).
    pub min: LogLevel,
    /// Lines go to `/rosout` (`--disable-rosout-logs` turns it off).
    pub rosout: bool,
    /// Lines go to the console, stderr (`--disable-stdout-logs` turns it off).
    pub console: bool,
}

/// One `--log-level [logger:=]LEVEL`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLevelArg {
    /// The logger it applies to; `None` is the default level.
    pub logger: Option<String>,
    /// The minimum severity.
    pub level: LogLevel,
}

/// Everything found on a node's command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// The node's own arguments, in order, without the ROS blocks.
    pub user_args: Vec<String>,
    /// `-p` assignments in order.
    pub params: Vec<ParamArg>,
    /// `--params-file` paths in order.
    pub params_files: Vec<PathBuf>,
    /// `-r` rules in order (the first matching rule wins, as in rcl).
    pub remaps: Vec<Remap>,
    /// `--log-level` settings in order.
    pub log_levels: Vec<LogLevelArg>,
    /// `--log-config-file`.
    pub log_config_file: Option<PathBuf>,
    /// `--log-file-name`.
    pub log_file_name: Option<String>,
    /// `--enable-rosout-logs` / `--disable-rosout-logs` (the last one wins).
    pub rosout_logs: Option<bool>,
    /// `--enable-stdout-logs` / `--disable-stdout-logs`.
    pub stdout_logs: Option<bool>,
    /// `--enable-external-lib-logs` / `--disable-external-lib-logs`.
    pub external_lib_logs: Option<bool>,
    /// `-e` / `--enclave`.
    pub enclave: Option<String>,
}

/// A command line that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RosArgsError {
    /// An argument that is not UTF-8.
    #[error("command-line argument {index} is not valid UTF-8: {lossy:?}")]
    NotUtf8 {
        /// Its position (0 is the first after the program name).
        index: usize,
        /// It with bad bytes replaced.
        lossy: String,
    },
    /// Arguments outside `--ros-args` that the node does not take (every setting of
    /// these nodes is a ROS argument).
    #[error(
        "unknown argument{} {}: the node takes only ROS arguments, after --ros-args (-p name:=value, -r __ns:=/x, --params-file F); --list-params goes right after the node kind",
        if .0.len() == 1 { "" } else { "s" },
        .0.iter().map(|a| format!("'{a}'")).collect::<Vec<_>>().join(" ")
    )]
    UnknownArguments(Vec<String>),
    /// A flag at the end of the line without its value.
    #[error("'{flag}' needs a value: {expected}")]
    MissingValue {
        /// The flag.
        flag: String,
        /// What should follow.
        expected: &'static str,
    },
    /// A bad `-p` assignment.
    #[error("bad parameter assignment '{flag} {arg}': {reason} (expected [node:]name:=value)")]
    BadParam {
        /// `-p` or `--param`.
        flag: String,
        /// The argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad `-r` rule.
    #[error(
        "bad remap rule '{flag} {arg}': {reason} (expected [node:]from:=to, [node:]__ns:=/namespace or [node:]__node:=name)"
    )]
    BadRemap {
        /// `-r` or `--remap`.
        flag: String,
        /// The argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad `--log-level` value.
    #[error(
        "bad log level '--log-level {arg}': {reason} (expected LEVEL or logger:=LEVEL with LEVEL one of debug, info, warn, error, fatal, unset)"
    )]
    BadLogLevel {
        /// The argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// A bad `--enclave` value.
    #[error("bad enclave '{arg}': {reason} (expected an absolute path like /foo/bar)")]
    BadEnclave {
        /// The argument.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// Arguments inside `--ros-args` that are no ROS flag.
    #[error(
        "unknown ROS arguments {args:?} after --ros-args (known: -p/--param, -r/--remap, --params-file, --log-level, --log-config-file, --log-file-name, -e/--enclave, --enable-/--disable-rosout-logs, -stdout-logs, -external-lib-logs; end the block with --)"
    )]
    Unknown {
        /// Every unknown argument, in order.
        args: Vec<String>,
    },
}

impl RosArgs {
    /// Parses this process's arguments (without the program name).
    pub fn from_env() -> Result<Self, RosArgsError> {
        Self::from_os_args(std::env::args_os().skip(1))
    }

    /// The log output for a node whose logger is `logger` (rclpy's dotted name,
    /// `poacher.policy`), as rcl settles it: the last `--log-level` naming that logger,
    /// else the last naming none, else info (`unset` also means info); `/rosout` and the
    /// console on unless disabled.
    pub fn log_output(&self, logger: &str) -> LogOutput {
        let last = |wanted: Option<&str>| {
            self.log_levels
                .iter()
                .rev()
                .find(|l| l.logger.as_deref() == wanted)
                .map(|l| l.level)
        };
        let min = match last(Some(logger)).or_else(|| last(None)) {
            None | Some(LogLevel::Unset) => LogLevel::Info,
            Some(level) => level,
        };
        LogOutput {
            min,
            rosout: self.rosout_logs.unwrap_or(true),
            console: self.stdout_logs.unwrap_or(true),
        }
    }

    /// Parses arguments that may not be UTF-8 (without the program name).
    pub fn from_os_args(args: impl IntoIterator<Item = OsString>) -> Result<Self, RosArgsError> {
        let args = args
            .into_iter()
            .enumerate()
            .map(|(index, a)| {
                a.into_string().map_err(|a| RosArgsError::NotUtf8 {
                    index,
                    lossy: a.to_string_lossy().into_owned(),
                })
            })
            .collect::<Result<Vec<String>, _>>()?;
        Self::parse(args)
    }

    /// Parses arguments (without the program name).
    pub fn parse<I, S>(args: I) -> Result<Self, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<str>,
    {
        let mut out = RosArgs::default();
        let mut unknown = Vec::new();
        let mut in_block = false;
        let mut it = args.into_iter().map(|s| s.as_ref().to_string());
        while let Some(arg) = it.next() {
            if !in_block {
                if arg == ROS_ARGS_FLAG {
                    in_block = true;
                } else {
                    out.user_args.push(arg);
                }
                continue;
            }
            let mut value = |expected: &'static str| {
                it.next().ok_or_else(|| RosArgsError::MissingValue {
                    flag: arg.clone(),
                    expected,
                })
            };
            match arg.as_str() {
                ROS_ARGS_END => in_block = false,
                ROS_ARGS_FLAG => {}
                "-p" | "--param" => {
                    let v = value("[node:]name:=value")?;
                    out.params.push(parse_param(&arg, &v)?);
                }
                "-r" | "--remap" => {
                    let v = value("[node:]from:=to")?;
                    out.remaps.push(parse_remap(&arg, &v)?);
                }
                "--params-file" => out
                    .params_files
                    .push(PathBuf::from(value("a parameter YAML file")?)),
                "--log-level" => {
                    let v = value("LEVEL or logger:=LEVEL")?;
                    out.log_levels.push(parse_log_level(&v)?);
                }
                "--log-config-file" => {
                    out.log_config_file = Some(PathBuf::from(value("a log configuration file")?))
                }
                "--log-file-name" => out.log_file_name = Some(value("a log file name")?),
                "-e" | "--enclave" => {
                    let v = value("an enclave path like /foo/bar")?;
                    out.enclave = Some(parse_enclave(&v)?);
                }
                "--enable-rosout-logs" => out.rosout_logs = Some(true),
                "--disable-rosout-logs" => out.rosout_logs = Some(false),
                "--enable-stdout-logs" => out.stdout_logs = Some(true),
                "--disable-stdout-logs" => out.stdout_logs = Some(false),
                "--enable-external-lib-logs" => out.external_lib_logs = Some(true),
                "--disable-external-lib-logs" => out.external_lib_logs = Some(false),
                other => match other.strip_prefix("--enclave=") {
                    Some(v) => out.enclave = Some(parse_enclave(v)?),
                    None => unknown.push(arg),
                },
            }
        }
        if unknown.is_empty() {
            Ok(out)
        } else {
            Err(RosArgsError::Unknown { args: unknown })
        }
    }

    /// The node's final name and namespace: `default_name` / `default_namespace` as the
    /// code gives them, changed by the first `__node` and the first `__ns` rule that is
    /// untargeted or targeted at `default_name` (rcl: the leftmost matching rule wins).
    pub fn node_identity(
        &self,
        default_name: &str,
        default_namespace: &str,
    ) -> Result<NodeIdentity, NameError> {
        validate_node_name(default_name)?;
        let name = self
            .first_rule(default_name, |k| match k {
                RemapKind::NodeName(n) => Some(n.as_str()),
                _ => None,
            })
            .unwrap_or(default_name);
        let namespace = self
            .first_rule(default_name, |k| match k {
                RemapKind::Namespace(n) => Some(n.as_str()),
                _ => None,
            })
            .unwrap_or(default_namespace);
        NodeIdentity::new(name, namespace)
    }

    /// The absolute topic or service name `name` resolves to on node `node`: expanded
    /// against the node, then replaced by the first matching `from:=to` rule (untargeted
    /// or targeted at the node's final name), whose sides are expanded the same way.
    pub fn resolve_topic_name(&self, name: &str, node: &NodeIdentity) -> String {
        let expanded = node.expand_topic_name(name);
        self.first_rule(&node.name, |k| match k {
            RemapKind::Name { from, to } if node.expand_topic_name(from) == expanded => {
                Some(node.expand_topic_name(to))
            }
            _ => None,
        })
        .unwrap_or(expanded)
    }

    /// What `pick` finds in the first remap rule (rcl: the leftmost) that has it and is
    /// untargeted or targeted at a node named `node_name`.
    fn first_rule<'a, T>(
        &'a self,
        node_name: &str,
        pick: impl Fn(&'a RemapKind) -> Option<T>,
    ) -> Option<T> {
        self.remaps
            .iter()
            .filter(|r| r.node.as_deref().is_none_or(|n| n == node_name))
            .find_map(|r| pick(&r.kind))
    }

    /// The `-p` assignments that apply to a node named `node_name`: untargeted ones
    /// first, then those targeted at it (which therefore win), each group in order.
    pub fn params_for(&self, node_name: &str) -> impl Iterator<Item = &ParamArg> {
        let untargeted = self.params.iter().filter(|p| p.node.is_none());
        let targeted = self
            .params
            .iter()
            .filter(move |p| p.node.as_deref() == Some(node_name));
        untargeted.chain(targeted)
    }
}

/// Splits `[node:]lhs:=rhs` (rcl: the first `:` before `:=` ends a node-name prefix).
fn split_rule(arg: &str) -> Result<(Option<&str>, &str, &str), String> {
    let (lhs, rhs) = arg
        .split_once(":=")
        .ok_or_else(|| "there is no ':='".to_string())?;
    let (node, lhs) = match lhs.split_once(':') {
        Some((node, rest)) => {
            validate_node_name(node).map_err(|e| e.to_string())?;
            (Some(node), rest)
        }
        None => (None, lhs),
    };
    if lhs.is_empty() {
        return Err("nothing before ':='".into());
    }
    Ok((node, lhs, rhs))
}

/// Checks a parameter name: dot-separated tokens of `[A-Za-z0-9_]`.
pub fn validate_param_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("the parameter name is empty".into());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '.'))
    {
        return Err(format!(
            "character {c:?} is not allowed in parameter name '{name}' (letters, digits, '_' and '.')"
        ));
    }
    if name.split('.').any(str::is_empty) {
        return Err(format!(
            "parameter name '{name}' has an empty part between dots"
        ));
    }
    Ok(())
}

/// Reads a `-p` value as YAML, as rcl does; a mapping or nothing is an error.
pub fn parse_param_value(text: &str) -> Result<Value, String> {
    let value: Value =
        serde_norway::from_str(text).map_err(|e| format!("value '{text}' is not YAML: {e}"))?;
    match value {
        Value::Null => Err(format!(
            "value '{text}' is empty or null; give a bool, number, string or list"
        )),
        Value::Object(_) => Err(format!(
            "value '{text}' is a mapping; give a bool, number, string or list"
        )),
        v => Ok(v),
    }
}

fn parse_param(flag: &str, arg: &str) -> Result<ParamArg, RosArgsError> {
    let bad = |reason: String| RosArgsError::BadParam {
        flag: flag.to_string(),
        arg: arg.to_string(),
        reason,
    };
    let (node, name, value) = split_rule(arg).map_err(bad)?;
    validate_param_name(name).map_err(bad)?;
    Ok(ParamArg {
        node: node.map(str::to_string),
        name: name.to_string(),
        value: parse_param_value(value).map_err(bad)?,
    })
}

fn parse_remap(flag: &str, arg: &str) -> Result<Remap, RosArgsError> {
    let bad = |reason: String| RosArgsError::BadRemap {
        flag: flag.to_string(),
        arg: arg.to_string(),
        reason,
    };
    let (node, from, to) = split_rule(arg).map_err(bad)?;
    if to.is_empty() {
        return Err(bad("nothing after ':='".into()));
    }
    let kind = match from {
        "__ns" => RemapKind::Namespace(normalize_namespace(to).map_err(|e| bad(e.to_string()))?),
        "__node" | "__name" => {
            validate_node_name(to).map_err(|e| bad(e.to_string()))?;
            RemapKind::NodeName(to.to_string())
        }
        _ => {
            validate_topic_name(from).map_err(|e| bad(e.to_string()))?;
            validate_topic_name(to).map_err(|e| bad(e.to_string()))?;
            RemapKind::Name {
                from: from.to_string(),
                to: to.to_string(),
            }
        }
    };
    Ok(Remap {
        node: node.map(str::to_string),
        kind,
    })
}

fn parse_log_level(arg: &str) -> Result<LogLevelArg, RosArgsError> {
    let bad = |reason: String| RosArgsError::BadLogLevel {
        arg: arg.to_string(),
        reason,
    };
    let (logger, level) = match arg.split_once(":=") {
        Some(("", _)) => return Err(bad("the logger name is empty".into())),
        Some((logger, level)) => (Some(logger.to_string()), level),
        None => (None, arg),
    };
    let level = LogLevel::parse(level).ok_or_else(|| bad(format!("unknown level '{level}'")))?;
    Ok(LogLevelArg { logger, level })
}

fn parse_enclave(arg: &str) -> Result<String, RosArgsError> {
    let bad = |reason: String| RosArgsError::BadEnclave {
        arg: arg.to_string(),
        reason,
    };
    if !arg.starts_with('/') {
        return Err(bad("it is not absolute".into()));
    }
    normalize_namespace(arg).map_err(|e| bad(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_flags_settle_the_output_as_rcl_does() {
        let parse = |a: &[&str]| RosArgs::from_os_args(a.iter().map(OsString::from)).unwrap();
        let plain = parse(&[]).log_output("poacher.policy");
        assert_eq!(
            plain,
            LogOutput {
                min: LogLevel::Info,
                rosout: true,
                console: true
            }
        );
        let a = parse(&[
            "--ros-args",
            "--log-level",
            "warn",
            "--log-level",
            "poacher.policy:=debug",
            "--disable-rosout-logs",
        ]);
        assert_eq!(a.log_output("poacher.policy").min, LogLevel::Debug);
        assert_eq!(a.log_output("simulator").min, LogLevel::Warn);
        assert!(!a.log_output("simulator").rosout && a.log_output("simulator").console);
        let b = parse(&[
            "--ros-args",
            "--log-level",
            "unset",
            "--disable-stdout-logs",
        ]);
        assert_eq!(b.log_output("trainer").min, LogLevel::Info);
        assert!(!b.log_output("trainer").console);
        assert_eq!(LogLevel::Warn.severity(), 30);
    }
    use proptest::prelude::*;
    use serde_json::json;

    fn parse(line: &str) -> Result<RosArgs, RosArgsError> {
        RosArgs::parse(line.split_whitespace())
    }

    #[test]
    fn arguments_outside_blocks_are_the_nodes_own() {
        let a = parse("--episodes 3 --ros-args -p a:=1 -- --fast --ros-args -r __ns:=/x").unwrap();
        assert_eq!(a.user_args, ["--episodes", "3", "--fast"]);
        assert_eq!(a.params.len(), 1);
        assert_eq!(a.remaps.len(), 1);
        let plain = parse("a -- b").unwrap();
        assert_eq!(plain.user_args, ["a", "--", "b"]);
        let empty = parse("--ros-args --").unwrap();
        assert_eq!(empty, RosArgs::default());
        assert_eq!(parse("--ros-args").unwrap(), RosArgs::default());
    }

    #[test]
    fn param_values_are_yaml() {
        let a = RosArgs::parse([
            "--ros-args",
            "-p",
            "b:=true",
            "--param",
            "i:=3",
            "-p",
            "d:=0.5",
            "-p",
            "s:=text",
            "-p",
            "q:=\"3\"",
            "-p",
            "l:=[1, 2]",
            "-p",
            "m:=[0.5, 1]",
            "-p",
            "n:=[a, b]",
            "-p",
            "sp:=two words",
            "-p",
            "deep.name_2:=-4",
        ])
        .unwrap();
        let got: Vec<(&str, &Value)> = a
            .params
            .iter()
            .map(|p| (p.name.as_str(), &p.value))
            .collect();
        assert_eq!(
            got,
            [
                ("b", &json!(true)),
                ("i", &json!(3)),
                ("d", &json!(0.5)),
                ("s", &json!("text")),
                ("q", &json!("3")),
                ("l", &json!([1, 2])),
                ("m", &json!([0.5, 1])),
                ("n", &json!(["a", "b"])),
                ("sp", &json!("two words")),
                ("deep.name_2", &json!(-4)),
            ]
        );
        assert!(a.params.iter().all(|p| p.node.is_none()));
    }

    #[test]
    fn node_targeted_params_and_their_precedence() {
        let a = parse("--ros-args -p trainer:lr:=0.1 -p lr:=0.2 -p other:lr:=0.3").unwrap();
        assert_eq!(a.params[0].node.as_deref(), Some("trainer"));
        let for_trainer: Vec<&Value> = a.params_for("trainer").map(|p| &p.value).collect();
        assert_eq!(for_trainer, [&json!(0.2), &json!(0.1)]);
        let for_other: Vec<&Value> = a.params_for("policy").map(|p| &p.value).collect();
        assert_eq!(for_other, [&json!(0.2)]);
    }

    #[test]
    fn bad_param_assignments_say_what_is_wrong() {
        for (line, says) in [
            ("--ros-args -p lr", "no ':='"),
            ("--ros-args -p :=3", "nothing before"),
            ("--ros-args -p lr:=", "empty or null"),
            ("--ros-args -p lr:=[1,", "not YAML"),
            ("--ros-args -p lr:={a:1}", "mapping"),
            ("--ros-args -p 9x:lr:=1", "invalid node name '9x'"),
            ("--ros-args -p l-r:=1", "'-'"),
            ("--ros-args -p a..b:=1", "empty part"),
        ] {
            let e = parse(line).unwrap_err();
            let text = e.to_string();
            assert!(matches!(e, RosArgsError::BadParam { .. }), "{line}: {e:?}");
            assert!(text.contains(says), "{line}: {text}");
            assert!(text.contains("[node:]name:=value"), "{text}");
        }
    }

    #[test]
    fn missing_values_name_the_flag() {
        for flag in [
            "-p",
            "--param",
            "-r",
            "--remap",
            "--params-file",
            "--log-level",
            "--log-config-file",
            "--log-file-name",
            "-e",
            "--enclave",
        ] {
            let e = parse(&format!("--ros-args {flag}")).unwrap_err();
            assert!(
                matches!(&e, RosArgsError::MissingValue { flag: f, .. } if f == flag),
                "{e:?}"
            );
            assert!(e.to_string().contains(&format!("'{flag}' needs a value")));
        }
    }

    #[test]
    fn remaps_of_name_namespace_and_topics() {
        let a = parse(
            "--ros-args -r __ns:=/ranger -r __node:=policy2 --remap cmd_vel:=/x/cmd -r trainer:__ns:=/t -r trainer:__name:=tr -r policy:odom:=odom2",
        )
        .unwrap();
        assert_eq!(
            a.remaps,
            [
                Remap {
                    node: None,
                    kind: RemapKind::Namespace("/ranger".into())
                },
                Remap {
                    node: None,
                    kind: RemapKind::NodeName("policy2".into())
                },
                Remap {
                    node: None,
                    kind: RemapKind::Name {
                        from: "cmd_vel".into(),
                        to: "/x/cmd".into()
                    }
                },
                Remap {
                    node: Some("trainer".into()),
                    kind: RemapKind::Namespace("/t".into())
                },
                Remap {
                    node: Some("trainer".into()),
                    kind: RemapKind::NodeName("tr".into())
                },
                Remap {
                    node: Some("policy".into()),
                    kind: RemapKind::Name {
                        from: "odom".into(),
                        to: "odom2".into()
                    }
                },
            ]
        );
        let relative = parse("--ros-args -r __ns:=uav").unwrap();
        assert_eq!(relative.remaps[0].kind, RemapKind::Namespace("/uav".into()));
    }

    #[test]
    fn node_identity_applies_the_first_matching_rule() {
        let a = parse("--ros-args -r __ns:=/a -r __ns:=/b -r __node:=x -r __node:=y").unwrap();
        let id = a.node_identity("trainer", "/").unwrap();
        assert_eq!(id.fully_qualified_name(), "/a/x");

        let targeted = parse(
            "--ros-args -r policy:__ns:=/p -r trainer:__ns:=/t -r trainer:__node:=tr -r __ns:=/all",
        )
        .unwrap();
        assert_eq!(
            targeted.node_identity("trainer", "").unwrap().to_string(),
            "/t/tr"
        );
        assert_eq!(
            targeted.node_identity("policy", "").unwrap().to_string(),
            "/p/policy"
        );
        assert_eq!(
            targeted.node_identity("simulator", "").unwrap().to_string(),
            "/all/simulator"
        );
        let none = parse("").unwrap();
        assert_eq!(
            none.node_identity("policy", "ranger").unwrap().to_string(),
            "/ranger/policy"
        );
        assert!(none.node_identity("bad-name", "/").is_err());
        assert!(none.node_identity("ok", "/bad//ns").is_err());
    }

    #[test]
    fn topic_remaps_resolve_like_rcl() {
        let a = parse("--ros-args -r cmd_vel:=/mux/cmd -r cmd_vel:=/later -r policy:odom:=~/odom -r other:clock:=/x")
            .unwrap();
        let id = NodeIdentity::new("policy", "/ranger").unwrap();
        assert_eq!(a.resolve_topic_name("cmd_vel", &id), "/mux/cmd");
        assert_eq!(a.resolve_topic_name("/ranger/cmd_vel", &id), "/mux/cmd");
        assert_eq!(a.resolve_topic_name("odom", &id), "/ranger/policy/odom");
        assert_eq!(a.resolve_topic_name("clock", &id), "/ranger/clock");
        assert_eq!(a.resolve_topic_name("/clock", &id), "/clock");
    }

    #[test]
    fn bad_remaps_say_what_is_wrong() {
        for (line, says) in [
            ("--ros-args -r foo", "no ':='"),
            ("--ros-args -r foo:=", "nothing after"),
            ("--ros-args -r :=bar", "nothing before"),
            ("--ros-args -r __ns:=/a//b", "invalid namespace '/a//b'"),
            (
                "--ros-args -r __node:=my-node",
                "invalid node name 'my-node'",
            ),
            ("--ros-args -r a-b:=c", "invalid topic name 'a-b'"),
            ("--ros-args -r x:y:z:=c", "invalid topic name 'y:z'"),
            ("--ros-args -r 1n:a:=b", "invalid node name '1n'"),
        ] {
            let e = parse(line).unwrap_err();
            let text = e.to_string();
            assert!(matches!(e, RosArgsError::BadRemap { .. }), "{line}: {e:?}");
            assert!(text.contains(says), "{line}: {text}");
        }
    }

    #[test]
    fn params_files_in_order() {
        let a =
            parse("--ros-args --params-file a.yaml -- x --ros-args --params-file b.yaml").unwrap();
        assert_eq!(
            a.params_files,
            [PathBuf::from("a.yaml"), PathBuf::from("b.yaml")]
        );
        assert_eq!(a.user_args, ["x"]);
    }

    #[test]
    fn logging_and_enclave_flags() {
        let a = parse(
            "--ros-args --log-level debug --log-level rcl:=WARN --log-config-file l.conf --log-file-name run --disable-rosout-logs --enable-stdout-logs --disable-external-lib-logs -e /maddpg/trainer",
        )
        .unwrap();
        assert_eq!(
            a.log_levels,
            [
                LogLevelArg {
                    logger: None,
                    level: LogLevel::Debug
                },
                LogLevelArg {
                    logger: Some("rcl".into()),
                    level: LogLevel::Warn
                },
            ]
        );
        assert_eq!(a.log_config_file, Some(PathBuf::from("l.conf")));
        assert_eq!(a.log_file_name.as_deref(), Some("run"));
        assert_eq!(a.rosout_logs, Some(false));
        assert_eq!(a.stdout_logs, Some(true));
        assert_eq!(a.external_lib_logs, Some(false));
        assert_eq!(a.enclave.as_deref(), Some("/maddpg/trainer"));
        let b = parse("--ros-args --enclave /x --enclave=/y").unwrap();
        assert_eq!(b.enclave.as_deref(), Some("/y"));

        let e = parse("--ros-args --log-level loud")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown level 'loud'") && e.contains("debug, info"),
            "{e}"
        );
        let e = parse("--ros-args --log-level :=info")
            .unwrap_err()
            .to_string();
        assert!(e.contains("logger name is empty"), "{e}");
        let e = parse("--ros-args -e relative").unwrap_err().to_string();
        assert!(e.contains("bad enclave 'relative'"), "{e}");
    }

    #[test]
    fn unknown_flags_inside_a_block_are_all_named() {
        let e = parse("--verbose --ros-args --param-file x.yaml -x -- --other").unwrap_err();
        assert_eq!(
            e,
            RosArgsError::Unknown {
                args: vec!["--param-file".into(), "x.yaml".into(), "-x".into()]
            }
        );
        let text = e.to_string();
        assert!(
            text.contains("--param-file") && text.contains("-x"),
            "{text}"
        );
        assert!(
            text.contains("--params-file"),
            "lists the known flags: {text}"
        );
    }

    #[cfg(unix)]
    #[test]
    fn non_utf8_arguments_are_an_error_not_a_panic() {
        use std::os::unix::ffi::OsStringExt;
        let args = vec![OsString::from("ok"), OsString::from_vec(vec![0x66, 0xff])];
        let e = RosArgs::from_os_args(args).unwrap_err();
        assert!(matches!(e, RosArgsError::NotUtf8 { index: 1, .. }), "{e:?}");
    }

    fn arg_strategy() -> impl Strategy<Value = String> {
        prop_oneof![
            Just("--ros-args".to_string()),
            Just("--".to_string()),
            Just("-p".to_string()),
            Just("-r".to_string()),
            Just("--params-file".to_string()),
            Just("--log-level".to_string()),
            Just("-e".to_string()),
            Just("__ns:=/x".to_string()),
            Just("a:b:=c".to_string()),
            "[a-z_:=/~{}.\\[\\], 0-9-]{0,12}",
            "\\PC{0,16}",
        ]
    }

    proptest! {
        #[test]
        fn any_command_line_parses_or_errors_without_panicking(
            args in proptest::collection::vec(arg_strategy(), 0..12)
        ) {
            if let Ok(a) = RosArgs::parse(&args) {
                if let Ok(id) = a.node_identity("node", "/") {
                    let _ = a.resolve_topic_name("topic", &id);
                }
                let _ = a.params_for("node").count();
            }
        }

        #[test]
        fn lines_without_ros_args_are_all_user_args(
            args in proptest::collection::vec("\\PC{0,10}", 0..8)
        ) {
            prop_assume!(args.iter().all(|a| a != ROS_ARGS_FLAG));
            let a = RosArgs::parse(&args).unwrap();
            prop_assert_eq!(a.user_args, args);
        }

        #[test]
        fn integer_params_round_trip(name in "[a-z_][a-z0-9_]{0,8}(\\.[a-z0-9_]{1,5})?", v in any::<i64>()) {
            let a = RosArgs::parse(["--ros-args".to_string(), "-p".to_string(), format!("{name}:={v}")]).unwrap();
            prop_assert_eq!(&a.params[0].name, &name);
            prop_assert_eq!(&a.params[0].value, &json!(v));
        }
    }
}

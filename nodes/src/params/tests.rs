use super::*;
use proptest::prelude::*;
use serde_json::json;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use maddpg_learn::settings::TrainParams;
use maddpg_params::Params;
use maddpg_world::GameName;

/// A file in the temp directory, removed on drop.
struct TempFile(PathBuf);

impl TempFile {
    fn new(text: &str) -> Self {
        static COUNT: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!("maddpg-nodes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("p{}.yaml", COUNT.fetch_add(1, Ordering::Relaxed)));
        std::fs::write(&path, text).unwrap();
        Self(path)
    }

    fn arg(&self) -> String {
        self.0.display().to_string()
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn table() -> ParamTable {
    ParamTable::new()
        .with(
            ParamDecl::new("rate", ParameterValue::Double(20.0))
                .description("Steps per second")
                .double_range(1.0, 100.0, 0.0),
        )
        .unwrap()
        .with(ParamDecl::new("episodes", ParameterValue::Integer(10)).integer_range(1, 1000, 0))
        .unwrap()
        .with(ParamDecl::new("batch", ParameterValue::Integer(64)).integer_range(32, 1024, 32))
        .unwrap()
        .with(
            ParamDecl::new("mode", ParameterValue::String("lockstep".into()))
                .one_of(&["lockstep", "realtime"]),
        )
        .unwrap()
        .with(ParamDecl::new(
            "agents",
            ParameterValue::StringArray(vec!["ranger".into()]),
        ))
        .unwrap()
        .with(
            ParamDecl::new("hidden", ParameterValue::IntegerArray(vec![64, 64]))
                .integer_range(1, 4096, 0),
        )
        .unwrap()
        .with(ParamDecl::new(
            "gains",
            ParameterValue::DoubleArray(vec![1.0]),
        ))
        .unwrap()
        .with(ParamDecl::new("render", ParameterValue::Bool(false)))
        .unwrap()
        .with(ParamDecl::new("seed", ParameterValue::Integer(0)).read_only(true))
        .unwrap()
        .with(ParamDecl::new("noise.std", ParameterValue::Double(0.1)))
        .unwrap()
        .with(ParamDecl::new(
            "noise.decay.rate",
            ParameterValue::Double(0.99),
        ))
        .unwrap()
}

fn load(t: &mut ParamTable, line: &[&str], name: &str, ns: &str) -> Result<(), ParamsError> {
    let args = RosArgs::parse(line).unwrap();
    let id = args.node_identity(name, ns).unwrap();
    t.load(&args, &id)
}

fn files_then(files: &[&TempFile], extra: &[&str]) -> Vec<String> {
    let mut v = vec!["--ros-args".to_string()];
    for f in files {
        v.push("--params-file".into());
        v.push(f.arg());
    }
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn load_files(
    t: &mut ParamTable,
    files: &[&TempFile],
    extra: &[&str],
    name: &str,
    ns: &str,
) -> Result<(), ParamsError> {
    let line = files_then(files, extra);
    let refs: Vec<&str> = line.iter().map(String::as_str).collect();
    load(t, &refs, name, ns)
}

// ---- types and values ----

#[test]
fn parameter_types_carry_the_ros_codes() {
    for code in 0..=9 {
        assert_eq!(ParameterType::from_code(code).unwrap().code(), code);
    }
    assert_eq!(ParameterType::from_code(10), None);
    assert_eq!(ParameterType::DoubleArray.code(), 8);
    assert_eq!(ParameterType::Integer.to_string(), "integer");
}

#[test]
fn values_from_json_infer_the_ros_type() {
    use ParameterValue as V;
    let cases = [
        (json!(true), V::Bool(true)),
        (json!(3), V::Integer(3)),
        (json!(-3), V::Integer(-3)),
        (json!(0.5), V::Double(0.5)),
        (json!("text"), V::String("text".into())),
        (json!([true, false]), V::BoolArray(vec![true, false])),
        (json!([1, 2]), V::IntegerArray(vec![1, 2])),
        (json!([1, 2.5]), V::DoubleArray(vec![1.0, 2.5])),
        (
            json!(["a", "b"]),
            V::StringArray(vec!["a".into(), "b".into()]),
        ),
    ];
    for (j, v) in cases {
        assert_eq!(ParameterValue::from_json(&j).unwrap(), v, "{j}");
        assert_eq!(ParameterValue::try_from(&j).unwrap(), v);
        assert_eq!(
            ParameterValue::from_json(&v.to_json()).unwrap(),
            v,
            "round trip {j}"
        );
    }
    for (j, says) in [
        (json!(null), "null"),
        (json!({"a": 1}), "mapping"),
        (json!([]), "empty list"),
        (json!([1, "a"]), "mixes"),
        (json!([[1]]), "nested"),
        (json!(u64::MAX), "64-bit"),
    ] {
        let e = ParameterValue::from_json(&j).unwrap_err();
        assert!(e.contains(says), "{j}: {e}");
    }
}

#[test]
fn typed_conversion_widens_integers_and_types_empty_lists() {
    use ParameterType as T;
    use ParameterValue as V;
    assert_eq!(
        V::from_json_as(&json!(1), T::Double).unwrap(),
        V::Double(1.0)
    );
    assert_eq!(
        V::from_json_as(&json!([1, 2]), T::DoubleArray).unwrap(),
        V::DoubleArray(vec![1.0, 2.0])
    );
    assert_eq!(
        V::from_json_as(&json!([0, 255]), T::ByteArray).unwrap(),
        V::ByteArray(vec![0, 255])
    );
    assert_eq!(
        V::from_json_as(&json!([]), T::StringArray).unwrap(),
        V::StringArray(vec![])
    );
    assert_eq!(
        V::from_json_as(&json!([]), T::IntegerArray).unwrap(),
        V::IntegerArray(vec![])
    );
    for (j, t, says) in [
        (json!(1.5), T::Integer, "expected integer, got double 1.5"),
        (json!("3"), T::Integer, "expected integer, got string \"3\""),
        (json!(1), T::Bool, "expected boolean, got integer 1"),
        (json!([]), T::String, "expected string, got an empty list"),
        (json!([256]), T::ByteArray, "0 to 255"),
        (json!(null), T::Integer, "expected integer, got null"),
    ] {
        let e = V::from_json_as(&j, t).unwrap_err();
        assert!(e.contains(says), "{j} as {t}: {e}");
    }
}

#[test]
fn integer_ranges_with_steps() {
    let r = IntegerRange {
        from_value: 32,
        to_value: 1000,
        step: 32,
    };
    assert!(r.contains(32) && r.contains(64) && r.contains(992) && r.contains(1000));
    assert!(!r.contains(33) && !r.contains(0) && !r.contains(1001));
    assert_eq!(r.to_string(), "integers from 32 to 1000 in steps of 32");
    let wide = IntegerRange {
        from_value: i64::MIN,
        to_value: i64::MAX,
        step: u64::MAX,
    };
    assert!(wide.contains(i64::MIN) && wide.contains(i64::MAX) && !wide.contains(0));
}

#[test]
fn floating_point_ranges_with_steps_and_tolerance() {
    let r = FloatingPointRange {
        from_value: 0.0,
        to_value: 1.0,
        step: 0.1,
    };
    assert!(r.contains(0.3) && r.contains(0.7000000000000001) && r.contains(1.0));
    assert!(!r.contains(0.35) && !r.contains(-0.1) && !r.contains(1.1) && !r.contains(f64::NAN));
    let c = FloatingPointRange { step: 0.0, ..r };
    assert!(c.contains(0.123) && !c.contains(f64::INFINITY));
    assert_eq!(r.to_string(), "numbers from 0 to 1 in steps of 0.1");
}

// ---- declaring and describing ----

#[test]
fn descriptors_carry_what_rcl_interfaces_carries() {
    let t = table();
    let d = t.describe("rate").unwrap();
    assert_eq!(d.name, "rate");
    assert_eq!(d.parameter_type, ParameterType::Double);
    assert_eq!(d.description, "Steps per second");
    assert_eq!(
        d.floating_point_range,
        Some(FloatingPointRange {
            from_value: 1.0,
            to_value: 100.0,
            step: 0.0
        })
    );
    assert_eq!(d.integer_range, None);
    assert!(!d.read_only && !d.dynamic_typing);
    let b = t.describe("batch").unwrap();
    assert_eq!(b.integer_range.map(|r| r.step), Some(32));
    let m = t.describe("mode").unwrap();
    assert_eq!(m.additional_constraints, "one of: lockstep, realtime");
    assert!(t.describe("seed").unwrap().read_only);
    assert_eq!(
        t.describe("use_sim_time").unwrap().parameter_type,
        ParameterType::Bool
    );
    assert!(t.describe("nope").is_none());
    assert!(ParamTable::empty().names().is_empty());
    assert_eq!(ParamTable::default(), ParamTable::new());
}

#[test]
fn bad_declarations_are_refused() {
    let t = table();
    for (decl, says) in [
        (
            ParamDecl::new("rate", ParameterValue::Double(1.0)),
            "already declared",
        ),
        (ParamDecl::new("", ParameterValue::Double(1.0)), "empty"),
        (ParamDecl::new("a b", ParameterValue::Double(1.0)), "' '"),
        (
            ParamDecl::new("x", ParameterValue::NotSet),
            "must have a type",
        ),
        (
            ParamDecl::new("x", ParameterValue::String("a".into())).integer_range(0, 1, 0),
            "does not fit type string",
        ),
        (
            ParamDecl::new("x", ParameterValue::Integer(5)).integer_range(0, 1, 0),
            "the default 5 is out of range",
        ),
        (
            ParamDecl::new("x", ParameterValue::Integer(0)).integer_range(2, 1, 0),
            "does not fit",
        ),
        (
            ParamDecl::new("x", ParameterValue::Double(0.0)).double_range(0.0, f64::NAN, 0.0),
            "does not fit",
        ),
        (
            ParamDecl::new("x", ParameterValue::String("c".into())).one_of(&["a", "b"]),
            "allowed are one of: a, b",
        ),
    ] {
        let e = t.clone().declare(decl).unwrap_err().to_string();
        assert!(e.starts_with("cannot declare parameter"), "{e}");
        assert!(e.contains(says), "{e}");
    }
}

#[test]
fn json_defaults_declare_typed_parameters() {
    let mut t = ParamTable::empty();
    t.declare_json_defaults(
        &json!({"lr": 0.01f32, "n": 3, "name": "x", "h": [64, 64], "on": true}),
    )
    .unwrap();
    assert_eq!(t.get_double("lr"), Some(0.01), "f32 default tidied");
    assert_eq!(t.get_integer("n"), Some(3));
    assert_eq!(t.get_string("name"), Some("x"));
    assert_eq!(
        t.get("h"),
        Some(&ParameterValue::IntegerArray(vec![64, 64]))
    );
    assert_eq!(t.get_bool("on"), Some(true));
    t.describe_as("lr", "Adam learning rate").unwrap();
    t.constrain(
        "lr",
        Constraint::FloatingPoint(FloatingPointRange {
            from_value: 0.0,
            to_value: 1.0,
            step: 0.0,
        }),
    )
    .unwrap();
    assert_eq!(t.describe("lr").unwrap().description, "Adam learning rate");
    assert!(t.describe("lr").unwrap().floating_point_range.is_some());
    assert!(
        t.constrain(
            "n",
            Constraint::Integer(IntegerRange {
                from_value: 5,
                to_value: 9,
                step: 0
            })
        )
        .is_err()
    );
    assert!(t.describe_as("nope", "x").is_err());
    assert!(
        ParamTable::empty()
            .declare_json_defaults(&json!({"e": []}))
            .is_err()
    );
    assert!(
        ParamTable::empty()
            .declare_json_defaults(&json!([1]))
            .is_err()
    );
}

// ---- the parameter services ----

#[test]
fn set_applies_the_same_checks_and_gives_a_reason() {
    let mut t = table();
    t.set("rate", ParameterValue::Double(50.0)).unwrap();
    assert_eq!(t.get_double("rate"), Some(50.0));
    t.set("hidden", ParameterValue::IntegerArray(vec![128]))
        .unwrap();
    for (name, value, says) in [
        (
            "nope",
            ParameterValue::Bool(true),
            "parameter 'nope' is not declared",
        ),
        (
            "seed",
            ParameterValue::Integer(3),
            "parameter 'seed' is read-only",
        ),
        (
            "rate",
            ParameterValue::Integer(50),
            "is of type double; integer 50 is not allowed",
        ),
        (
            "rate",
            ParameterValue::Double(500.0),
            "500 is out of range: allowed are numbers from 1 to 100",
        ),
        (
            "batch",
            ParameterValue::Integer(33),
            "33 is out of range: allowed are integers from 32 to 1024 in steps of 32",
        ),
        (
            "mode",
            ParameterValue::String("fast".into()),
            "\"fast\" is out of range: allowed are one of: lockstep, realtime",
        ),
        (
            "hidden",
            ParameterValue::IntegerArray(vec![8, 0]),
            "0 is out of range",
        ),
        ("rate", ParameterValue::NotSet, "cannot be unset"),
    ] {
        let before = t.clone();
        let e = t.set(name, value).unwrap_err();
        assert!(e.contains(says), "{name}: {e}");
        assert_eq!(t, before, "a refused set changes nothing");
    }
}

#[test]
fn set_atomically_is_all_or_nothing() {
    let mut t = table();
    let before = t.clone();
    let e = t
        .set_atomically(&[
            ("rate".into(), ParameterValue::Double(30.0)),
            ("episodes".into(), ParameterValue::Integer(0)),
        ])
        .unwrap_err();
    assert!(e.contains("episodes"), "{e}");
    assert_eq!(t, before);
    t.set_atomically(&[
        ("rate".into(), ParameterValue::Double(30.0)),
        ("episodes".into(), ParameterValue::Integer(5)),
    ])
    .unwrap();
    assert_eq!(t.get_integer("episodes"), Some(5));
}

#[test]
fn list_follows_rclcpp() {
    let t = table();
    let all = t.list(&[], 0);
    assert_eq!(all.names.len(), t.names().len());
    assert_eq!(all.prefixes, ["noise.decay", "noise"]);
    let top = t.list(&[], 1);
    assert!(!top.names.iter().any(|n| n.contains('.')));
    let noise = t.list(&["noise".into()], 0);
    assert_eq!(noise.names, ["noise.decay.rate", "noise.std"]);
    // As in rclcpp, the depth counts the separator after the prefix.
    assert!(t.list(&["noise".into()], 1).names.is_empty());
    let shallow = t.list(&["noise".into()], 2);
    assert_eq!(shallow.names, ["noise.std"]);
    assert_eq!(t.list(&["rate".into()], 0).names, ["rate"]);
}

// ---- loading ----

#[test]
fn files_apply_in_order_then_command_line() {
    let a = TempFile::new(
        "sim:\n  ros__parameters:\n    rate: 30.0\n    episodes: 5\n    mode: realtime\n",
    );
    let b = TempFile::new("sim:\n  ros__parameters:\n    rate: 40\n");
    let mut t = table();
    load_files(&mut t, &[&a, &b], &["-p", "episodes:=7"], "sim", "/").unwrap();
    assert_eq!(
        t.get_double("rate"),
        Some(40.0),
        "later file wins; integer taken as double"
    );
    assert_eq!(t.get_integer("episodes"), Some(7), "-p wins over files");
    assert_eq!(
        t.get_string("mode"),
        Some("realtime"),
        "earlier file still applies"
    );
    assert_eq!(t.get_integer("batch"), Some(64), "default stays");

    // -p given before the file still wins: -p is applied after every file.
    let mut t = table();
    load_files(
        &mut t,
        &[],
        &["-p", "rate:=10.0", "--params-file", &a.arg()],
        "sim",
        "/",
    )
    .unwrap();
    assert_eq!(t.get_double("rate"), Some(10.0));
}

#[test]
fn targeted_command_line_params_win_and_others_are_ignored() {
    let mut t = table();
    load(
        &mut t,
        &[
            "--ros-args",
            "-p",
            "sim:rate:=11.0",
            "-p",
            "rate:=12.0",
            "-p",
            "other:rate:=13.0",
            "-p",
            "other:nope:=1",
        ],
        "sim",
        "/",
    )
    .unwrap();
    assert_eq!(t.get_double("rate"), Some(11.0));
}

#[test]
fn wildcard_entry_applies_first_then_the_node_entry() {
    let f = TempFile::new(
        "/**:\n  ros__parameters:\n    use_sim_time: true\n    rate: 5.0\nsim:\n  ros__parameters:\n    rate: 6.0\n",
    );
    let mut t = table();
    load_files(&mut t, &[&f], &[], "sim", "/").unwrap();
    assert_eq!(t.get_bool("use_sim_time"), Some(true));
    assert_eq!(t.get_double("rate"), Some(6.0));
    // Another node gets only the wildcard entry.
    let mut t = table();
    load_files(&mut t, &[&f], &[], "policy", "/").unwrap();
    assert_eq!(t.get_double("rate"), Some(5.0));
}

#[test]
fn node_entries_are_keyed_by_the_final_fully_qualified_name() {
    let f = TempFile::new(
        "/ranger/policy:\n  ros__parameters:\n    rate: 7.0\nuav/policy:\n  ros__parameters:\n    rate: 8.0\n/policy:\n  ros__parameters:\n    rate: 9.0\n",
    );
    let rate = |extra: &[&str], ns: &str| {
        let mut t = table();
        load_files(&mut t, &[&f], extra, "policy", ns).map(|()| t.get_double("rate").unwrap())
    };
    assert_eq!(rate(&[], "/ranger").unwrap(), 7.0);
    assert_eq!(rate(&[], "/uav").unwrap(), 8.0);
    assert_eq!(rate(&[], "/").unwrap(), 9.0);
    assert_eq!(
        rate(&["-r", "__ns:=/uav"], "/ranger").unwrap(),
        8.0,
        "after the __ns remap"
    );
    let renamed = {
        let mut t = table();
        let g = TempFile::new("p2:\n  ros__parameters:\n    rate: 3.0\n");
        load_files(&mut t, &[&g], &["-r", "policy:__node:=p2"], "policy", "/").unwrap();
        t.get_double("rate")
    };
    assert_eq!(renamed, Some(3.0), "after the targeted __node remap");
    // As in ROS 2, a key without a namespace is in the root namespace.
    let e = rate(&[], "/poacher").unwrap_err().to_string();
    assert!(e.contains("no parameters for node 'poacher/policy'"), "{e}");
}

#[test]
fn nested_tables_are_dotted_names() {
    let f = TempFile::new(
        "sim:\n  ros__parameters:\n    noise:\n      std: 0.3\n      decay:\n        rate: 0.5\n",
    );
    let mut t = table();
    load_files(&mut t, &[&f], &["-p", "noise.std:=0.4"], "sim", "/").unwrap();
    assert_eq!(t.get_double("noise.std"), Some(0.4));
    assert_eq!(t.get_double("noise.decay.rate"), Some(0.5));
}

#[test]
fn bad_files_name_the_file_and_what_is_expected() {
    let not_yaml = TempFile::new("sim: [unclosed\n");
    let not_table = TempFile::new("- 1\n- 2\n");
    let wrong_node = TempFile::new("trainer:\n  ros__parameters:\n    rate: 1.0\n");
    let no_ros_parameters = TempFile::new("sim:\n  rate: 1.0\n");
    let missing = "/nonexistent/maddpg/params.yaml".to_string();
    let cases: [(String, &str); 5] = [
        (missing.clone(), "cannot read"),
        (not_yaml.arg(), "not valid YAML"),
        (
            not_table.arg(),
            "expected a table of nodes like `sim: {ros__parameters: {...}}`",
        ),
        (
            wrong_node.arg(),
            "no parameters for node 'sim' (entries present: [\"trainer\"])",
        ),
        (
            no_ros_parameters.arg(),
            "entry 'sim' has no 'ros__parameters' table",
        ),
    ];
    for (path, says) in cases {
        let mut t = table();
        let before = t.clone();
        let e = load(&mut t, &["--ros-args", "--params-file", &path], "sim", "/").unwrap_err();
        assert!(
            matches!(&e, ParamsError::File { path: p, .. } if *p == path),
            "{e:?}"
        );
        let text = e.to_string();
        assert!(text.starts_with(&format!("{path}: ")), "{text}");
        assert!(text.contains(says), "{text}");
        assert_eq!(t, before, "a failed load changes nothing");
    }
}

#[test]
fn unknown_parameters_name_the_source_and_list_known_names() {
    let f = TempFile::new("sim:\n  ros__parameters:\n    rat: 1.0\n");
    let mut t = table();
    let e = load_files(&mut t, &[&f], &[], "sim", "/").unwrap_err();
    let ParamsError::Unknown {
        origin,
        name,
        known,
    } = &e
    else {
        panic!("{e:?}")
    };
    assert_eq!(origin, &f.arg());
    assert_eq!(name, "rat");
    assert!(known.contains(&"rate".to_string()) && known.contains(&"use_sim_time".to_string()));
    let text = e.to_string();
    assert!(text.starts_with(&format!(
        "{}: unknown parameter 'rat'; known parameters: ",
        f.arg()
    )));
    assert!(text.contains("batch, episodes"), "{text}");

    let e = load(&mut t, &["--ros-args", "-p", "ratee:=3.0"], "sim", "/").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("command line: unknown parameter 'ratee'; known parameters:"),
        "{e}"
    );
}

#[test]
fn wrong_types_say_the_expected_type() {
    let f = TempFile::new("sim:\n  ros__parameters:\n    episodes: 2.5\n");
    let mut t = table();
    let e = load_files(&mut t, &[&f], &[], "sim", "/").unwrap_err();
    assert!(
        matches!(
            &e,
            ParamsError::WrongType {
                expected: ParameterType::Integer,
                ..
            }
        ),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(text.starts_with(&f.arg()), "{text}");
    assert!(
        text.contains("parameter 'episodes' has the wrong type: expected integer, got double 2.5"),
        "{text}"
    );

    for (assign, says) in [
        ("render:=1", "expected boolean, got integer 1"),
        (
            "agents:=ranger",
            "expected string array, got string \"ranger\"",
        ),
        (
            "hidden:=[1, 2.5]",
            "expected integer array, got double array [1,2.5]",
        ),
        ("mode:=[a]", "expected string, got string array"),
        ("gains:=[true]", "expected double array, got boolean array"),
    ] {
        let e = load(&mut t, &["--ros-args", "-p", assign], "sim", "/")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("command line: parameter '"), "{e}");
        assert!(e.contains(says), "{assign}: {e}");
    }
}

#[test]
fn an_unknown_game_gets_the_words_of_the_command_line() {
    // The message `maddpg train --scenario tag` prints, from the world crate.
    let world = maddpg_world::UnknownGame {
        given: "tag".into(),
    }
    .to_string();
    let f = TempFile::new("simulator:\n  ros__parameters:\n    scenario: tag\n");
    for (name, mut t) in [
        ("simulator", crate::simulator::params()),
        (
            "trainer",
            crate::trainer::params(GameName::RangerPoacherUav),
        ),
        ("policy", crate::policy::params()),
    ] {
        let e = load(&mut t, &["--ros-args", "-p", "scenario:=tag"], name, "/")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("command line: parameter 'scenario'"), "{e}");
        assert!(e.ends_with(&world), "{name}: {e}");
        let e = load_files(&mut t, &[&f], &["-r", "__node:=simulator"], name, "/")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&f.arg()) && e.ends_with(&world),
            "{name}: {e}"
        );
    }
}

#[test]
fn out_of_range_says_the_range() {
    let f = TempFile::new("sim:\n  ros__parameters:\n    hidden: [64, 0]\n");
    let mut t = table();
    let e = load_files(&mut t, &[&f], &[], "sim", "/").unwrap_err();
    assert!(matches!(e, ParamsError::OutOfRange { .. }), "{e:?}");
    assert_eq!(
        e.to_string(),
        format!(
            "{}: parameter 'hidden' = 0 is out of range: allowed are integers from 1 to 4096",
            f.arg()
        )
    );
    for (assign, says) in [
        (
            "rate:=0.5",
            "0.5 is out of range: allowed are numbers from 1 to 100",
        ),
        (
            "batch:=100",
            "allowed are integers from 32 to 1024 in steps of 32",
        ),
        (
            "mode:=fast",
            "\"fast\" is out of range: allowed are one of: lockstep, realtime",
        ),
    ] {
        let e = load(&mut t, &["--ros-args", "-p", assign], "sim", "/")
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{assign}: {e}");
    }
}

#[test]
fn read_only_parameters_take_overrides_at_startup() {
    let mut t = table();
    load(&mut t, &["--ros-args", "-p", "seed:=42"], "sim", "/").unwrap();
    assert_eq!(t.get_integer("seed"), Some(42));
    assert!(t.set("seed", ParameterValue::Integer(1)).is_err());
}

// ---- the trainer's parameters from TrainParams ----

fn trainer_table() -> ParamTable {
    let mut t = ParamTable::new();
    t.declare_specs(&TrainParams::specs(GameName::RangerPoacherUav))
        .unwrap();
    t
}

fn shipped(name: &str) -> String {
    format!("{}/../params/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn shipped_trainer_yaml_loads_for_the_trainer_node() {
    let mut t = trainer_table();
    let declared = TrainParams::names();
    for n in &declared {
        assert!(t.has(n), "{n} declared");
    }
    let file = shipped("trainer.yaml");
    load(
        &mut t,
        &["--ros-args", "--params-file", &file],
        "trainer",
        "/",
    )
    .unwrap();
    let back: TrainParams = t.read().unwrap();
    assert_eq!(back, TrainParams::for_game(GameName::RangerPoacherUav));
    assert_eq!(t.get_double("lr"), Some(0.01));
    assert_eq!(t.get_string("scenario"), Some("ranger_poacher_uav"));
    assert_eq!(
        t.describe("hidden").unwrap().parameter_type,
        ParameterType::IntegerArray
    );
    assert_eq!(
        t.describe("batch_size").unwrap().parameter_type,
        ParameterType::Integer
    );

    // Overrides on top, as `ros2 run ... --ros-args --params-file trainer.yaml -p ...`.
    load(
        &mut t,
        &[
            "--ros-args",
            "--params-file",
            &file,
            "-p",
            "lr:=1",
            "-p",
            "hidden:=[32, 32]",
            "-p",
            "trainer:seed:=9",
        ],
        "trainer",
        "/",
    )
    .unwrap();
    let back: TrainParams = t.read().unwrap();
    assert_eq!(
        (back.lr, back.hidden.clone(), back.seed),
        (1.0, vec![32, 32], 9)
    );

    let e = load(
        &mut t,
        &[
            "--ros-args",
            "--params-file",
            &file,
            "-p",
            "batch_size:=big",
        ],
        "trainer",
        "/",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("parameter 'batch_size' has the wrong type: expected integer"),
        "{e}"
    );
}

#[test]
fn every_shipped_trainer_file_loads() {
    for name in ["trainer.yaml", "trainer_simple.yaml", "trainer_shaped.yaml"] {
        let mut t = trainer_table();
        load(
            &mut t,
            &["--ros-args", "--params-file", &shipped(name)],
            "trainer",
            "/",
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        let _: TrainParams = t.read().unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

fn json_strategy() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
        any::<f64>().prop_map(Value::from),
        "\\PC{0,8}".prop_map(Value::from),
    ];
    leaf.prop_recursive(3, 16, 4, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..4).prop_map(Value::from),
            proptest::collection::btree_map("[a-z]{1,3}", inner, 0..3)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

proptest! {
    #[test]
    fn any_value_for_any_parameter_is_accepted_or_refused_without_panicking(
        name in prop_oneof![Just("rate".to_string()), Just("hidden".to_string()), Just("mode".to_string()),
                            Just("agents".to_string()), Just("gains".to_string()), Just("render".to_string()),
                            "\\PC{0,6}"],
        value in json_strategy(),
    ) {
        let mut t = table();
        let before = t.clone();
        match t.apply_json(&name, &value, "test") {
            Ok(()) => {
                let v = t.get(&name).unwrap().clone();
                prop_assert_eq!(v.parameter_type(), before.get(&name).unwrap().parameter_type());
                prop_assert!(before.check(&name, &v).is_ok() || before.declaration(&name).unwrap().read_only);
            }
            Err(e) => {
                prop_assert!(e.to_string().starts_with("test: "));
                prop_assert_eq!(t, before);
            }
        }
        if let Ok(v) = ParameterValue::from_json(&value) {
            let _ = table().set(&name, v);
        }
    }
}

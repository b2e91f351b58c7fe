//! The "cannot drift" check: every Rust message struct has the fields (names, types, order)
//! and constants of its `.msg` definition. This package's `msg/*.msg` are always checked;
//! the standard types are checked against the `.msg` files of a ROS 2 Jazzy installation
//! when one is found (`$JAZZY_VENV/share`, else each `$AMENT_PREFIX_PATH` entry's `share`).

use std::path::{Path, PathBuf};

use maddpg_msgs::{MessageInfo, PACKAGE, ServiceInfo, all_messages, all_services, idl};

fn check(info: &MessageInfo, path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let def =
        idl::parse_msg(info.package, &text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    idl::compare_schema(info.type_name, info.fields, info.constants, &def)
}

fn own_msg_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("msg")
}

#[test]
fn own_messages_match_their_msg_files() {
    let mut files: Vec<String> = std::fs::read_dir(own_msg_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".msg"))
        .collect();
    files.sort();
    let own: Vec<MessageInfo> = all_messages()
        .into_iter()
        .filter(|m| m.package == PACKAGE)
        .collect();
    let mut names: Vec<String> = own.iter().map(|m| format!("{}.msg", m.name)).collect();
    names.sort();
    assert_eq!(
        files, names,
        "msg/*.msg and the crate's maddpg_msgs types differ"
    );
    let mut problems = Vec::new();
    for m in &own {
        problems.extend(check(m, &own_msg_dir().join(format!("{}.msg", m.name))));
    }
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn cmake_generates_every_msg_file() {
    let cmake =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("CMakeLists.txt"))
            .unwrap();
    for m in all_messages().iter().filter(|m| m.package == PACKAGE) {
        let entry = format!("\"msg/{}.msg\"", m.name);
        assert!(
            cmake.contains(&entry),
            "CMakeLists.txt does not list {entry}"
        );
    }
}

#[test]
fn package_xml_depends_on_every_package_used() {
    let xml =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("package.xml")).unwrap();
    let cmake =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("CMakeLists.txt"))
            .unwrap();
    for m in all_messages().iter().filter(|m| m.package == PACKAGE) {
        for (_, ty) in m.fields {
            if let Some((pkg, _)) = ty.split_once('/')
                && pkg != PACKAGE
            {
                assert!(
                    xml.contains(&format!("<depend>{pkg}</depend>")),
                    "package.xml lacks <depend>{pkg}</depend> ({} uses {ty})",
                    m.type_name
                );
                assert!(
                    cmake.contains(&format!("find_package({pkg} REQUIRED)")),
                    "CMakeLists.txt lacks find_package({pkg} REQUIRED)"
                );
            }
        }
    }
}

/// The `share` folders of a ROS 2 installation, if one is configured.
fn ros_share_dirs() -> Option<Vec<PathBuf>> {
    if let Some(venv) = std::env::var_os("JAZZY_VENV") {
        let share = PathBuf::from(venv).join("share");
        assert!(
            share.is_dir(),
            "JAZZY_VENV is set but {} is not a folder",
            share.display()
        );
        return Some(vec![share]);
    }
    let prefixes = std::env::var_os("AMENT_PREFIX_PATH")?;
    let dirs: Vec<PathBuf> = std::env::split_paths(&prefixes)
        .map(|p| p.join("share"))
        .filter(|p| p.is_dir())
        .collect();
    (!dirs.is_empty()).then_some(dirs)
}

#[test]
fn standard_messages_match_jazzy() {
    let Some(shares) = ros_share_dirs() else {
        println!(
            "NOTICE: no ROS 2 installation (JAZZY_VENV or AMENT_PREFIX_PATH): standard message schemas not checked"
        );
        return;
    };
    let mut problems = Vec::new();
    let mut checked = 0;
    for m in all_messages().iter().filter(|m| m.package != PACKAGE) {
        let rel = Path::new(m.package)
            .join("msg")
            .join(format!("{}.msg", m.name));
        let Some(path) = shares.iter().map(|s| s.join(&rel)).find(|p| p.is_file()) else {
            problems.push(format!(
                "{}: no {} under {shares:?}",
                m.type_name,
                rel.display()
            ));
            continue;
        };
        problems.extend(check(m, &path));
        checked += 1;
    }
    assert!(problems.is_empty(), "{problems:#?}");
    println!("checked {checked} standard message types against {shares:?}");
}

#[test]
fn a_drifted_definition_is_reported() {
    // The real AgentObservation schema against its .msg with two fields swapped and one retyped.
    let info = all_messages()
        .into_iter()
        .find(|m| m.name == "AgentObservation")
        .unwrap();
    let text = std::fs::read_to_string(own_msg_dir().join("AgentObservation.msg")).unwrap();
    let drifted = text
        .replace("uint64 episode", "uint64 TMP")
        .replace("uint32 step", "uint64 episode")
        .replace("uint64 TMP", "uint32 step")
        .replace("uint32[] capture_steps", "uint16[] capture_steps");
    let def = idl::parse_msg(PACKAGE, &drifted).unwrap();
    let problems = idl::compare_schema(info.type_name, info.fields, info.constants, &def);
    assert_eq!(problems.len(), 3, "{problems:#?}");
    assert!(
        problems
            .iter()
            .any(|p| p.contains("uint16[] capture_steps"))
    );
}

/// The problems of `service` against its `.srv` text: the request above `---`, the
/// response below; an empty half is rosidl's one-byte placeholder structure.
fn check_service(service: &ServiceInfo, path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let lines: Vec<&str> = text.lines().collect();
    let split = lines
        .iter()
        .position(|l| l.trim() == "---")
        .unwrap_or_else(|| panic!("{}: no `---` line", path.display()));
    let (request, response) = (lines[..split].join("\n"), lines[split + 1..].join("\n"));
    let mut problems = Vec::new();
    for (info, half) in [(&service.request, request), (&service.response, response)] {
        let mut def = idl::parse_msg(service.package, &half)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if def.fields.is_empty() {
            def.fields.push(idl::MsgField {
                name: "structure_needs_at_least_one_member".into(),
                ros_type: "uint8".into(),
                default: None,
            });
        }
        problems.extend(idl::compare_schema(
            info.type_name,
            info.fields,
            info.constants,
            &def,
        ));
    }
    problems
}

#[test]
fn own_services_match_their_srv_files_and_cmake_generates_them() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cmake = std::fs::read_to_string(dir.join("CMakeLists.txt")).unwrap();
    let own: Vec<ServiceInfo> = all_services()
        .into_iter()
        .filter(|s| s.package == PACKAGE)
        .collect();
    assert!(!own.is_empty());
    let mut problems = Vec::new();
    for s in &own {
        assert_eq!(
            s.request.type_name,
            format!("{PACKAGE}/srv/{}_Request", s.name)
        );
        assert_eq!(
            s.response.type_name,
            format!("{PACKAGE}/srv/{}_Response", s.name)
        );
        let entry = format!("\"srv/{}.srv\"", s.name);
        assert!(
            cmake.contains(&entry),
            "CMakeLists.txt does not list {entry}"
        );
        problems.extend(check_service(s, &dir.join(format!("srv/{}.srv", s.name))));
    }
    assert!(problems.is_empty(), "{problems:#?}");
}

#[test]
fn standard_services_match_jazzy() {
    let Some(shares) = ros_share_dirs() else {
        println!(
            "NOTICE: no ROS 2 installation (JAZZY_VENV or AMENT_PREFIX_PATH): standard service schemas not checked"
        );
        return;
    };
    let mut problems = Vec::new();
    for s in all_services().iter().filter(|s| s.package != PACKAGE) {
        let rel = Path::new(s.package)
            .join("srv")
            .join(format!("{}.srv", s.name));
        match shares.iter().map(|d| d.join(&rel)).find(|p| p.is_file()) {
            Some(path) => problems.extend(check_service(s, &path)),
            None => problems.push(format!("{}: no {} under {shares:?}", s.name, rel.display())),
        }
    }
    assert!(problems.is_empty(), "{problems:#?}");
}

//! Message definitions as rosbag2, Foxglove and `mcap-ros2-support` read them from an MCAP
//! schema (encoding `ros2msg`): the type's own fields and constants, then every message
//! type it uses, depth first, each once, under a `MSG: package/Name` line.

use crate::{MessageInfo, all_messages, idl};

/// The line rosbag2 puts between the definitions of a schema.
const SEPARATOR: &str =
    "================================================================================";

/// The `ros2msg` schema of the type `package/Name` (or `package/msg/Name`), or `None`
/// when it or a type it uses is not one of this crate's.
pub fn ros2msg_schema(type_name: &str) -> Option<String> {
    let known = all_messages();
    let root = find(&known, type_name)?;
    let mut order: Vec<&MessageInfo> = vec![root];
    let mut i = 0;
    while i < order.len() {
        for (_, ty) in order[i].fields {
            if let Some(dep) = message_type(ty) {
                let info = find(&known, dep)?;
                if !order.iter().any(|o| o.type_name == info.type_name) {
                    order.push(info);
                }
            }
        }
        i += 1;
    }
    let mut text = definition(root);
    for dep in &order[1..] {
        text.push_str(&format!("{SEPARATOR}\nMSG: {}/{}\n", dep.package, dep.name));
        text.push_str(&definition(dep));
    }
    Some(text)
}

/// The message type a field's type names, without its array suffix; `None` for primitives.
fn message_type(ty: &str) -> Option<&str> {
    let base = ty.split('[').next().unwrap_or(ty);
    base.contains('/').then_some(base)
}

fn find<'a>(known: &'a [MessageInfo], type_name: &str) -> Option<&'a MessageInfo> {
    let normal = idl::normalize_type("", type_name);
    known
        .iter()
        .find(|m| format!("{}/{}", m.package, m.name) == normal)
}

fn definition(m: &MessageInfo) -> String {
    let mut text = String::new();
    for (name, ty, value) in m.constants {
        text.push_str(&format!("{ty} {}={value}\n", idl::unraw(name)));
    }
    for (name, ty) in m.fields {
        text.push_str(&format!("{ty} {}\n", idl::unraw(name)));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_has_a_complete_schema() {
        for m in all_messages() {
            let schema = ros2msg_schema(m.type_name)
                .unwrap_or_else(|| panic!("{}: a type it uses is unknown", m.type_name));
            let deps = schema.matches("\nMSG: ").count();
            let nested = m
                .fields
                .iter()
                .filter(|(_, ty)| message_type(ty).is_some())
                .count();
            assert!(
                deps >= usize::from(nested > 0),
                "{}:\n{schema}",
                m.type_name
            );
        }
    }

    #[test]
    fn twist_stamped_lists_its_header_time_and_vectors_once_each() {
        let s = ros2msg_schema("geometry_msgs/msg/TwistStamped").unwrap();
        assert!(
            s.starts_with("std_msgs/Header header\ngeometry_msgs/Twist twist\n"),
            "{s}"
        );
        for dep in [
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "geometry_msgs/Twist",
            "geometry_msgs/Vector3",
        ] {
            assert_eq!(
                s.matches(&format!("MSG: {dep}\n")).count(),
                1,
                "{dep} in:\n{s}"
            );
        }
        assert_eq!(ros2msg_schema("geometry_msgs/msg/Nope"), None);
    }

    #[test]
    fn constants_come_first_with_their_values() {
        let s = ros2msg_schema("maddpg_msgs/Episode").unwrap();
        assert!(s.starts_with("uint8 TIMEOUT=0\n"), "{s}");
    }
}

//! The `maddpg_msgs` ROS 2 interfaces (the `.msg` files beside this crate) and the standard
//! ROS 2 messages the nodes use, as plain serde structs.
//!
//! Every struct lists its fields in the order and with the types of its ROS definition
//! (`float64` -> `f64`, `uint32[]` -> `Vec<u32>`, `float64[36]` -> `[f64; 36]`, nested
//! messages -> structs), so serde's CDR encoding (what ros2-client and RustDDS use) is the
//! ROS wire format. Each implements [`RosMessage`], which carries its ROS type name and a
//! field schema; the crate's tests compare that schema with the `.msg` files (its own
//! always, Jazzy's when a ROS 2 installation is at hand), so the two cannot drift apart.
//!
//! [`msg`] holds this package's messages (re-exported at the crate root), [`convert`] turns
//! them into the world crate's types and back, [`idl`] parses `.msg` files.

#![warn(missing_docs)]

#[macro_use]
mod macros;

pub mod convert;
pub mod fixed;
pub mod idl;
pub mod msg;
pub mod ros2msg;
mod standard;
pub mod state;

pub use convert::{ObservationError, StepMeta, TransitionError, WeightsError};
pub use msg::*;
pub use ros2msg::ros2msg_schema;
pub use standard::{
    builtin_interfaces, diagnostic_msgs, geometry_msgs, nav_msgs, rosgraph_msgs, sensor_msgs,
    std_msgs, std_srvs, tf2_msgs, visualization_msgs,
};
pub use state::NodeState;

/// One field of a message schema: its name and its ROS type (`float64`, `geometry_msgs/Point[]`).
pub type FieldSchema = (&'static str, &'static str);

/// One constant of a message schema: its name, its ROS type and its value as written.
pub type ConstantSchema = (&'static str, &'static str, &'static str);

/// A ROS 2 message type: its name and schema.
///
/// The schema is written once, in the crate's `ros_message!` definition of the struct, next to
/// the Rust fields; tests check it against the Rust field types ([`RosMessage::field_rust_types`])
/// and against the `.msg` definition.
pub trait RosMessage:
    serde::Serialize
    + serde::de::DeserializeOwned
    + Clone
    + std::fmt::Debug
    + PartialEq
    + Default
    + Send
    + Sync
    + 'static
{
    /// The ROS package, e.g. `geometry_msgs`.
    const PACKAGE: &'static str;
    /// The message's name in its package, e.g. `TwistStamped`.
    const NAME: &'static str;
    /// The full ROS 2 type name, e.g. `geometry_msgs/msg/TwistStamped`.
    const TYPE_NAME: &'static str;
    /// The fields in declaration order, with their ROS types in [`idl::normalize_type`] form.
    const FIELDS: &'static [FieldSchema];
    /// The constants in declaration order.
    const CONSTANTS: &'static [ConstantSchema];
    /// The ROS type of each field as derived from its Rust type (see [`RosType`]).
    fn field_rust_types() -> Vec<(&'static str, String)>;
}

/// A Rust type with a ROS counterpart, named as [`idl::normalize_type`] writes it.
pub trait RosType {
    /// The ROS type, e.g. `float32`, `uint32[]`, `float64[36]`, `geometry_msgs/Point`.
    fn ros_type() -> String;
}

macro_rules! primitive_ros_type {
    ($($t:ty => $name:literal),* $(,)?) => {
        $(impl RosType for $t {
            fn ros_type() -> String {
                $name.to_string()
            }
        })*
    };
}

primitive_ros_type!(
    bool => "bool",
    i8 => "int8",
    u8 => "uint8",
    i16 => "int16",
    u16 => "uint16",
    i32 => "int32",
    u32 => "uint32",
    i64 => "int64",
    u64 => "uint64",
    f32 => "float32",
    f64 => "float64",
    String => "string",
);

impl<T: RosType> RosType for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

impl<T: RosType, const N: usize> RosType for [T; N] {
    fn ros_type() -> String {
        format!("{}[{N}]", T::ros_type())
    }
}

/// What the schema checks need to know of one message type, without its Rust type.
#[derive(Clone, Copy, Debug)]
pub struct MessageInfo {
    /// See [`RosMessage::PACKAGE`].
    pub package: &'static str,
    /// See [`RosMessage::NAME`].
    pub name: &'static str,
    /// See [`RosMessage::TYPE_NAME`].
    pub type_name: &'static str,
    /// See [`RosMessage::FIELDS`].
    pub fields: &'static [FieldSchema],
    /// See [`RosMessage::CONSTANTS`].
    pub constants: &'static [ConstantSchema],
    /// See [`RosMessage::field_rust_types`].
    pub field_rust_types: fn() -> Vec<(&'static str, String)>,
}

impl MessageInfo {
    /// The information of `T`.
    pub fn of<T: RosMessage>() -> Self {
        Self {
            package: T::PACKAGE,
            name: T::NAME,
            type_name: T::TYPE_NAME,
            fields: T::FIELDS,
            constants: T::CONSTANTS,
            field_rust_types: T::field_rust_types,
        }
    }
}

/// Every message type of this crate: this package's and the standard ones.
pub fn all_messages() -> Vec<MessageInfo> {
    use builtin_interfaces::*;
    use geometry_msgs::*;
    use visualization_msgs::*;
    vec![
        MessageInfo::of::<OtherAgent>(),
        MessageInfo::of::<AgentObservation>(),
        MessageInfo::of::<AgentObservationBatch>(),
        MessageInfo::of::<CommandBatch>(),
        MessageInfo::of::<Transition>(),
        MessageInfo::of::<TransitionBatch>(),
        MessageInfo::of::<Episode>(),
        MessageInfo::of::<PolicyWeights>(),
        MessageInfo::of::<TrainingStatus>(),
        MessageInfo::of::<SimulatorStatus>(),
        MessageInfo::of::<Time>(),
        MessageInfo::of::<Duration>(),
        MessageInfo::of::<std_msgs::Header>(),
        MessageInfo::of::<std_msgs::ColorRGBA>(),
        MessageInfo::of::<Point>(),
        MessageInfo::of::<Vector3>(),
        MessageInfo::of::<Quaternion>(),
        MessageInfo::of::<Pose>(),
        MessageInfo::of::<PoseArray>(),
        MessageInfo::of::<Twist>(),
        MessageInfo::of::<TwistStamped>(),
        MessageInfo::of::<PoseWithCovariance>(),
        MessageInfo::of::<TwistWithCovariance>(),
        MessageInfo::of::<nav_msgs::Odometry>(),
        MessageInfo::of::<rosgraph_msgs::Clock>(),
        MessageInfo::of::<sensor_msgs::CompressedImage>(),
        MessageInfo::of::<UVCoordinate>(),
        MessageInfo::of::<MeshFile>(),
        MessageInfo::of::<Marker>(),
        MessageInfo::of::<MarkerArray>(),
        MessageInfo::of::<Transform>(),
        MessageInfo::of::<TransformStamped>(),
        MessageInfo::of::<tf2_msgs::TFMessage>(),
        MessageInfo::of::<diagnostic_msgs::KeyValue>(),
        MessageInfo::of::<diagnostic_msgs::DiagnosticStatus>(),
        MessageInfo::of::<diagnostic_msgs::DiagnosticArray>(),
    ]
}

/// A ROS 2 service type: its name and the schemas of its request and response.
#[derive(Clone, Copy, Debug)]
pub struct ServiceInfo {
    /// The ROS package, e.g. `std_srvs`.
    pub package: &'static str,
    /// The service's name in its package, e.g. `Trigger`.
    pub name: &'static str,
    /// The request (`package/srv/Name_Request`).
    pub request: MessageInfo,
    /// The response (`package/srv/Name_Response`).
    pub response: MessageInfo,
}

impl ServiceInfo {
    /// The information of the service whose request is `Req` and response `Resp`.
    pub fn of<Req: RosMessage, Resp: RosMessage>(name: &'static str) -> Self {
        Self {
            package: Req::PACKAGE,
            name,
            request: MessageInfo::of::<Req>(),
            response: MessageInfo::of::<Resp>(),
        }
    }
}

/// Every service type of this crate: this package's and the standard ones.
pub fn all_services() -> Vec<ServiceInfo> {
    use std_srvs::*;
    vec![
        ServiceInfo::of::<StepRequest, StepResponse>("Step"),
        ServiceInfo::of::<TriggerRequest, TriggerResponse>("Trigger"),
        ServiceInfo::of::<SetBoolRequest, SetBoolResponse>("SetBool"),
    ]
}

/// The ROS package of this crate's own messages.
pub const PACKAGE: &str = "maddpg_msgs";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_are_package_msg_name() {
        for m in all_messages() {
            assert_eq!(m.type_name, format!("{}/msg/{}", m.package, m.name));
        }
        assert_eq!(
            <geometry_msgs::TwistStamped as RosMessage>::TYPE_NAME,
            "geometry_msgs/msg/TwistStamped"
        );
    }

    #[test]
    fn every_schema_agrees_with_its_rust_field_types() {
        for m in all_messages() {
            let problems = idl::compare_rust_types(m.type_name, m.fields, &(m.field_rust_types)());
            assert!(problems.is_empty(), "{problems:#?}");
        }
    }

    #[test]
    fn a_schema_that_disagrees_with_the_rust_types_is_reported() {
        let rust = vec![("x", "float64".to_string()), ("y", "float32[]".to_string())];
        let schema: &[FieldSchema] = &[("x", "float64"), ("y", "float64[]")];
        let problems = idl::compare_rust_types("t/msg/T", schema, &rust);
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert!(problems[0].contains("float32[]"), "{problems:?}");
    }

    #[test]
    fn every_type_is_listed_once() {
        let mut names: Vec<_> = all_messages().iter().map(|m| m.type_name).collect();
        names.sort_unstable();
        let n = names.len();
        names.dedup();
        assert_eq!(names.len(), n);
    }
}

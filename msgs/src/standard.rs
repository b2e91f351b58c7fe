//! The standard ROS 2 messages the nodes use, as ROS 2 Jazzy defines them.

/// `builtin_interfaces`: time stamps and durations.
pub mod builtin_interfaces {
    ros_message! {
        /// A point in ROS time: `sec + nanosec * 1e-9` seconds.
        #[derive(Copy, Default, Eq, PartialOrd, Ord, Hash)]
        pub struct Time: "builtin_interfaces" / "Time" {
            /// Whole seconds.
            pub sec: i32 => "int32",
            /// Nanoseconds to add, in [0, 1e9).
            pub nanosec: u32 => "uint32",
        }
    }

    ros_message! {
        /// A span of ROS time: `sec + nanosec * 1e-9` seconds (0 means forever in a marker's lifetime).
        #[derive(Copy, Default, Eq, PartialOrd, Ord, Hash)]
        pub struct Duration: "builtin_interfaces" / "Duration" {
            /// Whole seconds.
            pub sec: i32 => "int32",
            /// Nanoseconds to add, in [0, 1e9).
            pub nanosec: u32 => "uint32",
        }
    }

    fn split_nanos(nanos: i64) -> (i32, u32) {
        let sec = nanos.div_euclid(1_000_000_000);
        let nanosec = nanos.rem_euclid(1_000_000_000) as u32;
        (sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32, nanosec)
    }

    impl Time {
        /// The time `nanos` nanoseconds after the epoch (negative is before; saturates at the `i32` seconds range).
        pub fn from_nanos(nanos: i64) -> Self {
            let (sec, nanosec) = split_nanos(nanos);
            Self { sec, nanosec }
        }

        /// Nanoseconds since the epoch.
        pub fn as_nanos(&self) -> i64 {
            self.sec as i64 * 1_000_000_000 + self.nanosec as i64
        }

        /// Seconds since the epoch.
        pub fn as_secs_f64(&self) -> f64 {
            self.sec as f64 + self.nanosec as f64 * 1e-9
        }
    }

    impl Duration {
        /// A duration of `nanos` nanoseconds (saturates at the `i32` seconds range).
        pub fn from_nanos(nanos: i64) -> Self {
            let (sec, nanosec) = split_nanos(nanos);
            Self { sec, nanosec }
        }

        /// The duration in nanoseconds.
        pub fn as_nanos(&self) -> i64 {
            self.sec as i64 * 1_000_000_000 + self.nanosec as i64
        }
    }
}

/// `std_msgs`: headers and colours.
pub mod std_msgs {
    use super::builtin_interfaces::Time;

    ros_message! {
        /// When and in which frame the data of a stamped message holds.
        #[derive(Default)]
        pub struct Header: "std_msgs" / "Header" {
            /// The time stamp.
            pub stamp: Time => "builtin_interfaces/Time",
            /// The coordinate frame (this project's world frame is `world`).
            pub frame_id: String => "string",
        }
    }

    ros_message! {
        /// A colour with alpha, each channel in [0, 1].
        #[derive(Copy, Default)]
        pub struct ColorRGBA: "std_msgs" / "ColorRGBA" {
            /// Red.
            pub r: f32 => "float32",
            /// Green.
            pub g: f32 => "float32",
            /// Blue.
            pub b: f32 => "float32",
            /// Alpha (1 is opaque).
            pub a: f32 => "float32",
        }
    }
}

/// `geometry_msgs`: points, vectors, poses and twists.
pub mod geometry_msgs {
    use super::std_msgs::Header;

    ros_message! {
        /// A position in space.
        #[derive(Copy, Default)]
        pub struct Point: "geometry_msgs" / "Point" {
            /// x.
            pub x: f64 => "float64",
            /// y.
            pub y: f64 => "float64",
            /// z.
            pub z: f64 => "float64",
        }
    }

    ros_message! {
        /// A vector in space (rotated but not translated by a transform).
        #[derive(Copy, Default)]
        pub struct Vector3: "geometry_msgs" / "Vector3" {
            /// x.
            pub x: f64 => "float64",
            /// y.
            pub y: f64 => "float64",
            /// z.
            pub z: f64 => "float64",
        }
    }

    ros_message! {
        /// An orientation as a unit quaternion; the default is the identity, as in ROS (`w` defaults to 1).
        #[derive(Copy)]
        pub struct Quaternion: "geometry_msgs" / "Quaternion" {
            /// x.
            pub x: f64 => "float64",
            /// y.
            pub y: f64 => "float64",
            /// z.
            pub z: f64 => "float64",
            /// w.
            pub w: f64 => "float64",
        }
    }

    impl Default for Quaternion {
        fn default() -> Self {
            Self {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }
        }
    }

    impl Point {
        /// The point `(x, y, 0)` of the plane.
        pub fn planar(x: f64, y: f64) -> Self {
            Self { x, y, z: 0.0 }
        }
    }

    impl Vector3 {
        /// The vector `(x, y, 0)` of the plane.
        pub fn planar(x: f64, y: f64) -> Self {
            Self { x, y, z: 0.0 }
        }
    }

    ros_message! {
        /// A position and an orientation.
        #[derive(Copy, Default)]
        pub struct Pose: "geometry_msgs" / "Pose" {
            /// Where.
            pub position: Point => "geometry_msgs/Point",
            /// Which way.
            pub orientation: Quaternion => "geometry_msgs/Quaternion",
        }
    }

    ros_message! {
        /// Poses in one frame (this project's `/world/animals`).
        #[derive(Default)]
        pub struct PoseArray: "geometry_msgs" / "PoseArray" {
            /// Stamp and frame.
            pub header: Header => "std_msgs/Header",
            /// The poses.
            pub poses: Vec<Pose> => "geometry_msgs/Pose[]",
        }
    }

    ros_message! {
        /// A velocity: linear in m/s, angular in rad/s.
        #[derive(Copy, Default)]
        pub struct Twist: "geometry_msgs" / "Twist" {
            /// Linear velocity.
            pub linear: Vector3 => "geometry_msgs/Vector3",
            /// Angular velocity.
            pub angular: Vector3 => "geometry_msgs/Vector3",
        }
    }

    ros_message! {
        /// A twist with a stamp and a frame (this project's `cmd_vel`).
        #[derive(Default)]
        pub struct TwistStamped: "geometry_msgs" / "TwistStamped" {
            /// Stamp and frame.
            pub header: Header => "std_msgs/Header",
            /// The velocity.
            pub twist: Twist => "geometry_msgs/Twist",
        }
    }

    ros_message! {
        /// A pose with a 6x6 covariance.
        #[derive(Copy)]
        pub struct PoseWithCovariance: "geometry_msgs" / "PoseWithCovariance" {
            /// The pose.
            pub pose: Pose => "geometry_msgs/Pose",
            /// Row-major 6x6 covariance of (x, y, z, rotation about x, y, z).
            #[serde(with = "crate::fixed")]
            pub covariance: [f64; 36] => "float64[36]",
        }
    }

    impl Default for PoseWithCovariance {
        fn default() -> Self {
            Self {
                pose: Pose::default(),
                covariance: [0.0; 36],
            }
        }
    }

    ros_message! {
        /// A twist with a 6x6 covariance.
        #[derive(Copy)]
        pub struct TwistWithCovariance: "geometry_msgs" / "TwistWithCovariance" {
            /// The twist.
            pub twist: Twist => "geometry_msgs/Twist",
            /// Row-major 6x6 covariance of (x, y, z, rotation about x, y, z).
            #[serde(with = "crate::fixed")]
            pub covariance: [f64; 36] => "float64[36]",
        }
    }

    impl Default for TwistWithCovariance {
        fn default() -> Self {
            Self {
                twist: Twist::default(),
                covariance: [0.0; 36],
            }
        }
    }
    ros_message! {
        /// A rigid transform: a translation, then a rotation.
        #[derive(Copy, Default)]
        pub struct Transform: "geometry_msgs" / "Transform" {
            /// Where the child frame's origin is in the parent frame.
            pub translation: Vector3 => "geometry_msgs/Vector3",
            /// How the child frame is turned in the parent frame.
            pub rotation: Quaternion => "geometry_msgs/Quaternion",
        }
    }

    ros_message! {
        /// A transform from `header.frame_id` (parent) to `child_frame_id` at `header.stamp`.
        #[derive(Default)]
        pub struct TransformStamped: "geometry_msgs" / "TransformStamped" {
            /// Stamp and the parent frame.
            pub header: Header => "std_msgs/Header",
            /// The child frame.
            pub child_frame_id: String => "string",
            /// The child frame in the parent frame.
            pub transform: Transform => "geometry_msgs/Transform",
        }
    }

    impl Quaternion {
        /// The rotation by `yaw` radians about z.
        pub fn from_yaw(yaw: f64) -> Self {
            let (s, c) = (yaw / 2.0).sin_cos();
            Self {
                x: 0.0,
                y: 0.0,
                z: s,
                w: c,
            }
        }

        /// The rotation about z of a quaternion that turns only about z, radians in (-pi, pi].
        pub fn yaw(&self) -> f64 {
            // q and -q are the same rotation; atan2 of the negated one lands a turn away.
            maddpg_world::wrap_angle(2.0 * self.z.atan2(self.w))
        }
    }
}

/// `tf2_msgs`: the transform tree on `/tf` and `/tf_static`.
pub mod tf2_msgs {
    use super::geometry_msgs::TransformStamped;

    ros_message! {
        /// Transforms between frames (this project's `/tf` and `/tf_static`).
        #[derive(Default)]
        pub struct TFMessage: "tf2_msgs" / "TFMessage" {
            /// The transforms.
            pub transforms: Vec<TransformStamped> => "geometry_msgs/TransformStamped[]",
        }
    }
}

/// `diagnostic_msgs`: node health on `/diagnostics`.
pub mod diagnostic_msgs {
    use super::std_msgs::Header;

    ros_message! {
        /// A named value of a diagnostic status.
        #[derive(Default)]
        pub struct KeyValue: "diagnostic_msgs" / "KeyValue" {
            /// What is measured.
            pub key: String => "string",
            /// Its value, as text.
            pub value: String => "string",
        }
    }

    ros_message! {
        /// The health of one component (here: one node).
        #[derive(Default)]
        pub struct DiagnosticStatus: "diagnostic_msgs" / "DiagnosticStatus" {
            /// `OK`, `WARN`, `ERROR` or `STALE`.
            pub level: u8 => "byte",
            /// The component, e.g. `simulator: status`.
            pub name: String => "string",
            /// What is wrong, or that all is well.
            pub message: String => "string",
            /// The hardware it runs on (here: the node's full name).
            pub hardware_id: String => "string",
            /// Key figures.
            pub values: Vec<KeyValue> => "diagnostic_msgs/KeyValue[]",
        }
        constants {
            /// All is well.
            OK: u8 => "byte" = 0;
            /// Working, with something to look at.
            WARN: u8 => "byte" = 1;
            /// Not doing its job.
            ERROR: u8 => "byte" = 2;
            /// No recent report.
            STALE: u8 => "byte" = 3;
        }
    }

    ros_message! {
        /// The statuses of one report (this project's `/diagnostics`).
        #[derive(Default)]
        pub struct DiagnosticArray: "diagnostic_msgs" / "DiagnosticArray" {
            /// When the report was made.
            pub header: Header => "std_msgs/Header",
            /// One status per component.
            pub status: Vec<DiagnosticStatus> => "diagnostic_msgs/DiagnosticStatus[]",
        }
    }
}

/// `std_srvs`: the standard services the simulator answers.
pub mod std_srvs {
    ros_message! {
        /// `std_srvs/srv/Trigger`'s request: nothing (rosidl gives an empty structure one byte).
        #[derive(Copy, Default)]
        pub struct TriggerRequest: "std_srvs" / srv / "Trigger_Request" {
            /// rosidl's placeholder member of an empty structure.
            pub structure_needs_at_least_one_member: u8 => "uint8",
        }
    }

    ros_message! {
        /// `std_srvs/srv/Trigger`'s response.
        #[derive(Default)]
        pub struct TriggerResponse: "std_srvs" / srv / "Trigger_Response" {
            /// Whether it was done.
            pub success: bool => "bool",
            /// What was done, or why not.
            pub message: String => "string",
        }
    }

    ros_message! {
        /// `std_srvs/srv/SetBool`'s request.
        #[derive(Copy, Default)]
        pub struct SetBoolRequest: "std_srvs" / srv / "SetBool_Request" {
            /// The value to set.
            pub data: bool => "bool",
        }
    }

    ros_message! {
        /// `std_srvs/srv/SetBool`'s response.
        #[derive(Default)]
        pub struct SetBoolResponse: "std_srvs" / srv / "SetBool_Response" {
            /// Whether it was done.
            pub success: bool => "bool",
            /// What was done, or why not.
            pub message: String => "string",
        }
    }
}

/// `nav_msgs`: odometry.
pub mod nav_msgs {
    use super::geometry_msgs::{PoseWithCovariance, TwistWithCovariance};
    use super::std_msgs::Header;

    ros_message! {
        /// Where a body is and how it moves (this project's `/<agent>/odom`).
        #[derive(Default)]
        pub struct Odometry: "nav_msgs" / "Odometry" {
            /// Stamp and the frame of the pose.
            pub header: Header => "std_msgs/Header",
            /// The frame of the twist.
            pub child_frame_id: String => "string",
            /// The pose in `header.frame_id`.
            pub pose: PoseWithCovariance => "geometry_msgs/PoseWithCovariance",
            /// The twist in `child_frame_id`.
            pub twist: TwistWithCovariance => "geometry_msgs/TwistWithCovariance",
        }
    }
}

/// `rosgraph_msgs`: the simulation clock.
pub mod rosgraph_msgs {
    use super::builtin_interfaces::Time;

    ros_message! {
        /// The current (simulation) time, published on `/clock`.
        #[derive(Copy, Default)]
        pub struct Clock: "rosgraph_msgs" / "Clock" {
            /// The time.
            pub clock: Time => "builtin_interfaces/Time",
        }
    }
}

/// `sensor_msgs`: the one type a marker embeds.
pub mod sensor_msgs {
    use super::std_msgs::Header;

    ros_message! {
        /// A compressed image (a marker's embedded texture).
        #[derive(Default)]
        pub struct CompressedImage: "sensor_msgs" / "CompressedImage" {
            /// Acquisition time and optical frame.
            pub header: Header => "std_msgs/Header",
            /// The compression, e.g. `png`.
            pub format: String => "string",
            /// The compressed bytes.
            pub data: Vec<u8> => "uint8[]",
        }
    }
}

/// `visualization_msgs`: RViz markers.
pub mod visualization_msgs {
    use super::builtin_interfaces::Duration;
    use super::geometry_msgs::{Point, Pose, Vector3};
    use super::sensor_msgs::CompressedImage;
    use super::std_msgs::{ColorRGBA, Header};

    ros_message! {
        /// A texture coordinate, each in [0, 1].
        #[derive(Copy, Default)]
        pub struct UVCoordinate: "visualization_msgs" / "UVCoordinate" {
            /// Horizontal, as a fraction of the width.
            pub u: f32 => "float32",
            /// Vertical, as a fraction of the height.
            pub v: f32 => "float32",
        }
    }

    ros_message! {
        /// A mesh file sent inside a marker.
        #[derive(Default)]
        pub struct MeshFile: "visualization_msgs" / "MeshFile" {
            /// The file name (its extension picks the parser).
            pub filename: String => "string",
            /// The file's bytes.
            pub data: Vec<u8> => "uint8[]",
        }
    }

    ros_message! {
        /// A shape for RViz (Jazzy's definition, with textures and embedded meshes).
        #[derive(Default)]
        pub struct Marker: "visualization_msgs" / "Marker" {
            /// Stamp and frame.
            pub header: Header => "std_msgs/Header",
            /// Namespace; with `id` names the object.
            pub ns: String => "string",
            /// Object id within `ns`.
            pub id: i32 => "int32",
            /// Shape: one of the shape constants (`SPHERE`, `TEXT_VIEW_FACING`, ...).
            pub r#type: i32 => "int32",
            /// `ADD` (or `MODIFY`), `DELETE` or `DELETEALL`.
            pub action: i32 => "int32",
            /// Pose in `header.frame_id`.
            pub pose: Pose => "geometry_msgs/Pose",
            /// Size; (1, 1, 1) is 1 m.
            pub scale: Vector3 => "geometry_msgs/Vector3",
            /// Colour, channels in [0, 1].
            pub color: ColorRGBA => "std_msgs/ColorRGBA",
            /// How long the marker lasts; 0 is forever.
            pub lifetime: Duration => "builtin_interfaces/Duration",
            /// Re-transform into its frame every time step.
            pub frame_locked: bool => "bool",
            /// Points of list and strip shapes.
            pub points: Vec<Point> => "geometry_msgs/Point[]",
            /// Per-point colours: empty or one per point.
            pub colors: Vec<ColorRGBA> => "std_msgs/ColorRGBA[]",
            /// Texture URI, or `embedded://name` to use `texture`.
            pub texture_resource: String => "string",
            /// The embedded texture.
            pub texture: CompressedImage => "sensor_msgs/CompressedImage",
            /// Texture coordinate of each vertex.
            pub uv_coordinates: Vec<UVCoordinate> => "visualization_msgs/UVCoordinate[]",
            /// Text of `TEXT_VIEW_FACING` markers.
            pub text: String => "string",
            /// Mesh URI of `MESH_RESOURCE` markers, or `embedded://name` to use `mesh_file`.
            pub mesh_resource: String => "string",
            /// The embedded mesh.
            pub mesh_file: MeshFile => "visualization_msgs/MeshFile",
            /// Use the mesh's own materials.
            pub mesh_use_embedded_materials: bool => "bool",
        }
        constants {
            /// Shape: an arrow.
            ARROW: i32 => "int32" = 0;
            /// Shape: a box.
            CUBE: i32 => "int32" = 1;
            /// Shape: a sphere (a disc seen from above when flat).
            SPHERE: i32 => "int32" = 2;
            /// Shape: a cylinder.
            CYLINDER: i32 => "int32" = 3;
            /// Shape: a polyline through `points`.
            LINE_STRIP: i32 => "int32" = 4;
            /// Shape: a segment for each pair of `points`.
            LINE_LIST: i32 => "int32" = 5;
            /// Shape: a box at each of `points`.
            CUBE_LIST: i32 => "int32" = 6;
            /// Shape: a sphere at each of `points`.
            SPHERE_LIST: i32 => "int32" = 7;
            /// Shape: a square at each of `points`.
            POINTS: i32 => "int32" = 8;
            /// Shape: `text`, facing the viewer.
            TEXT_VIEW_FACING: i32 => "int32" = 9;
            /// Shape: the mesh of `mesh_resource`.
            MESH_RESOURCE: i32 => "int32" = 10;
            /// Shape: a triangle for each three `points`.
            TRIANGLE_LIST: i32 => "int32" = 11;
            /// Shape: arrows along `points`.
            ARROW_STRIP: i32 => "int32" = 12;
            /// Action: add or replace.
            ADD: i32 => "int32" = 0;
            /// Action: the same as `ADD`.
            MODIFY: i32 => "int32" = 0;
            /// Action: delete the marker `ns`/`id`.
            DELETE: i32 => "int32" = 2;
            /// Action: delete every marker (of `ns`, if set).
            DELETEALL: i32 => "int32" = 3;
        }
    }

    ros_message! {
        /// Several markers at once (this project's `/world/markers`).
        #[derive(Default)]
        pub struct MarkerArray: "visualization_msgs" / "MarkerArray" {
            /// The markers.
            pub markers: Vec<Marker> => "visualization_msgs/Marker[]",
        }
    }
}

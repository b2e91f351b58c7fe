//! `ros_message!`: a serde struct, its ROS type name and its field schema from one definition.

/// Defines a message struct and its [`RosMessage`](crate::RosMessage) and
/// [`RosType`](crate::RosType) implementations.
///
/// ```text
/// ros_message! {
///     /// Doc.
///     #[derive(Default)]
///     pub struct Point: "geometry_msgs" / "Point" {
///         /// Doc.
///         pub x: f64 => "float64",
///     }
///     constants {
///         /// Doc.
///         ARROW: i32 => "int32" = 0;
///     }
/// }
/// ```
///
/// Field order is the wire order. Field types of nested messages are written in
/// [`idl::normalize_type`](crate::idl::normalize_type) form (`std_msgs/Header`,
/// `geometry_msgs/Point[]`); the `constants` block is optional. A service's request and
/// response are written `"std_srvs" / srv / "Trigger_Request"` (type `std_srvs/srv/Trigger_Request`).
macro_rules! ros_message {
    // A message (`package/msg/Name`).
    (
        $(#[$meta:meta])*
        pub struct $name:ident : $pkg:literal / $ros_name:literal { $($body:tt)* }
        $(constants { $($consts:tt)* })?
    ) => {
        ros_message! {
            @interface "msg"
            $(#[$meta])*
            pub struct $name : $pkg / $ros_name { $($body)* }
            $(constants { $($consts)* })?
        }
    };
    // A service's request or response (`package/srv/Name_Request`).
    (
        $(#[$meta:meta])*
        pub struct $name:ident : $pkg:literal / srv / $ros_name:literal { $($body:tt)* }
    ) => {
        ros_message! {
            @interface "srv"
            $(#[$meta])*
            pub struct $name : $pkg / $ros_name { $($body)* }
        }
    };
    (
        @interface $sub:literal
        $(#[$meta:meta])*
        pub struct $name:ident : $pkg:literal / $ros_name:literal {
            $(
                $(#[$fmeta:meta])*
                pub $field:ident : $ty:ty => $ros:literal,
            )*
        }
        $(
            constants {
                $(
                    $(#[$cmeta:meta])*
                    $cname:ident : $cty:ty => $cros:literal = $cval:literal;
                )*
            }
        )?
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $(
                $(#[$fmeta])*
                pub $field: $ty,
            )*
        }

        $(
            impl $name {
                $(
                    $(#[$cmeta])*
                    pub const $cname: $cty = $cval;
                )*
            }
        )?

        impl $crate::RosMessage for $name {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $ros_name;
            const TYPE_NAME: &'static str = concat!($pkg, "/", $sub, "/", $ros_name);
            const FIELDS: &'static [$crate::FieldSchema] = &[
                $(($crate::idl::unraw(stringify!($field)), $ros),)*
            ];
            const CONSTANTS: &'static [$crate::ConstantSchema] = &[
                $($((stringify!($cname), $cros, stringify!($cval)),)*)?
            ];
            fn field_rust_types() -> Vec<(&'static str, String)> {
                vec![
                    $((
                        $crate::idl::unraw(stringify!($field)),
                        <$ty as $crate::RosType>::ros_type(),
                    ),)*
                ]
            }
        }

        impl $crate::RosType for $name {
            fn ros_type() -> String {
                concat!($pkg, "/", $ros_name).to_string()
            }
        }
    };
}

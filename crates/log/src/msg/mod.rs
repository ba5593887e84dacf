//! Every message the recordings and processed files carry, as Rust types with serde, their CDR
//! encoding, and the ros2msg schema texts embedded in each MCAP channel.
//!
//! The `.msg` files under `schemas/` are the contract: `schema` embeds them at build time and
//! composes each channel's schema text from them, so the files and the recordings cannot drift.
//! The Rust structs mirror those files field for field, in order, because CDR has no field
//! names: the order *is* the encoding. A test checks every struct against its `.msg` file.
//!
//! * [`builtin_interfaces`], [`std_msgs`], [`geometry_msgs`], [`sensor_msgs`], [`tf2_msgs`]:
//!   the standard ROS 2 types, as ROS 2 defines them.
//! * [`scanrig_msgs`]: the raw-recording types of this project.
//! * [`transforms`]: the rig's transforms as `TransformStamped` (`rig` → `laser` at a tilt).
//! * `cdr`: XCDR1 little-endian encoding with the 4-byte encapsulation header.

pub mod builtin_interfaces;
pub(crate) mod cdr;
pub mod geometry_msgs;
pub mod scanrig_msgs;
mod schema;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod transforms;

pub use cdr::{CdrError, decode, decode_leading, encode};
pub use schema::{SchemaError, definition};

use serde::{Serialize, de::DeserializeOwned};

/// A ROS 2 message type: its CDR encoding comes from serde, its schema from `schemas/`.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// The type's full ROS 2 name, `pkg/msg/Type`, as MCAP's ros2 profile names schemas.
    const TYPE_NAME: &'static str;
}

/// Implements [`RosMessage`] for a list of `Type => "pkg/msg/Type"` pairs.
macro_rules! ros_message {
    ($($ty:ty => $name:literal),* $(,)?) => {
        $(impl $crate::msg::RosMessage for $ty {
            const TYPE_NAME: &'static str = $name;
        })*
    };
}
pub(crate) use ros_message;

/// Every message type of the data contract, by full name; tests and `info` iterate it.
pub const ALL_TYPE_NAMES: &[&str] = &[
    "builtin_interfaces/msg/Time",
    "std_msgs/msg/Header",
    "geometry_msgs/msg/Vector3",
    "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Transform",
    "geometry_msgs/msg/TransformStamped",
    "tf2_msgs/msg/TFMessage",
    "sensor_msgs/msg/LaserScan",
    "sensor_msgs/msg/Image",
    "sensor_msgs/msg/CompressedImage",
    "sensor_msgs/msg/RegionOfInterest",
    "sensor_msgs/msg/CameraInfo",
    "sensor_msgs/msg/PointField",
    "sensor_msgs/msg/PointCloud2",
    "sensor_msgs/msg/JointState",
    "scanrig_msgs/msg/ScipFrame",
    "scanrig_msgs/msg/ClockSample",
    "scanrig_msgs/msg/ServoCommand",
    "scanrig_msgs/msg/ServoState",
    "scanrig_msgs/msg/SweepEvent",
];

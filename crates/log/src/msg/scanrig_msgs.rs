//! `scanrig_msgs`: the raw-recording types (see `schemas/scanrig_msgs/msg/*.msg` for every
//! field's unit and clock).

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::Time;
use super::std_msgs::Header;

/// `scanrig_msgs/msg/ScipFrame`: one SCIP 2.0 response exactly as read.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(any(test, feature = "arbitrary"), derive(proptest_derive::Arbitrary))]
pub struct ScipFrame {
    pub header: Header,
    pub sequence: u64,
    pub first_byte_time: Time,
    pub wall_time_ns: i64,
    pub discarded_bytes: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `scanrig_msgs/msg/ClockSample`: one TM1 exchange.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(any(test, feature = "arbitrary"), derive(proptest_derive::Arbitrary))]
pub struct ClockSample {
    pub header: Header,
    pub send_time: Time,
    pub receive_time: Time,
    pub device_ms: u32,
    pub burst: u32,
    pub tag: String,
}

/// `scanrig_msgs/msg/ServoCommand`: one command written to the servo controller.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(any(test, feature = "arbitrary"), derive(proptest_derive::Arbitrary))]
pub struct ServoCommand {
    pub header: Header,
    pub channel: u8,
    pub kind: u8,
    pub value: u16,
    pub angle_rad: f64,
}

impl ServoCommand {
    pub const KIND_TARGET: u8 = 0;
    pub const KIND_SPEED: u8 = 1;
    pub const KIND_ACCELERATION: u8 = 2;
    pub const KIND_GO_HOME: u8 = 3;
}

/// `scanrig_msgs/msg/ServoState`: one poll of the controller.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(any(test, feature = "arbitrary"), derive(proptest_derive::Arbitrary))]
pub struct ServoState {
    pub header: Header,
    pub request_time: Time,
    pub channel: u8,
    pub position_quarter_us: u16,
    pub moving: bool,
    pub error_bits: u16,
    pub angle_rad: f64,
}

/// `scanrig_msgs/msg/SweepEvent`: start or end of a scheduled sweep.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(any(test, feature = "arbitrary"), derive(proptest_derive::Arbitrary))]
pub struct SweepEvent {
    pub header: Header,
    pub event: u8,
    pub mode: u8,
    pub sweep_index: u32,
    pub start_angle_rad: f64,
    pub end_angle_rad: f64,
    pub angular_speed_rad_per_s: f64,
    pub scans_per_step: u32,
}

impl SweepEvent {
    pub const EVENT_START: u8 = 0;
    pub const EVENT_END: u8 = 1;
    pub const MODE_NODDING: u8 = 0;
    pub const MODE_STEP: u8 = 1;
}

super::ros_message!(
    ScipFrame => "scanrig_msgs/msg/ScipFrame",
    ClockSample => "scanrig_msgs/msg/ClockSample",
    ServoCommand => "scanrig_msgs/msg/ServoCommand",
    ServoState => "scanrig_msgs/msg/ServoState",
    SweepEvent => "scanrig_msgs/msg/SweepEvent",
);

//! `tf2_msgs`: the message of `/tf` and `/tf_static`.

use serde::{Deserialize, Serialize};

use super::geometry_msgs::TransformStamped;

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(any(test, feature = "arbitrary"), derive(proptest_derive::Arbitrary))]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}

super::ros_message!(TfMessage => "tf2_msgs/msg/TFMessage");

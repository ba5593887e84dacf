//! The `--laser`, `--tilt` and `--camera` flags a recording made by ROS drivers needs, read
//! from what it holds, for `scanrig info` to suggest.

use scanrig_log::msg::RosMessage;
use scanrig_log::msg::sensor_msgs::{CompressedImage, Image, JointState, LaserScan};
use scanrig_log::msg::tf2_msgs::TfMessage;
use scanrig_log::{FileInfo, Filter, LogReader};

use super::ros::{TF, TF_STATIC};
use super::source::{DEFAULT_JOINT_STATES_TOPIC, DEFAULT_SCAN_TOPIC};
use super::tf_buffer::TransformBuffer;
use super::topics;

/// Transforms read to find the laser frame's root: enough for a tree published at any rate.
const TF_MESSAGES_READ: usize = 200;

/// The flags `process` needs for the recording `info` describes, or `None` when it is
/// scanrig's own (its raw `/urg/scip`) or holds no LaserScan.
pub fn suggested_flags(info: &FileInfo) -> Option<String> {
    if info.topics.iter().any(|t| t.topic == topics::SCIP) {
        return None;
    }
    let of_type = |name: &str| -> Vec<&str> {
        info.topics
            .iter()
            .filter(|t| t.schema == name)
            .map(|t| t.topic.as_str())
            .collect()
    };
    let preferred = |topics: Vec<&str>, default: &str| -> Option<String> {
        topics
            .iter()
            .find(|&&t| t == default)
            .or(topics.first())
            .map(|t| (*t).to_owned())
    };
    let reader = LogReader::open(&[&info.path]).ok()?;
    let scan_topic = preferred(of_type(LaserScan::TYPE_NAME), DEFAULT_SCAN_TOPIC)?;
    let mut flags = vec![if scan_topic == DEFAULT_SCAN_TOPIC {
        "--laser".to_owned()
    } else {
        format!("--laser {scan_topic}")
    }];
    if let Some(topic) = preferred(of_type(JointState::TYPE_NAME), DEFAULT_JOINT_STATES_TOPIC) {
        flags.push(format!("--tilt {topic}:{}", joint_hint(&reader, &topic)));
    } else if info.topics.iter().any(|t| t.topic == TF) {
        let laser = first::<LaserScan>(&reader, &scan_topic)?.header.frame_id;
        flags.push(format!("--tilt tf:{}:{laser}", root_frame(&reader, &laser)));
    }
    let cameras = [
        of_type(Image::TYPE_NAME),
        of_type(CompressedImage::TYPE_NAME),
    ]
    .concat();
    if let Some(camera) = cameras.first() {
        flags.push(format!("--camera {camera}"));
    }
    Some(flags.join(" "))
}

/// The first message of `topic`, if it decodes.
fn first<T: RosMessage>(reader: &LogReader, topic: &str) -> Option<T> {
    reader
        .messages(&Filter::topics([topic]))
        .next()?
        .ok()?
        .decode()
        .ok()
}

/// The joint to name: the first one called like a tilt, else the only one, else a
/// placeholder listing them.
fn joint_hint(reader: &LogReader, topic: &str) -> String {
    let names = first::<JointState>(reader, topic).map_or_else(Vec::new, |m| m.name);
    let tilt_like = names.iter().find(|n| {
        let n = n.to_lowercase();
        n.contains("tilt") || n.contains("nod") || n.contains("pitch")
    });
    match (tilt_like, names.as_slice()) {
        (Some(name), _) => name.clone(),
        (None, [only]) => only.clone(),
        (None, names) => format!("JOINT (one of: {})", names.join(", ")),
    }
}

/// The root of `frame`'s tree in the recording's first transforms.
fn root_frame(reader: &LogReader, frame: &str) -> String {
    let mut buffer = TransformBuffer::new(0.0);
    let messages = reader.messages(&Filter::topics([TF, TF_STATIC]));
    for message in messages.take(TF_MESSAGES_READ).flatten() {
        if let Ok(tf) = message.decode::<TfMessage>() {
            buffer.insert(&tf.transforms, message.topic() == TF_STATIC);
        }
    }
    buffer.root_of(frame)
}

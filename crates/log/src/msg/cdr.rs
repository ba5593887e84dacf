//! CDR (XCDR1) encoding of messages, as ROS 2 puts them in MCAP `cdr` channels.
//!
//! ```text
//!  0      1      2      3      4 ...
//! +------+------+------+------+----------------------------------------+
//! | 0x00 | 0x01 | opt  | opt  | fields, each aligned to its own size   |
//! +------+------+------+------+  counted from byte 4 (after the header) |
//!   encapsulation: CDR_LE        strings: u32 length incl. NUL, bytes, NUL
//!                                sequences: u32 count; fixed arrays: none
//! ```
//!
//! The body is coded by `cdr-encoding`, which bounds every length it reads against the input
//! before allocating (the older `cdr` crate allocates a corrupt length's worth of bytes first,
//! up to 4 GiB, before finding out the input is short). We write and check the header here.

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;

use super::RosMessage;

/// The encapsulation header scanrig writes: plain CDR, little endian, no options.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Trailing bytes a writer may leave after the last field (padding to a 4-byte boundary);
/// anything longer means the bytes are not the type they were decoded as.
const MAX_TRAILING_PADDING: usize = 3;

/// Why a message could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    #[error("{len} bytes is too short for a CDR message (the encapsulation header alone is 4)")]
    TooShort { len: usize },
    #[error(
        "encapsulation {kind:#06x} is not plain CDR (0x0000 big endian or 0x0001 little endian)"
    )]
    UnsupportedEncapsulation { kind: u16 },
    #[error("not a valid {type_name}: {source}")]
    Decode {
        type_name: &'static str,
        source: cdr_encoding::Error,
    },
    #[error("not a {type_name}: {extra} bytes are left after its last field")]
    TrailingBytes {
        type_name: &'static str,
        extra: usize,
    },
    #[error("cannot encode {type_name}: {source}")]
    Encode {
        type_name: &'static str,
        source: cdr_encoding::Error,
    },
}

/// Encodes `msg` as a CDR message with the little-endian header.
pub fn encode<T: RosMessage>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::new();
    encode_into(msg, &mut out)?;
    Ok(out)
}

/// Encodes `msg` into `out` (cleared first), so a hot path can reuse one buffer.
pub fn encode_into<T: RosMessage>(msg: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    out.clear();
    out.extend_from_slice(&CDR_LE_HEADER);
    cdr_encoding::to_writer::<_, LittleEndian, _>(&mut *out, msg).map_err(|source| {
        CdrError::Encode {
            type_name: T::TYPE_NAME,
            source,
        }
    })
}

/// Decodes a CDR message (either byte order) into `T`, rejecting bytes that do not fit it.
pub fn decode<T: RosMessage>(bytes: &[u8]) -> Result<T, CdrError> {
    let (header, body) = bytes
        .split_first_chunk::<4>()
        .ok_or(CdrError::TooShort { len: bytes.len() })?;
    let (value, used) = match u16::from_be_bytes([header[0], header[1]]) {
        0x0001 => decode_body::<T, LittleEndian>(body)?,
        0x0000 => decode_body::<T, BigEndian>(body)?,
        kind => return Err(CdrError::UnsupportedEncapsulation { kind }),
    };
    match body.len().saturating_sub(used) {
        extra if extra > MAX_TRAILING_PADDING => Err(CdrError::TrailingBytes {
            type_name: T::TYPE_NAME,
            extra,
        }),
        _ => Ok(value),
    }
}

/// Decodes the fields a CDR message begins with as `T`, ignoring what follows: a message
/// whose type starts with a `std_msgs/Header` gives its header without its payload being
/// read or copied (the stamp of a megabyte image, say).
pub fn decode_leading<T: DeserializeOwned>(
    bytes: &[u8],
    type_name: &'static str,
) -> Result<T, CdrError> {
    let (header, body) = bytes
        .split_first_chunk::<4>()
        .ok_or(CdrError::TooShort { len: bytes.len() })?;
    let decoded = match u16::from_be_bytes([header[0], header[1]]) {
        0x0001 => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        0x0000 => cdr_encoding::from_bytes::<T, BigEndian>(body),
        kind => return Err(CdrError::UnsupportedEncapsulation { kind }),
    };
    decoded
        .map(|(value, _)| value)
        .map_err(|source| CdrError::Decode { type_name, source })
}

fn decode_body<T: RosMessage + DeserializeOwned, B: byteorder::ByteOrder>(
    body: &[u8],
) -> Result<(T, usize), CdrError> {
    cdr_encoding::from_bytes::<T, B>(body).map_err(|source| CdrError::Decode {
        type_name: T::TYPE_NAME,
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{
        builtin_interfaces::Time, geometry_msgs::*, scanrig_msgs::*, sensor_msgs::*,
        std_msgs::Header, tf2_msgs::TfMessage,
    };
    use proptest::prelude::*;

    /// Encodes, decodes and re-encodes `msg`; byte equality also covers NaN fields.
    fn round_trip<T: RosMessage>(msg: &T) -> Vec<u8> {
        let bytes = encode(msg).expect("encodes");
        let back: T = decode(&bytes).expect("decodes");
        let again = encode(&back).expect("re-encodes");
        assert_eq!(
            bytes,
            again,
            "{} does not survive a CDR round trip",
            T::TYPE_NAME
        );
        bytes
    }

    #[test]
    fn header_layout_is_the_ros2_one() {
        // stamp {1, 2}, frame_id "ab": sec, nanosec, len 3, 'a' 'b' NUL.
        let bytes = encode(&Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "ab".into(),
        })
        .unwrap();
        assert_eq!(
            bytes,
            [
                0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0
            ]
        );
    }

    #[test]
    fn alignment_counts_from_after_the_header() {
        // A Vector3 after a 1-byte string: "" is len 1 + NUL → 5 bytes, so the f64 pads to 8.
        let msg = TransformStamped::default();
        let bytes = encode(&msg).unwrap();
        // header: 8 (time) + 4 (len) + 1 (NUL) = 13; child_frame_id: pad to 16, 4 + 1 = 21;
        // translation.x: pad to 24, then 7 f64 = 56 → 80 bytes of body.
        assert_eq!(bytes.len(), 4 + 80);
    }

    #[test]
    fn wrong_type_is_an_error_not_garbage() {
        let scan = encode(&LaserScan {
            ranges: vec![1.0; 100],
            ..Default::default()
        })
        .unwrap();
        let err = decode::<Header>(&scan).unwrap_err();
        assert!(matches!(err, CdrError::TrailingBytes { .. }), "{err}");
        let err = decode::<Image>(&[0, 1, 0, 0, 5]).unwrap_err();
        assert!(err.to_string().contains("sensor_msgs/msg/Image"), "{err}");
    }

    #[test]
    fn the_leading_header_of_an_image_decodes_alone() {
        let header = Header {
            stamp: Time {
                sec: 12,
                nanosec: 345,
            },
            frame_id: "camera".into(),
        };
        let image = encode(&CompressedImage {
            header: header.clone(),
            format: "png".into(),
            data: vec![7; 1000],
        })
        .unwrap();
        let leading: Header = decode_leading(&image, Header::TYPE_NAME).unwrap();
        assert_eq!(leading, header);
        let err = decode_leading::<Header>(&image[..10], Header::TYPE_NAME).unwrap_err();
        assert!(err.to_string().contains("std_msgs/msg/Header"), "{err}");
        assert!(matches!(
            decode_leading::<Header>(&[0, 9, 0, 0], Header::TYPE_NAME),
            Err(CdrError::UnsupportedEncapsulation { kind: 9 })
        ));
    }

    #[test]
    fn corrupt_lengths_fail_without_allocating_them() {
        // A ScipFrame whose data length field claims 4 GiB.
        let mut bytes = encode(&ScipFrame::default()).unwrap();
        let len_at = bytes.len() - 4;
        bytes[len_at..].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode::<ScipFrame>(&bytes).is_err());
        assert!(matches!(
            decode::<Header>(&[0, 1]),
            Err(CdrError::TooShort { len: 2 })
        ));
        assert!(matches!(
            decode::<Header>(&[0, 9, 0, 0]),
            Err(CdrError::UnsupportedEncapsulation { kind: 9 })
        ));
    }

    #[test]
    fn big_endian_messages_decode() {
        let be = [0, 0, 0, 0, 0, 0, 0, 7, 0, 0, 0, 9, 0, 0, 0, 1, 0];
        let header: Header = decode(&be).unwrap();
        assert_eq!(
            header,
            Header {
                stamp: Time { sec: 7, nanosec: 9 },
                frame_id: String::new()
            }
        );
    }

    macro_rules! round_trip_props {
        ($($name:ident: $ty:ty),* $(,)?) => {
            proptest! {
                $(#[test]
                fn $name(msg in any::<$ty>()) {
                    let bytes = round_trip(&msg);
                    prop_assert_eq!(&bytes[..4], &CDR_LE_HEADER);
                })*
            }
        };
    }

    round_trip_props!(
        time: Time,
        header: Header,
        vector3: Vector3,
        quaternion: Quaternion,
        transform: Transform,
        transform_stamped: TransformStamped,
        tf_message: TfMessage,
        laser_scan: LaserScan,
        image: Image,
        compressed_image: CompressedImage,
        region_of_interest: RegionOfInterest,
        camera_info: CameraInfo,
        point_field: PointField,
        point_cloud2: PointCloud2,
        joint_state: JointState,
        scip_frame: ScipFrame,
        clock_sample: ClockSample,
        servo_command: ServoCommand,
        servo_state: ServoState,
        sweep_event: SweepEvent,
    );
}

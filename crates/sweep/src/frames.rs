//! `/urg/scip` decoded again: every stored reply through [`Reply::parse`], the scans of the
//! MD/MS/ME stream kept with their receive times, a PP reply kept for the geometry, and every
//! frame that does not decode counted.
//!
//! The raw frames are authoritative: `/urg/scan` is what the recorder made of them with the
//! online clock and is never read here.

use scanrig_log::msg::scanrig_msgs::ScipFrame;
use scanrig_urg::scip::{CommandCode, Parameters, Reply, Success};

/// One scan of the stream as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedScan {
    /// `/urg/scip` sequence number of the frame it came from.
    pub sequence: u64,
    /// The raw 24-bit counter at step 0.
    pub device_ms: u32,
    /// Host-base ns the frame's last byte was read (the frame's header stamp).
    pub received_ns: i64,
    /// The requested start step: the first value's (cluster's) first step.
    pub first_step: u32,
    /// Steps per value (1 without grouping).
    pub cluster: u32,
    /// Raw range values: mm, or error codes below DMIN.
    pub ranges: Vec<u32>,
    /// ME only.
    pub intensities: Option<Vec<u32>>,
}

/// What `/urg/scip` held.
#[derive(Debug, Clone, Default)]
pub struct DecodedFrames {
    /// Scans in recorded order.
    pub scans: Vec<RecordedScan>,
    /// The first successful PP reply's parameters.
    pub parameters: Option<Parameters>,
    /// Frames in the topic.
    pub frames: usize,
    /// Frames that are not one valid reply (torn, garbled, bad checksum), or a PP reply that
    /// does not describe a sensor.
    pub bad: usize,
    /// The first bad frame's sequence number and reason, for the log.
    pub first_bad: Option<(u64, String)>,
}

/// Decodes one frame: `Ok(None)` for a valid reply that is neither a scan nor PP.
fn decode(frame: &ScipFrame) -> Result<Option<Decoded>, String> {
    let reply = Reply::parse(&frame.data).map_err(|e| e.to_string())?;
    let code = reply.echo.code;
    if code == CommandCode::Pp {
        return match reply.outcome() {
            Ok(_) => Parameters::from_reply(&reply)
                .map(|p| Some(Decoded::Parameters(p)))
                .map_err(|e| format!("PP reply: {e}")),
            Err(_) => Ok(None),
        };
    }
    let streamed = matches!(code, CommandCode::Md | CommandCode::Ms | CommandCode::Me)
        && matches!(reply.outcome(), Ok(Success::ScanData | Success::Resumed));
    let range = reply
        .echo
        .request
        .as_ref()
        .and_then(|r| r.command.step_range());
    match (streamed, reply.scan(), range) {
        (true, Some(scan), Some(range)) => Ok(Some(Decoded::Scan(RecordedScan {
            sequence: frame.sequence,
            device_ms: scan.timestamp_ms,
            received_ns: frame.header.stamp.as_nanos(),
            first_step: range.start.get(),
            cluster: range.cluster.get().max(1),
            ranges: scan.ranges.clone(),
            intensities: scan.intensities.clone(),
        }))),
        _ => Ok(None),
    }
}

enum Decoded {
    Scan(RecordedScan),
    Parameters(Parameters),
}

/// Decodes `frames` (in recorded order), on all cores when `parallel`.
pub fn decode_frames(frames: &[ScipFrame], parallel: bool) -> DecodedFrames {
    use rayon::prelude::*;
    let decoded: Vec<Result<Option<Decoded>, String>> = if parallel {
        frames.par_iter().map(decode).collect()
    } else {
        frames.iter().map(decode).collect()
    };
    let mut out = DecodedFrames {
        frames: frames.len(),
        ..DecodedFrames::default()
    };
    for (frame, result) in frames.iter().zip(decoded) {
        match result {
            Ok(Some(Decoded::Scan(scan))) => out.scans.push(scan),
            Ok(Some(Decoded::Parameters(p))) => {
                out.parameters.get_or_insert(p);
            }
            Ok(None) => {}
            Err(reason) => {
                out.bad += 1;
                out.first_bad.get_or_insert((frame.sequence, reason));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_log::msg::builtin_interfaces::Time;
    use scanrig_log::msg::std_msgs::Header;
    use scanrig_urg::scip::{Body, InfoLine, Scan, Status, encode_reply};

    fn frame(sequence: u64, stamp_ns: i64, data: Vec<u8>) -> ScipFrame {
        ScipFrame {
            header: Header::new(stamp_ns, "laser"),
            sequence,
            first_byte_time: Time::from_nanos(stamp_ns),
            wall_time_ns: stamp_ns,
            discarded_bytes: 0,
            data,
        }
    }

    fn pp() -> Vec<u8> {
        let lines = [
            ("MODL", "UBG-04LX-F01"),
            ("DMIN", "20"),
            ("DMAX", "5600"),
            ("ARES", "1024"),
            ("AMIN", "44"),
            ("AMAX", "725"),
            ("AFRT", "384"),
            ("SCAN", "2400"),
        ]
        .map(|(k, v)| InfoLine::new(k, v));
        encode_reply(b"PP", Status::OK, &Body::Info(lines.to_vec())).expect("valid")
    }

    #[test]
    fn keeps_stream_scans_and_pp_counts_bad_frames() {
        let scan = Scan {
            timestamp_ms: 1234,
            ranges: vec![0, 500, 19, 700],
            intensities: None,
        };
        let md =
            encode_reply(b"MD0100010301000", Status::SCAN_DATA, &Body::Scan(scan)).expect("valid");
        let first_reply = encode_reply(b"MD0100010301000", Status::OK, &Body::Empty).expect("ok");
        let mut torn = md.clone();
        torn.truncate(md.len() - 5);
        torn.extend_from_slice(b"\n\n");
        let frames = [
            frame(0, 10, pp()),
            frame(1, 20, first_reply),
            frame(2, 30, md),
            frame(3, 40, torn),
            frame(4, 50, b"garbage".to_vec()),
        ];
        for parallel in [false, true] {
            let d = decode_frames(&frames, parallel);
            assert_eq!(d.frames, 5);
            assert_eq!(d.bad, 2);
            assert_eq!(d.first_bad.as_ref().map(|b| b.0), Some(3));
            assert_eq!(d.parameters.as_ref().map(|p| p.amin), Some(44));
            assert_eq!(d.scans.len(), 1);
            let s = &d.scans[0];
            assert_eq!(
                (
                    s.sequence,
                    s.device_ms,
                    s.received_ns,
                    s.first_step,
                    s.cluster
                ),
                (2, 1234, 30, 100, 1)
            );
            assert_eq!(s.ranges, [0, 500, 19, 700]);
        }
    }
}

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
    pub header: ScanHeader,
    /// Raw range values: mm, or error codes below DMIN.
    pub ranges: Vec<u32>,
    /// ME only.
    pub intensities: Option<Vec<u32>>,
}

/// What stamping a scan and placing it in a sweep take: a few bytes, kept for every scan of a
/// recording while the values are decoded again sweep by sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScanHeader {
    /// `/urg/scip` sequence number of the frame it came from.
    pub sequence: u64,
    /// The frame's place among the `/urg/scip` messages in log-time order: where its values
    /// are found again.
    pub ordinal: usize,
    /// The raw 24-bit counter at step 0.
    pub device_ms: u32,
    /// Host-base ns the frame's last byte was read (the frame's header stamp).
    pub received_ns: i64,
    /// The requested start step: the first value's (cluster's) first step.
    pub first_step: u32,
    /// Steps per value (1 without grouping).
    pub cluster: u32,
    /// Range values in the scan.
    pub values: usize,
}

impl ScanHeader {
    /// What scans of one sweep grid share: first step, cluster, values.
    pub fn shape(&self) -> (u32, u32, usize) {
        (self.first_step, self.cluster, self.values)
    }
}

/// What `/urg/scip` held.
#[derive(Debug, Clone, Default)]
pub struct DecodedFrames {
    /// Scans in recorded order; without their values ([`ScanHeader`] only) when decoded
    /// for an index.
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

/// Decodes one frame, the `ordinal`-th of `/urg/scip`: `Ok(None)` for a valid reply that is
/// neither a scan nor PP.
fn decode(frame: &ScipFrame, ordinal: usize) -> Result<Option<Decoded>, String> {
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
            header: ScanHeader {
                sequence: frame.sequence,
                ordinal,
                device_ms: scan.timestamp_ms,
                received_ns: frame.header.stamp.as_nanos(),
                first_step: range.start.get(),
                cluster: range.cluster.get().max(1),
                values: scan.ranges.len(),
            },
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

/// Whether a decoded scan keeps its values or only its [`ScanHeader`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Keep {
    Values,
    Headers,
}

impl DecodedFrames {
    /// Decodes the next frame of `/urg/scip` (frames come in recorded order) and adds what
    /// it holds.
    pub fn push(&mut self, frame: &ScipFrame, keep: Keep) {
        let ordinal = self.frames;
        self.frames += 1;
        match decode(frame, ordinal) {
            Ok(Some(Decoded::Scan(mut scan))) => {
                if keep == Keep::Headers {
                    scan.ranges = Vec::new();
                    scan.intensities = None;
                }
                self.scans.push(scan);
            }
            Ok(Some(Decoded::Parameters(p))) => {
                self.parameters.get_or_insert(p);
            }
            Ok(None) => {}
            Err(reason) => {
                self.bad += 1;
                self.first_bad.get_or_insert((frame.sequence, reason));
            }
        }
    }
}

/// The scan of the frame `header` describes, decoded again: `None` if the frame is not
/// that scan (another sequence number, or no longer a scan of its shape).
pub fn decode_again(frame: &ScipFrame, header: &ScanHeader) -> Option<RecordedScan> {
    match decode(frame, header.ordinal) {
        Ok(Some(Decoded::Scan(scan))) if scan.header == *header => Some(scan),
        _ => None,
    }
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
        for keep in [Keep::Values, Keep::Headers] {
            let mut d = DecodedFrames::default();
            for f in &frames {
                d.push(f, keep);
            }
            assert_eq!(d.frames, 5);
            assert_eq!(d.bad, 2);
            assert_eq!(d.first_bad.as_ref().map(|b| b.0), Some(3));
            assert_eq!(d.parameters.as_ref().map(|p| p.amin), Some(44));
            assert_eq!(d.scans.len(), 1);
            let s = &d.scans[0];
            let h = s.header;
            assert_eq!(
                (
                    h.sequence,
                    h.ordinal,
                    h.device_ms,
                    h.received_ns,
                    h.first_step,
                    h.cluster,
                    h.values
                ),
                (2, 2, 1234, 30, 100, 1, 4)
            );
            let again = decode_again(&frames[2], &h).expect("the same scan");
            assert_eq!(again.ranges, [0, 500, 19, 700]);
            assert_eq!(decode_again(&frames[1], &h), None, "not that scan");
            match keep {
                Keep::Values => assert_eq!(s.ranges, again.ranges),
                Keep::Headers => assert!(s.ranges.is_empty()),
            }
        }
    }
}

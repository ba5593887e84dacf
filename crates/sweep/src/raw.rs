//! A recording read once for re-mapping: every sweep's beams before any servo model, and the
//! servo commands they were taken under. A scanner calibration maps them through many
//! candidate mechanics without replaying the recording again.

use scanrig_core::rig::{Calibration, ScannerMechanics};
use scanrig_log::LogReader;

use super::{Files, RawSweep, Replay, SweepError, SweepOptions};

/// One recording's beams and servo commands; see the module docs.
#[derive(Debug, Clone)]
pub struct RawRecording {
    /// The files it was read from, for messages.
    pub files: Files,
    /// The polled command pulses: host-base ns and µs (NaN while the pulses were off), in
    /// time order (`TiltRecord::samples`).
    pub pulses: Vec<(i64, f64)>,
    /// The beams with a usable range of each sweep that has scans, in time order.
    pub sweeps: Vec<RawSweep>,
}

impl RawRecording {
    /// Replays `reader`'s recording, split into sweeps under `mechanics` (the servo model
    /// places the reversals), and keeps its beams and servo commands.
    pub fn read(
        reader: &LogReader,
        mechanics: &ScannerMechanics,
        options: &SweepOptions,
    ) -> Result<Self, SweepError> {
        let calibration = Calibration {
            scanner: *mechanics,
            ..Calibration::nominal()
        };
        let replay = Replay::prepare(reader, &calibration, options)?;
        Ok(RawRecording {
            files: Files(reader.paths()),
            pulses: replay.tilt_samples().collect(),
            sweeps: (0..replay.spans().len())
                .filter_map(|i| replay.raw_beams(i))
                .collect(),
        })
    }
}

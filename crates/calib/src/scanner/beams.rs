//! The beams of each sweep as the fit uses them, classified by the servo's motion around
//! them, and their mapping through candidate mechanics into the rig frame.

use nalgebra::Vector3;

use scanrig_core::numerics::stats::median;
use scanrig_core::rig::{CENTRE_PULSE_US, ScannerMechanics};
use scanrig_sweep::command::{CommandTrack, smoothing_window_s};
use scanrig_sweep::{OrganizedSweep, RangeNoise, RawBeam, RawRecording, RawSweep};

/// Lags the fit may try, s: beyond these the model is clamped (a lag outside them is not a
/// servo's, and the servo record around every beam is checked to cover them).
pub(super) const LAG_RANGE_S: (f64, f64) = (-0.05, 0.15);

/// Polls further apart are not interpolated across.
pub(super) const MAX_POLL_GAP_S: f64 = 0.1;

/// Below this the command counts as standing still, µs/s.
pub(super) const STILL_US_PER_S: f64 = 0.5;

/// A beam counts as taken at steady speed when the command's speed just before it and
/// around it are both within this fraction of the sweep's typical speed, in the same
/// direction: near reversals the deadband and the lag's transient do not follow the model.
pub(super) const STEADY_FRACTION: f64 = 0.8;

/// Windows the command's speed is measured over, s (the Maestro changes its output in 10 ms
/// steps, so a single poll interval is too noisy).
pub(super) const SPEED_WINDOW_S: f64 = 0.05;

pub(super) const BEFORE_WINDOW_S: f64 = 0.25;

/// The noise across a surface is σ(ρ)·|cos incidence|, but never taken below this fraction
/// of σ(ρ) (at grazing incidence the beam's footprint and the tilt's jitter take over).
pub(super) const MIN_INCIDENCE_FACTOR: f64 = 0.15;

/// A beam as the fit uses it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Beam {
    pub(super) cell: usize,
    /// ρ cos θ and ρ sin θ: the return in the scan plane.
    pub(super) along_m: f64,
    pub(super) across_m: f64,
    pub(super) sigma_m: f64,
    /// Seconds on its recording's [`CommandTrack`].
    pub(super) t_s: f64,
    /// The motion's sign (deadband offset against it); 0 with no motion on record.
    pub(super) direction: f64,
    /// The command's speed around the beam, µs/s (signed).
    pub(super) speed_us_per_s: f64,
    /// Taken at steady speed or standing still: fit it. (Others only help segmentation.)
    pub(super) usable: bool,
}

#[derive(Debug, Clone)]
pub(super) struct SweepBeams {
    pub(super) width: usize,
    pub(super) rows: usize,
    pub(super) beams: Vec<Beam>,
    /// Median |speed| of its usable moving beams, µs/s (0 if none).
    pub(super) speed_us_per_s: f64,
}

#[derive(Debug, Clone)]
pub(super) struct Recording {
    pub(super) track: CommandTrack,
    pub(super) sweeps: Vec<SweepBeams>,
}

impl Recording {
    pub(super) fn from_raw(raw: &RawRecording, start_lag_s: f64, noise: RangeNoise) -> Recording {
        let track = CommandTrack::new(raw.pulses.iter().copied(), MAX_POLL_GAP_S);
        let sweeps = raw
            .sweeps
            .iter()
            .map(|sweep| sweep_beams(&track, sweep, start_lag_s, noise))
            .filter(|s| !s.beams.is_empty())
            .collect();
        Recording { track, sweeps }
    }
}

/// The beams of `raw` whose servo record covers every lag the fit may try, classified.
pub(super) fn sweep_beams(
    track: &CommandTrack,
    raw: &RawSweep,
    start_lag_s: f64,
    noise: RangeNoise,
) -> SweepBeams {
    let lag0 = start_lag_s.clamp(LAG_RANGE_S.0, LAG_RANGE_S.1);
    let mut beams: Vec<Beam> = raw
        .beams
        .iter()
        .filter_map(|b: &RawBeam| {
            let t = track.seconds(b.time_ns);
            if !track.covers(
                t - LAG_RANGE_S.1 - BEFORE_WINDOW_S,
                t - LAG_RANGE_S.0 + 0.05,
            ) {
                return None;
            }
            let tau = t - lag0;
            let speed = track.speed(tau - SPEED_WINDOW_S, tau + SPEED_WINDOW_S)?;
            let (sin, cos) = b.angle_rad.sin_cos();
            Some(Beam {
                cell: b.cell,
                along_m: b.range_m * cos,
                across_m: b.range_m * sin,
                sigma_m: noise.sigma_m(b.range_m).max(1e-4),
                t_s: t,
                direction: if speed.abs() < STILL_US_PER_S {
                    track.last_direction(tau)
                } else {
                    speed.signum()
                },
                speed_us_per_s: speed,
                usable: false,
            })
        })
        .collect();
    let mut moving: Vec<f64> = beams
        .iter()
        .map(|b| b.speed_us_per_s.abs())
        .filter(|&s| s >= STILL_US_PER_S)
        .collect();
    let typical = median(&mut moving).unwrap_or(0.0);
    let mut steady: Vec<f64> = Vec::new();
    for beam in &mut beams {
        let tau = beam.t_s - lag0;
        let Some(before) = track.speed(tau - BEFORE_WINDOW_S, tau) else {
            continue;
        };
        let now = beam.speed_us_per_s;
        let still = now.abs() < STILL_US_PER_S && before.abs() < STILL_US_PER_S;
        let steady_motion = typical > 0.0
            && now.signum() == before.signum()
            && now.abs() >= STEADY_FRACTION * typical
            && before.abs() >= STEADY_FRACTION * typical;
        beam.usable = still || steady_motion;
        if steady_motion {
            steady.push(now.abs());
        }
    }
    SweepBeams {
        width: raw.width,
        rows: raw.rows,
        beams,
        speed_us_per_s: median(&mut steady).unwrap_or(0.0),
    }
}

/// The command's averaging window for the lag of `m` (see [`smoothing_window_s`]).
pub(super) fn window_of(m: &ScannerMechanics) -> f64 {
    smoothing_window_s(m.servo_lag_s.clamp(LAG_RANGE_S.0, LAG_RANGE_S.1))
}

/// The tilt of `beam` under `m`, the command averaged over `window_s`, with the command
/// pulse's offset from centre (∂φ/∂gain); `None` where the servo record has no pulse.
pub(super) fn tilt(
    m: &ScannerMechanics,
    window_s: f64,
    track: &CommandTrack,
    beam: &Beam,
) -> Option<(f64, f64)> {
    let lag = m.servo_lag_s.clamp(LAG_RANGE_S.0, LAG_RANGE_S.1);
    let pulse = track.smoothed(beam.t_s - lag, window_s)?;
    let offset_us = pulse - CENTRE_PULSE_US - beam.direction * m.servo_deadband_us;
    Some((
        m.servo_gain_rad_per_us * offset_us + m.servo_zero_rad,
        offset_us,
    ))
}

/// The rig-frame point of `beam` at tilt `phi` (`docs/architecture.md`, "Frames and geometry").
pub(super) fn point(m: &ScannerMechanics, beam: &Beam, phi: f64) -> Vector3<f64> {
    let (s, c) = phi.sin_cos();
    let reach = beam.along_m + m.dx_m;
    Vector3::new(
        c * reach - s * m.dz_m,
        beam.across_m,
        s * reach + c * m.dz_m,
    )
}

/// The unit direction of `beam` in the rig frame at tilt `phi`.
pub(super) fn beam_direction(beam: &Beam, phi: f64) -> Vector3<f64> {
    let (s, c) = phi.sin_cos();
    let range = beam.along_m.hypot(beam.across_m).max(1e-3);
    Vector3::new(c * beam.along_m, beam.across_m, s * beam.along_m) / range
}

/// |cos incidence| of a beam along `direction` on a plane with `normal`, at least
/// [`MIN_INCIDENCE_FACTOR`].
pub(super) fn incidence(normal: &Vector3<f64>, direction: &Vector3<f64>) -> f64 {
    normal.dot(direction).abs().max(MIN_INCIDENCE_FACTOR)
}

/// One sweep's beams through `m` as an organized cloud, for segmentation.
pub(super) fn cloud(
    m: &ScannerMechanics,
    track: &CommandTrack,
    sweep: &SweepBeams,
) -> OrganizedSweep {
    let cells = sweep.rows * sweep.width;
    let mut points_m = vec![[f32::NAN; 3]; cells];
    for beam in &sweep.beams {
        if let (Some((phi, _)), Some(cell)) = (
            tilt(m, window_of(m), track, beam),
            points_m.get_mut(beam.cell),
        ) {
            let p = point(m, beam, phi);
            *cell = [p.x as f32, p.y as f32, p.z as f32];
        }
    }
    OrganizedSweep {
        index: 0,
        width: sweep.width,
        first_step: 0,
        scan_stamps_ns: vec![0; sweep.rows],
        points_m,
        time_s: vec![0.0; cells],
        intensity: None,
    }
}

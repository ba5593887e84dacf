//! `scanrig demo`: runs [`crate::demo`] and says what it made and how to open it.

use std::path::Path;
use std::process::ExitCode;

use crate::demo;

pub fn run() -> anyhow::Result<ExitCode> {
    let dir = Path::new("recordings/demo");
    eprintln!(
        "scanrig demo: starting the virtual rig and recording {:.0} s of checkerboard poses…",
        demo::record_seconds(&demo::calibrate::demo_scene())
    );
    let report = demo::run(dir)?;
    let rec = &report.recording;
    let info = &report.inspection.file;
    println!(
        "recorded {:.1} s on the virtual rig into {}",
        rec.duration_s,
        report.raw.display()
    );
    println!(
        "  {} messages: {} laser scans, {} servo polls, {} sweeps; {} dropped",
        info.messages, rec.laser.scans, rec.servo_polls, rec.sweeps, rec.dropped
    );
    let truth_period_ms = scanrig_sim::rig::TrueRig::default().scan_period_ms
        / (1.0 + scanrig_sim::rig::TrueRig::default().urg_clock.drift);
    if let Some(period) = rec.scan_period_s {
        println!(
            "  scan period measured {:.3} ms from the sensor's timestamps (true {:.3} ms on the host clock)",
            period * 1e3,
            truth_period_ms
        );
    }
    if let Some(clock) = &report.inspection.clock {
        println!(
            "  clock sync: {} TM1 samples, residual RMS {:.3} ms",
            clock.samples,
            clock.quality.tm1_residual_rms_ns * 1e-6
        );
    }
    let intrinsics = &report.calibrated.intrinsics;
    let extrinsics = &report.calibrated.extrinsics;
    let e = &report.calibration_errors;
    println!(
        "calibrated from the recording into {} (ground truth beside it: {}):",
        report.calibration.display(),
        report.ground_truth.display()
    );
    println!(
        "  intrinsics from {} board views: reprojection RMS {:.3} px; fx {:+.3} %, fy {:+.3} %, cx {:+.2} px, cy {:+.2} px off the truth",
        intrinsics.views_used, intrinsics.rms_px, e.fx_percent, e.fy_percent, e.cx_px, e.cy_px
    );
    println!(
        "  camera-from-rig from {} still board poses seen by both sensors: point-to-plane RMS {:.1} mm; {:.3}° and {:.1} mm off the truth",
        extrinsics.poses.len(),
        extrinsics.rms_m * 1e3,
        e.rotation_deg,
        e.translation_mm
    );
    let offset = &extrinsics.time_offset;
    match (offset.time_offset_std_dev_s, &offset.not_estimated_because) {
        (Some(std_dev_s), _) => println!(
            "  camera-laser time offset from the board carried to and fro: {:.2} ± {:.2} ms, {:+.2} ms off the truth",
            offset.time_offset_s * 1e3,
            std_dev_s * 1e3,
            e.time_offset_ms
        ),
        (None, why) => println!(
            "  camera-laser time offset not estimated: {}",
            why.as_deref().unwrap_or("no reason given")
        ),
    }
    let scanner = &report.calibrated.scanner;
    println!(
        "  scanner mechanics from {} sweeps of a room's corner at {:.0} and {:.0}°/s: dx {:+.1} mm, dz {:+.1} mm, gain {:+.3} %, zero {:+.3}°, lag {:+.1} ms, deadband {:+.2} µs off the truth",
        scanner.sweeps,
        scanner
            .speeds_deg_per_s
            .first()
            .copied()
            .unwrap_or(f64::NAN),
        scanner.speeds_deg_per_s.last().copied().unwrap_or(f64::NAN),
        e.dx_mm,
        e.dz_mm,
        e.servo_gain_percent,
        e.servo_zero_deg,
        e.servo_lag_ms,
        e.servo_deadband_us
    );
    print!("{}", super::process::summary(&report.processing));
    let accuracy = &report.accuracy;
    println!("accuracy against the virtual rig's ground truth:");
    if let Some(g) = &accuracy.geometry {
        println!(
            "  points to true surfaces: RMS {:.1} mm, 95 % within {:.1} mm, max {:.1} mm ({} points); RMS/σ {:.2}",
            g.rms_mm,
            g.p95_mm,
            g.max_mm,
            g.samples,
            accuracy.normalized_rms.unwrap_or(f64::NAN)
        );
    }
    if let Some(d) = &accuracy.depth {
        println!(
            "  depth maps vs true depth: RMS {:.1} mm, 95 % within {:.1} mm ({} pixels)",
            d.rms_mm, d.p95_mm, d.samples
        );
    }
    let dir = report.dir.display();
    println!();
    println!("open it:");
    println!(
        "  rerun {dir}/scan.rrd                      (rerun 0.36: points, camera, depth, tilt, clock)"
    );
    println!(
        "  Foxglove: open {dir}/processed.mcap  (layout tools/foxglove-layout.json), or raw.mcap"
    );
    println!("  CloudCompare {dir}/ply/sweep_0001.ply   (coloured points; pcd/ for PCL)");
    println!("  scanrig info {}", report.raw.display());
    println!(
        "  Python:   from rosbags.highlevel import AnyReader  # AnyReader([Path('{dir}/processed.mcap')])"
    );
    Ok(ExitCode::SUCCESS)
}

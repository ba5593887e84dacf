//! `scanrig demo`, the demo command of the README, end to end in a scratch folder: it records the
//! virtual rig, calibrates from the recording, processes it with that calibration, and the
//! results are measured against the simulator's ground truth.

use std::process::Command;

use scanrig_cli::demo::accuracy::calibration_errors;
use scanrig_core::rig::{Calibration, Section};

#[test]
fn the_demo_records_calibrates_and_processes_the_virtual_rig() {
    let cwd = tempfile::tempdir().unwrap();
    let dir = cwd.path().join("recordings/demo");
    // Outputs already in the folder are replaced, not refused (process itself never overwrites).
    std::fs::create_dir_all(dir.join("ply")).unwrap();
    std::fs::write(dir.join("processed.mcap"), b"an older demo's output").unwrap();
    std::fs::write(dir.join("ply/sweep_0099.ply"), b"stale").unwrap();

    let out = Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .arg("demo")
        .current_dir(cwd.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for expected in [
        "scan period measured",
        "calibrated from the recording",
        "processed",
        "accuracy against the virtual rig's ground truth",
        "open it:",
    ] {
        assert!(
            text.contains(expected),
            "{expected:?} missing from:\n{text}"
        );
    }
    assert!(
        !dir.join("ply/sweep_0099.ply").exists(),
        "stale outputs removed"
    );

    let info = scanrig_log::info(&dir.join("raw.mcap")).unwrap();
    assert!(info.complete && info.drops.is_empty());
    let truth = Calibration::load(&dir.join("ground_truth.toml")).unwrap();
    let true_rig = scanrig_sim::rig::TrueRig {
        camera_clock_offset_s: scanrig_cli::demo::CAMERA_CLOCK_OFFSET_S,
        ..scanrig_sim::rig::TrueRig::default()
    };
    assert_eq!(truth, true_rig.calibration());

    // The calibration the demo made and processed with: estimated from the recording,
    // close to the truth. fx, fy within 0.2 %. The principal point known to 0.5 px (1σ) and
    // within three of its σ of the truth: its σ from the demo's eight views is 0.3–0.4 px,
    // so a fixed 0.5 px would be a bound of 1.5σ. T_cam←rig within 0.25° and 5 mm: 0.03–0.11°
    // in a dozen runs, once 0.21° (docs/validation.md, "The demo").
    let calibrated = Calibration::load(&dir.join("calibration.toml")).unwrap();
    assert!(calibrated.estimation.contains_key(&Section::CameraFromRig));
    let e = calibration_errors(&calibrated, &truth);
    eprintln!("demo calibration errors: {e:?}");
    let context = || {
        let extrinsics = &calibrated.estimation[&Section::CameraFromRig];
        format!(
            "{e:?}\n{text}\n{}: {:?}",
            extrinsics.notes, extrinsics.std_dev
        )
    };
    assert!(
        e.fx_percent.abs() < 0.2 && e.fy_percent.abs() < 0.2,
        "{}",
        context()
    );
    let camera_std_dev = &calibrated.estimation[&Section::Camera].std_dev;
    for (error_px, name) in [(e.cx_px, "cx"), (e.cy_px, "cy")] {
        let sigma_px = camera_std_dev[name];
        assert!(sigma_px < 0.5, "{name}: σ {sigma_px} px; {}", context());
        assert!(
            error_px.abs() < 3.0 * sigma_px,
            "{name}: {error_px} px off, σ {sigma_px} px; {}",
            context()
        );
    }
    assert!(
        e.rotation_deg < 0.25 && e.translation_mm < 5.0,
        "{}",
        context()
    );
    // The camera's 12 ms of clock offset nobody told the recorder about, found from the
    // board carried to and fro within three of its σ (≈ 0.4 ms in release builds, up to the
    // 2 ms above which it is refused in loaded debug builds) — or, where the machine cannot
    // render the gliding board at a usable rate (a loaded debug build has managed under
    // 6 fps), refused with the reason, never estimated wrong.
    if text.contains("camera-laser time offset from the board carried to and fro") {
        let sigma_ms =
            1e3 * calibrated.estimation[&Section::CameraFromRig].std_dev["time_offset_s"];
        assert!(sigma_ms <= 2.0, "σ {sigma_ms} ms");
        assert!(
            e.time_offset_ms.abs() < 3.0 * sigma_ms,
            "{e:?}; σ {sigma_ms} ms"
        );
    } else {
        assert!(
            text.contains("camera-laser time offset not estimated: the board"),
            "{text}"
        );
        assert_eq!(calibrated.camera.time_offset_s, 0.0);
        eprintln!("the demo did not estimate the time offset here: {text}");
    }
    // The scanner's mechanics from the two nodding sessions of a room's corner: dx, dz within
    // 3 mm, gain within 0.5 %, zero within 0.2°, lag within 5 ms.
    assert!(calibrated.estimation.contains_key(&Section::Scanner));
    assert!(e.dx_mm.abs() < 3.0 && e.dz_mm.abs() < 3.0, "{e:?}");
    assert!(e.servo_gain_percent.abs() < 0.5, "{e:?}");
    assert!(e.servo_zero_deg.abs() < 0.2, "{e:?}");
    assert!(e.servo_lag_ms.abs() < 5.0, "{e:?}");
    for session in ["scanner_30dps.mcap", "scanner_60dps.mcap"] {
        assert!(scanrig_log::info(&dir.join(session)).unwrap().complete);
    }

    let processed = scanrig_log::info(&dir.join("processed.mcap")).unwrap();
    assert!(processed.complete);
    for topic in ["/sweep/points", "/camera/depth", "/camera/image_rect"] {
        assert!(
            processed
                .topics
                .iter()
                .any(|t| t.topic == topic && t.count > 5),
            "{topic} in {:?}",
            processed.topics
        );
    }
    assert!(dir.join("scan.rrd").exists() || !cfg!(feature = "rerun"));
}

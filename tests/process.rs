//! `scanrig process` end to end on a recording of the virtual rig: what it writes opens in
//! independent tools (rosbags, mcap, Open3D, rerun), reprocessing with another calibration
//! changes the results and their provenance, and bad requests fail cleanly without touching
//! the raw recording.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::{assert_keys, json_of, python, run_python_tool, scanrig, shared_fixture_dir};
use scanrig_core::contract::processed_topics as topics;
use scanrig_core::contract::topics as topics_raw;
use scanrig_core::rig::{Calibration, Section};
use scanrig_log::msg::sensor_msgs::{CompressedImage, Image};
use serde_json::Value;

/// One demo run (record + process) shared by the tests of this binary.
struct Demo {
    _dir: tempfile::TempDir,
    dir: PathBuf,
    report: scanrig_cli::demo::DemoReport,
}

fn demo() -> &'static Demo {
    static DEMO: OnceLock<Demo> = OnceLock::new();
    DEMO.get_or_init(|| {
        let tmp = shared_fixture_dir();
        let dir = tmp.path().join("demo");
        let report = scanrig_cli::demo::run(&dir).expect("the demo runs");
        Demo {
            _dir: tmp,
            dir,
            report,
        }
    })
}

fn sha256(path: &Path) -> String {
    scanrig::jobs::process::HashedFile::read(path)
        .expect("readable")
        .sha256
}

fn summary(python: &Path, dir: &Path) -> Value {
    let out = run_python_tool(python, "check_processed.py", &[dir]);
    serde_json::from_str(&out).expect("check_processed.py prints JSON")
}

/// `scanrig process RAW -c CALIBRATION -o OUT_DIR --json`, which must succeed: its report,
/// with the keys of `ProcessReport`.
fn process_json(raw: &Path, calibration: &Path, out_dir: &Path) -> Value {
    let out = scanrig(&[
        "process",
        raw.to_str().unwrap(),
        "-c",
        calibration.to_str().unwrap(),
        "-o",
        out_dir.to_str().unwrap(),
        "--json",
    ]);
    let json = json_of(&out);
    assert_keys(
        &json,
        &[
            "outputs",
            "sweeps",
            "points",
            "colour",
            "counts",
            "frames_used",
            "period_s",
            "clock",
            "projection",
            "intrinsics",
            "calibration_sha256",
            "first_scan_ns",
            "input_bytes",
            "elapsed_s",
            "stages",
        ],
    );
    let stages = ["hash", "first_pass", "read", "build", "fuse", "write"];
    assert_keys(&json["stages"], &stages);
    for stage in stages {
        let busy_s = json["stages"][stage].as_f64().unwrap();
        assert!(busy_s > 0.0, "{stage}: {busy_s} s");
    }
    json
}

/// Every message of `topic` in `path`.
fn messages<T: scanrig_log::msg::RosMessage>(path: &Path, topic: &str) -> Vec<T> {
    scanrig_log::LogReader::open(&[path])
        .expect("readable")
        .read_topic::<T>(topic)
        .expect("decodes")
        .into_iter()
        .map(|(_, m)| m)
        .collect()
}

/// Sweep `index` of `dir`'s processed.mcap.
fn processed_sweep(dir: &Path, index: usize) -> scanrig::export::pointcloud2::DecodedCloud {
    let reader = scanrig_log::LogReader::open(&[dir.join("processed.mcap")]).unwrap();
    let (_, msg) = reader
        .read_topic::<scanrig_log::msg::sensor_msgs::PointCloud2>("/sweep/points")
        .unwrap()
        .into_iter()
        .nth(index)
        .expect("the sweep");
    scanrig::export::pointcloud2::from_point_cloud2(&msg).unwrap()
}

#[test]
fn processed_outputs_open_in_independent_tools() {
    let demo = demo();
    let report = &demo.report.processing;
    assert!(report.sweeps >= 4, "{report:?}");
    let Some(python) = python() else { return };
    let s = summary(&python, &demo.dir);
    let topics = &s["topics"];
    assert_eq!(
        topics["/sweep/points"]["type"],
        "sensor_msgs/msg/PointCloud2"
    );
    assert_eq!(topics["/sweep/points"]["count"], report.sweeps);
    assert_eq!(topics["/tf_static"]["type"], "tf2_msgs/msg/TFMessage");
    assert_eq!(
        s["tf_static"][0],
        serde_json::json!(["rig", "camera_optical"])
    );
    assert!(
        s["tf"].as_u64().unwrap() > 50 * report.sweeps as u64,
        "a /tf per scan"
    );

    // Every sweep: the returns numpy unpacks from the field table are the ones scanrig
    // counted, and Open3D reads the same returns from the PLY and the full grid from the PCD.
    let points = s["points"].as_array().unwrap();
    let returns: u64 = points.iter().map(|p| p["returns"].as_u64().unwrap()).sum();
    assert_eq!(returns, report.points as u64);
    for p in points {
        assert_eq!(p["frame_id"], "rig");
        let names: Vec<&str> = p["fields"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f[0].as_str().unwrap())
            .collect();
        assert_eq!(&names[..3], ["x", "y", "z"]);
        assert!(names.contains(&"ring") && names.contains(&"t"), "{names:?}");
    }
    // Fused: colours where the camera saw the point (none black: black means "no colour"),
    // one rectified image, its camera and a depth map per sweep.
    let coloured: u64 = points.iter().map(|p| p["coloured"].as_u64().unwrap()).sum();
    assert_eq!(coloured, report.colour.coloured as u64);
    assert!(report.coloured_fraction() > 0.1, "{:?}", report.colour);
    assert_eq!(report.frames_used, report.sweeps);
    for topic in ["/camera/depth", "/camera/image_rect", "/camera/camera_info"] {
        assert_eq!(topics[topic]["count"], report.sweeps, "{topic}");
    }
    for image in s["images"].as_array().unwrap() {
        assert_eq!(image["encoding"], "rgb8");
        assert_eq!(
            (image["width"].as_u64(), image["height"].as_u64()),
            (Some(752), Some(480))
        );
    }
    for info in s["camera_info"].as_array().unwrap() {
        assert!(
            info["d"]
                .as_array()
                .unwrap()
                .iter()
                .all(|d| d.as_f64() == Some(0.0)),
            "rectified: {info}"
        );
    }
    // Every full sweep meshes into a dense map (a sweep cut by the recording's end may hold
    // too few scans to mesh), all in the scene's depth range.
    let maps = s["depth"].as_array().unwrap();
    let dense = maps
        .iter()
        .filter(|d| d["known"].as_u64().unwrap() > 10_000)
        .count();
    assert!(dense + 1 >= maps.len(), "{maps:?}");
    for depth in maps.iter().filter(|d| d["known"].as_u64().unwrap() > 0) {
        let (lo, hi) = (
            depth["min_m"].as_f64().unwrap(),
            depth["max_m"].as_f64().unwrap(),
        );
        assert!(lo > 0.3 && hi < 15.0, "depth range {lo}..{hi} m");
    }
    let ply = s["ply"].as_object().unwrap();
    let pcd = s["pcd"].as_object().unwrap();
    assert_eq!(ply.len(), report.sweeps);
    assert_eq!(pcd.len(), report.sweeps);
    for (p, (name, file)) in points.iter().zip(ply) {
        assert_eq!(file["points"], p["returns"], "{name}");
        assert_eq!(file["colours"], true, "{name}");
    }
    for (p, (name, file)) in points.iter().zip(pcd) {
        let cells = p["height"].as_u64().unwrap() * p["width"].as_u64().unwrap();
        assert_eq!(file["cells"].as_u64().unwrap(), cells, "{name}");
        assert_eq!(file["returns"], p["returns"], "{name}");
    }

    // Provenance names the exact input and calibration by content.
    let provenance = &s["provenance"];
    assert_eq!(
        provenance["calibration_sha256"].as_str().unwrap(),
        sha256(&demo.report.calibration)
    );
    let inputs: Value = serde_json::from_str(provenance["inputs"].as_str().unwrap()).unwrap();
    assert_eq!(
        inputs[0]["sha256"].as_str().unwrap(),
        sha256(&demo.report.raw)
    );
    assert_eq!(provenance["tool_version"], env!("CARGO_PKG_VERSION"));

    // rerun's own CLI accepts the recording.
    if let Some(rrd) = &report.outputs.rrd {
        run_python_tool(&python, "check_rrd.py", &[rrd]);
    }
}

#[test]
fn reprocessing_with_another_calibration_changes_outputs_and_provenance() {
    let demo = demo();
    let work = tempfile::tempdir().expect("temp dir");
    let mut other = Calibration::load(&demo.report.calibration).expect("truth");
    other.scanner.dx_m += 0.02;
    other.camera_from_rig.translation_m[0] += 0.05;
    // A camera latency, not a whole number of frame periods.
    other.camera.time_offset_s = 0.0123;
    let other_path = work.path().join("other.toml");
    other.save(&other_path).expect("saved");
    let raw_before = sha256(&demo.report.raw);
    let out_dir = work.path().join("again");
    let report = process_json(&demo.report.raw, &other_path, &out_dir);
    assert_eq!(report["calibration_sha256"], sha256(&other_path));
    assert_ne!(
        report["calibration_sha256"],
        demo.report.processing.calibration_sha256
    );
    assert_eq!(
        sha256(&demo.report.raw),
        raw_before,
        "the raw file is never written"
    );

    // The same sweeps, moved by the new mechanics.
    let (a, b) = (processed_sweep(&demo.dir, 1), processed_sweep(&out_dir, 1));
    assert_eq!((a.height, a.width), (b.height, b.width));
    let moved: Vec<f64> = a
        .points_m
        .iter()
        .zip(&b.points_m)
        .filter(|(p, q)| p[0].is_finite() && q[0].is_finite())
        .map(|(p, q)| f64::from(q[0] - p[0]))
        .collect();
    let mean = moved.iter().sum::<f64>() / moved.len() as f64;
    // dx moves points along the beam's laser-frame x; in the rig that is ≈ +x·cos φ.
    assert!(
        (0.015..0.021).contains(&mean),
        "mean x shift {mean} for +20 mm dx"
    );
    // Frames are taken at their stamp minus the calibrated offset: each sweep's image is a
    // recorded frame, stamped on the host base its calibration's offset before its recorded
    // stamp (the demo's own offset, found from the moving board, ≈ 12 ms; then 12.3 ms).
    let recorded: Vec<i64> = messages::<CompressedImage>(
        &demo.report.raw,
        scanrig_core::contract::topics::CAMERA_COMPRESSED,
    )
    .iter()
    .map(|m| m.header.stamp.as_nanos())
    .collect();
    let on_host = |c: &Calibration| -> std::collections::BTreeSet<i64> {
        recorded.iter().map(|&t| c.camera.host_ns(t)).collect()
    };
    let image_stamps = |path: &Path| -> Vec<i64> {
        messages::<Image>(path, topics::IMAGE_RECT)
            .iter()
            .map(|m| m.header.stamp.as_nanos())
            .collect()
    };
    let demo_calibration = Calibration::load(&demo.report.calibration).expect("the demo's");
    let before = image_stamps(&demo.report.processing.outputs.processed);
    let after = image_stamps(&out_dir.join("processed.mcap"));
    assert!(!before.is_empty() && before.len() == after.len());
    let (demo_host, other_host) = (on_host(&demo_calibration), on_host(&other));
    assert!(before.iter().all(|t| demo_host.contains(t)), "{before:?}");
    for t in &after {
        assert!(other_host.contains(t), "{t} + 12.3 ms not recorded");
        assert!(!recorded.contains(t), "{t}: the recorded stamp itself");
    }
    if let Some(python) = python() {
        let s = summary(&python, &out_dir);
        assert_eq!(
            s["provenance"]["calibration_sha256"].as_str().unwrap(),
            sha256(&other_path)
        );
        assert_eq!(
            s["provenance"]["calibration"].as_str().unwrap(),
            other_path.to_str().unwrap()
        );
    }
}

/// A calibration holding only the paper's eq. 4–5 camera model (fitted to the demo
/// calibration's own projections of a grid of rig points, no estimated T_cam←rig) is
/// processed through that model, says so, and colours the points as the full model does,
/// within the paper model's few pixels.
#[test]
fn a_paper_model_calibration_is_processed_through_its_equations() {
    use scanrig_calib::{Correspondence, fit_paper_model};
    use scanrig_core::rig::Section;
    let demo = demo();
    let work = tempfile::tempdir().expect("temp dir");
    let full = Calibration::load(&demo.report.calibration).expect("the demo's calibration");
    let camera = scanrig_core::geometry::RigCamera::from_calibration(&full);
    let pairs: Vec<Correspondence> = (0..9)
        .flat_map(|i| (0..9).flat_map(move |j| (0..5).map(move |k| (i, j, k))))
        .filter_map(|(i, j, k)| {
            let point_m = [
                1.0 + 0.3 * f64::from(i),
                -1.2 + 0.3 * f64::from(j),
                -0.6 + 0.2 * f64::from(k),
            ];
            let pixel = camera.project_into_image(point_m)?;
            Some(Correspondence { point_m, pixel })
        })
        .collect();
    let fit = fit_paper_model(&pairs).expect("the paper model fits");
    let mut paper = full.clone();
    paper.paper_model = Some(fit.model);
    paper.estimation.remove(&Section::CameraFromRig);
    let paper_path = work.path().join("paper.toml");
    paper.save(&paper_path).expect("saved");
    let out_dir = work.path().join("paper");
    let report = process_json(&demo.report.raw, &paper_path, &out_dir);
    let projection = report["projection"].as_str().expect("a projection");
    assert!(
        projection.contains("eq. 4-5") && projection.contains("no rectification"),
        "{projection}"
    );
    // The same points, coloured through the other model: where both colour a point, the
    // colours agree for most (they differ at texture and face edges, by the paper model's
    // pixels of error).
    let (a, b) = (processed_sweep(&demo.dir, 0), processed_sweep(&out_dir, 0));
    let same_points = a.points_m.len() == b.points_m.len()
        && a.points_m
            .iter()
            .zip(&b.points_m)
            .all(|(p, q)| p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(
        same_points,
        "the same scanner mechanics give the same points"
    );
    let (ca, cb) = (a.rgb.expect("colours"), b.rgb.expect("colours"));
    let coloured = |c: &[u8; 3]| *c != [0, 0, 0];
    let both: Vec<(&[u8; 3], &[u8; 3])> = ca
        .iter()
        .zip(&cb)
        .filter(|(p, q)| coloured(p) && coloured(q))
        .collect();
    let only_one = ca
        .iter()
        .zip(&cb)
        .filter(|(p, q)| coloured(p) != coloured(q))
        .count();
    let close = both
        .iter()
        .filter(|(p, q)| {
            p.iter()
                .zip(q.iter())
                .map(|(x, y)| x.abs_diff(*y) as u32)
                .sum::<u32>()
                <= 60
        })
        .count();
    eprintln!(
        "paper model: {} points coloured by both models, {close} alike; {only_one} by one only; \
         fit mean {:.2} px",
        both.len(),
        fit.quality.residuals.mean
    );
    assert!(both.len() > 1000, "{} points coloured by both", both.len());
    assert!(
        close * 10 >= both.len() * 8,
        "{close} of {} alike",
        both.len()
    );
    // The paper model's error moves the image's edges and the occlusion boundaries a little.
    assert!(
        only_one * 100 <= both.len() * 15,
        "{only_one} coloured by one model only"
    );
}

/// `calibrate extrinsics --mcap --board` on the demo's recording of the checkerboard poses:
/// T_cam←rig within 0.2° and 5 mm of the truth, its standard deviations
/// reported, the board's sides found where the scene's board has them (30 mm of margin
/// beyond the squares, less what a beam's footprint takes), and the camera–laser time
/// offset found from the board carried to and fro after the still poses. With
/// --ignore-board-sides, point-to-plane alone, and still within the targets.
#[test]
fn the_cli_calibrates_the_extrinsics_from_the_recorded_board_poses() {
    let demo = demo();
    let work = tempfile::tempdir().expect("temp dir");
    let truth = Calibration::load(&demo.dir.join("ground_truth.toml")).expect("the truth");
    let calibrate = |name: &str, extra: &[&str]| {
        // Updating the demo's calibration: its intrinsics, and its scanner mechanics, which
        // place the laser's board points (from the nominal mechanics the result is 1.4° and
        // 13 mm off).
        let out_path = work.path().join(name);
        std::fs::copy(&demo.report.calibration, &out_path).expect("copied");
        let mut args = vec![
            "calibrate",
            "extrinsics",
            "--mcap",
            demo.report.raw.to_str().unwrap(),
            "--board",
            "8x6",
            "--square",
            "0.06",
            "-o",
            out_path.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        let json = json_of(&scanrig(&args));
        assert_keys(
            &json,
            &[
                "model",
                "method",
                "rotation_xyzw",
                "translation_m",
                "rotation_std_dev_deg",
                "translation_std_dev_m",
                "std_dev",
                "rms_m",
                "mean_m",
                "max_m",
                "poses",
                "points_per_pose",
                "board_sides",
                "intrinsics",
                "frames_looked",
                "frames_with_board",
                "time_offset",
                "intrinsics_from",
            ],
        );
        // The time offset from the board carried to and fro after the still poses: within
        // three of its σ of the truth (σ ≈ 0.4 ms in release builds, up to the 2 ms above
        // which it is refused where a loaded debug build renders the glide sparsely), or,
        // where the machine could not render the gliding board
        // at a usable rate, refused with the reason and the file's offset kept (the frames
        // too sparse to follow the glide, or too few of them to show the offset) — never
        // estimated wrong.
        let offset = &json["time_offset"];
        let offset_s = offset["time_offset_s"].as_f64().expect("an offset");
        let written = Calibration::load(&out_path).expect("written");
        let table = &written.estimation[&Section::CameraFromRig].std_dev;
        if offset["estimated"] == true {
            assert_keys(
                offset,
                &[
                    "estimated",
                    "time_offset_s",
                    "correction_s",
                    "time_offset_std_dev_s",
                    "returns",
                    "frame_intervals",
                    "note",
                ],
            );
            let sigma_s = offset["time_offset_std_dev_s"].as_f64().expect("a σ");
            assert!(sigma_s <= 0.002, "{json}");
            assert!(
                (offset_s - truth.camera.time_offset_s).abs() < 3.0 * sigma_s,
                "{json}"
            );
            // Its σ is in the file's estimation table, as in the JSON.
            assert_eq!(
                table.get("time_offset_s").copied(),
                offset["time_offset_std_dev_s"].as_f64(),
                "{table:?}"
            );
        } else {
            assert_keys(offset, &["estimated", "time_offset_s", "note"]);
            let note = offset["note"].as_str().unwrap_or_default();
            assert!(
                note.contains("does not show")
                    || note.contains("seen by the laser in")
                    || note.contains("followed moving in"),
                "{json}"
            );
            let before = Calibration::load(&demo.report.calibration).expect("the demo's");
            assert_eq!(offset_s, before.camera.time_offset_s);
            assert!(!table.contains_key("time_offset_s"), "{table:?}");
            eprintln!("time offset not estimated here: {note}");
        }
        assert!(
            json["poses"].as_array().is_some_and(|p| p.len() >= 8),
            "{json}"
        );
        let (rotation_deg, translation_mm) =
            common::transform_error(&written.camera_from_rig, &truth.camera_from_rig);
        eprintln!(
            "target extrinsics from the demo recording ({}): {} poses, rotation \
             {rotation_deg:.3}°, translation {translation_mm:.1} mm off the truth; σ {} / {}; \
             sides {}",
            json["method"],
            json["poses"].as_array().map_or(0, Vec::len),
            json["rotation_std_dev_deg"],
            json["translation_std_dev_m"],
            json["board_sides"]
        );
        assert!(rotation_deg < 0.2 && translation_mm < 5.0);
        json
    };
    let sides = calibrate("sides.toml", &[]);
    assert_eq!(sides["method"], "target-planes+sides+lm");
    let offset_m = sides["board_sides"]["offset_m"]
        .as_f64()
        .expect("an offset");
    assert!((0.015..0.032).contains(&offset_m), "{offset_m}");
    let crossings = sides["board_sides"]["crossings_per_pose"]
        .as_array()
        .expect("crossings per pose");
    assert!(crossings.iter().filter(|n| n.as_u64() >= Some(20)).count() >= 8);
    let planes = calibrate("planes.toml", &["--ignore-board-sides"]);
    assert_eq!(planes["method"], "target-planes+lm");
    assert!(planes["board_sides"].is_null());
    assert!(planes["intrinsics"].is_null());
    // Refining the intrinsics too: written into [camera] with their own estimation table,
    // and still near the truth (the poses' boards sit near the image's centre, so the
    // principal point is the loosest of them).
    let joint = calibrate("joint.toml", &["--refine-intrinsics"]);
    assert_eq!(joint["method"], "target-planes+sides+intrinsics+lm");
    let written = Calibration::load(&work.path().join("joint.toml")).expect("written");
    let camera = &written.camera;
    assert_eq!(camera.fx, joint["intrinsics"]["fx"].as_f64().expect("fx"));
    let table = &written.estimation[&Section::Camera];
    // Near the truth: the focal lengths within 0.3 %, the principal point within 2 px. Not
    // within their reported σ: on the demo recording the joint fit moves fx and fy 0.2 % low
    // (587.0 ± 0.15 against 588.2; the same from the true calibration, with or without the
    // sides), a discrepancy between laser and camera common to every pose that the
    // jackknife over poses cannot see — see the calibration guide (`docs/calibration.md`).
    for (name, fitted, true_value, tolerance) in [
        ("fx", camera.fx, truth.camera.fx, 0.003 * truth.camera.fx),
        ("fy", camera.fy, truth.camera.fy, 0.003 * truth.camera.fy),
        ("cx", camera.cx, truth.camera.cx, 2.0),
        ("cy", camera.cy, truth.camera.cy, 2.0),
    ] {
        let sigma = table.std_dev[name];
        eprintln!(
            "joint intrinsics: {name} {fitted:.2} ± {sigma:.2}, truth {true_value:.2} (error {:.1} σ)",
            (fitted - true_value) / sigma
        );
        assert!(sigma > 0.0, "{name}: σ {sigma}");
        assert!(
            (fitted - true_value).abs() < tolerance,
            "{name} {fitted} ± {sigma}, truth {true_value}: {camera:?}"
        );
    }
    assert_eq!(table.method, "target-planes+sides+intrinsics+lm");
    assert!(table.residuals.rms < 0.2, "{table:?}");
}

#[test]
fn bad_requests_fail_with_a_clear_message_and_leave_everything_in_place() {
    let demo = demo();
    let raw = demo.report.raw.to_str().unwrap();
    let calibration = demo.report.calibration.to_str().unwrap();
    let work = tempfile::tempdir().expect("temp dir");
    let raw_before = sha256(&demo.report.raw);
    let processed_before = sha256(&demo.report.processing.outputs.processed);

    let fails = |args: &[&str], needle: &str| {
        let out = scanrig(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    };
    // Results already there are never overwritten.
    fails(
        &[
            "process",
            raw,
            "-c",
            calibration,
            "-o",
            demo.dir.to_str().unwrap(),
        ],
        "processed.mcap: exists",
    );
    // A missing calibration is named.
    let missing = work.path().join("absent.toml");
    fails(
        &[
            "process",
            raw,
            "-c",
            missing.to_str().unwrap(),
            "-o",
            work.path().join("a").to_str().unwrap(),
        ],
        "absent.toml",
    );
    // A time range with no sweep says where the sweeps are.
    fails(
        &[
            "process",
            raw,
            "-c",
            calibration,
            "-o",
            work.path().join("b").to_str().unwrap(),
            "--start",
            "1000",
        ],
        "no sweep starts in that range",
    );
    // Not a recording.
    fails(
        &[
            "process",
            calibration,
            "-c",
            calibration,
            "-o",
            work.path().join("c").to_str().unwrap(),
        ],
        "calibration.toml",
    );
    assert_eq!(sha256(&demo.report.raw), raw_before);
    assert_eq!(
        sha256(&demo.report.processing.outputs.processed),
        processed_before
    );
}

#[test]
fn a_time_range_keeps_only_the_sweeps_that_start_inside_it() {
    let demo = demo();
    let work = tempfile::tempdir().expect("temp dir");
    let mut options = scanrig::jobs::process::ProcessOptions::new(
        vec![demo.report.raw.clone()],
        demo.report.calibration.clone(),
        work.path().join("range"),
    );
    options.start_s = Some(1.0);
    options.end_s = Some(5.0);
    let report =
        scanrig::jobs::process::process(&options, &scanrig::jobs::Quiet).expect("processes");
    let all = demo.report.processing.sweeps;
    assert!(
        report.sweeps >= 1 && report.sweeps < all,
        "{} of {all} sweeps",
        report.sweeps
    );
    let reader = scanrig_log::LogReader::open(&[&report.outputs.processed]).unwrap();
    let stamps: Vec<i64> = reader
        .read_topic::<scanrig_log::msg::sensor_msgs::PointCloud2>("/sweep/points")
        .unwrap()
        .iter()
        .map(|(_, m)| m.header.stamp.as_nanos())
        .collect();
    assert_eq!(stamps.len(), report.sweeps);
    let first_scan_ns = report.first_scan_ns;
    for t in stamps {
        let s = (t - first_scan_ns) as f64 * 1e-9;
        assert!((1.0..5.0).contains(&s), "a sweep starting at {s} s");
    }
}

/// `calibrate scanner --json` on the demo's two nodding sessions of a room's corner: the keys
/// of its report.
#[test]
fn the_scanner_calibration_reports_its_keys() {
    let demo = demo();
    let work = tempfile::tempdir().expect("temp dir");
    let out_path = work.path().join("scanner.toml");
    let sessions = ["scanner_30dps.mcap", "scanner_60dps.mcap"].map(|s| demo.dir.join(s));
    let json = json_of(&scanrig(&[
        "calibrate",
        "scanner",
        "--floor-level",
        "--walls-plumb",
        "--mcap",
        sessions[0].to_str().unwrap(),
        sessions[1].to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
        "--json",
    ]));
    assert_keys(
        &json,
        &[
            "dx_m",
            "dz_m",
            "servo_zero_rad",
            "servo_gain_rad_per_us",
            "servo_lag_s",
            "servo_deadband_us",
            "rms_m",
            "mean_m",
            "max_m",
            "inlier_rms_m",
            "std_dev",
            "estimated",
            "warnings",
            "planes",
            "speeds_deg_per_s",
            "sweeps",
            "beams",
            "output",
        ],
    );
    let written = Calibration::load(&out_path).expect("written");
    assert_eq!(json["dx_m"].as_f64(), Some(written.scanner.dx_m));
}

/// The messages of `topic` in `path`, their payloads, in log-time order.
fn payloads(path: &Path, topic: &str) -> Vec<Vec<u8>> {
    let reader = scanrig_log::LogReader::open(&[path]).expect("readable");
    reader
        .messages(&scanrig_log::Filter::topics([topic]))
        .map(|m| m.expect("intact").data)
        .collect()
}

#[test]
fn the_streamed_outputs_are_those_of_the_recording_replayed_in_memory() {
    use scanrig::export::{DepthView, SweepCloud, pointcloud2, stored_colours};
    use scanrig::fuse::{Projector, Rectifier, TimedFrame, fuse_sweep};
    use scanrig::jobs::images::{image_filter, recorded_image};
    use scanrig::jobs::process::frames;
    // `process` (the demo's) reads a sweep's scans and frames only when it builds it; the
    // reference keeps every scan in memory (`Replay::prepare`) and fuses each sweep with the
    // frames chosen from all of the recording's.
    let demo = demo();
    let calibration = Calibration::load(&demo.report.calibration).expect("calibration");
    let reader = scanrig_log::LogReader::open(&[&demo.report.raw]).expect("readable");
    let replay = scanrig_sweep::Replay::prepare(
        &reader,
        &calibration,
        &scanrig_sweep::SweepOptions::default(),
    )
    .expect("replays");
    let fuse_options =
        scanrig::jobs::process::ProcessOptions::new(vec![], PathBuf::new(), PathBuf::new()).fuse;
    let images: Vec<_> = reader
        .messages(&image_filter(None))
        .map(|m| {
            let image = recorded_image(&m.expect("intact")).expect("an image");
            (calibration.camera.host_ns(image.stamp_ns()), image)
        })
        .collect();
    let at_ns: Vec<i64> = images.iter().map(|(t, _)| *t).collect();
    let chosen = frames::select(
        &at_ns,
        replay.spans(),
        fuse_options.frame_policy,
        fuse_options.max_frame_gap_ns,
    );
    let projector = Projector::from_calibration(&calibration);
    let Projector::Camera(camera) = &projector else {
        panic!("the demo calibrates a pinhole camera");
    };
    let rectifier = Rectifier::new(&camera.model).expect("a rectifier");

    let processed = demo.dir.join("processed.mcap");
    let points = payloads(&processed, topics::POINTS);
    let depths = payloads(&processed, topics::DEPTH);
    let rectified = payloads(&processed, topics::IMAGE_RECT);
    let sweeps: Vec<_> = (0..replay.spans().len())
        .filter_map(|i| replay.build(i).map(|sweep| (i, sweep)))
        .collect();
    assert_eq!(points.len(), sweeps.len(), "one cloud per sweep");
    let mut depth_at = 0;
    for ((i, sweep), written) in sweeps.into_iter().zip(&points) {
        let decoded: Vec<(i64, image::RgbImage)> = chosen[i]
            .iter()
            .map(|&k| (images[k].0, images[k].1.to_rgb().expect("decodes")))
            .collect();
        let timed = TimedFrame::all(&decoded);
        let fusion = fuse_sweep(&sweep.cloud, &timed, &projector, &fuse_options).expect("fuses");
        let colours = stored_colours(&fusion.colours);
        let cloud = SweepCloud::new(&sweep.cloud, Some(&colours)).expect("a cloud");
        let expected = pointcloud2::to_point_cloud2(&cloud).expect("encodes");
        assert!(
            scanrig_log::msg::encode(&expected).expect("encodes") == *written,
            "sweep {i}: the written cloud differs from the in-memory replay's"
        );
        let middle = fusion.frames.per_row[sweep.cloud.rows() / 2];
        if let Some(k) = middle {
            let (stamp_ns, raw) = &decoded[k];
            let view = DepthView::new(
                fusion.depth.width,
                fusion.depth.height,
                &fusion.depth.depth_m,
            )
            .expect("a depth view");
            let depth = scanrig_log::msg::encode(&view.to_image_msg(*stamp_ns)).expect("encodes");
            assert!(
                depth == depths[depth_at],
                "sweep {i}: the depth map differs"
            );
            let rect = rectifier.rectify(raw).expect("rectifies");
            assert!(
                rect.as_raw()[..]
                    == rectified[depth_at][rectified[depth_at].len() - rect.as_raw().len()..],
                "sweep {i}: the rectified image differs"
            );
            depth_at += 1;
        }
    }
    assert_eq!(depth_at, depths.len(), "one depth map per coloured sweep");
    assert!(depth_at > points.len() / 2, "most sweeps have a frame");
}

/// `report`'s sweeps and processed messages are the demo's own `process`'s; `who` made them.
fn assert_wrote_what_the_demo_wrote(report: &scanrig::jobs::process::ProcessReport, who: &str) {
    let demo = demo();
    assert_eq!(report.sweeps, demo.report.processing.sweeps, "{who}");
    for topic in [topics::POINTS, topics::DEPTH, topics::IMAGE_RECT] {
        assert!(
            payloads(&report.outputs.processed, topic)
                == payloads(&demo.dir.join("processed.mcap"), topic),
            "{topic}: {who} wrote other messages"
        );
    }
}

#[test]
fn one_worker_writes_what_the_demo_wrote_on_all_cores() {
    // Sweeps are built as tasks of their own and written in order; a pool of one worker
    // (the reader and writer on threads of their own) must make the same file, not stall.
    let demo = demo();
    let out = tempfile::tempdir().expect("temp dir");
    let options = scanrig::jobs::process::ProcessOptions::new(
        vec![demo.report.raw.clone()],
        demo.report.calibration.clone(),
        out.path().join("out"),
    );
    let one_worker = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool");
    let report = one_worker
        .install(|| scanrig::jobs::process::process(&options, &scanrig::jobs::Quiet))
        .expect("processes");
    assert_wrote_what_the_demo_wrote(&report, "one worker");
}

#[test]
fn a_recording_without_its_image_stamps_record_processes_the_same() {
    // The first pass takes the frames' stamps from the recorder's image-stamps record and
    // reads no image; a copy without the record (written by the `mcap` crate, images and
    // scans mixed in its chunks) makes it read every image's header instead.
    let demo = demo();
    let bytes = std::fs::read(&demo.report.raw).expect("readable");
    let dir = tempfile::tempdir().expect("temp dir");
    let copy = dir.path().join("without_stamps.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&copy).expect("creatable"));
    let mut writer = mcap::Writer::new(file).expect("a writer");
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        writer.write(&message.expect("intact")).expect("writes");
    }
    let reader = scanrig_log::LogReader::open(&[&demo.report.raw]).expect("readable");
    for record in reader.metadata().expect("metadata") {
        if record.name != scanrig_log::image_stamps::RECORD {
            writer.write_metadata(&record).expect("writes");
        }
    }
    writer.finish().expect("finishes");
    drop(writer);

    let image_topics = [
        topics_raw::CAMERA_RAW.to_owned(),
        topics_raw::CAMERA_COMPRESSED.to_owned(),
    ];
    let everything = scanrig_log::Filter::default();
    let stamps = reader
        .image_stamps(&image_topics, &everything)
        .expect("readable");
    let from_images: Vec<(u64, i64)> = reader
        .messages(&scanrig::jobs::images::image_filter(None))
        .map(|m| {
            let m = m.expect("intact");
            let stamp = scanrig::jobs::images::recorded_image_stamp_ns(&m.view());
            (m.log_time_ns, stamp.expect("an image"))
        })
        .collect();
    assert!(from_images.len() > 100);
    assert_eq!(
        stamps,
        Some(from_images),
        "the record holds every image's stamp"
    );
    let copied = scanrig_log::LogReader::open(&[&copy]).expect("readable");
    assert_eq!(
        copied
            .image_stamps(&image_topics, &everything)
            .expect("readable"),
        None
    );

    let options = scanrig::jobs::process::ProcessOptions::new(
        vec![copy],
        demo.report.calibration.clone(),
        dir.path().join("out"),
    );
    let report =
        scanrig::jobs::process::process(&options, &scanrig::jobs::Quiet).expect("processes");
    assert_wrote_what_the_demo_wrote(&report, "the copy without the record");
}

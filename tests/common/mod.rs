//! Shared helpers of the integration tests: sample messages of every type, recordings made
//! of them, the `scanrig` binary, and the independent Python readers.
#![allow(dead_code)] // each test binary uses a different subset

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Output, Stdio};

use scanrig_log::msg::builtin_interfaces::Time;
use scanrig_log::msg::geometry_msgs::{Quaternion, Transform, TransformStamped, Vector3};
use scanrig_log::msg::scanrig_msgs::{
    ClockSample, ScipFrame, ServoCommand, ServoState, SweepEvent,
};
use scanrig_log::msg::sensor_msgs::{
    CameraInfo, CompressedImage, Image, JointState, LaserScan, PointCloud2, PointField,
    RegionOfInterest,
};
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::msg::tf2_msgs::TfMessage;
use scanrig_log::{LogWriter, MessageTimes, WriterOptions};
use serde::Serialize;

/// A recording start time on the host base: 2026-12-14T09:00:00Z.
pub const T0_NS: u64 = 1_797_238_800_000_000_000;

/// One value of every message type, with distinctive field values (no NaN: JSON cannot
/// carry it to the Python checks).
pub struct Samples {
    pub time: Time,
    pub header: Header,
    pub vector3: Vector3,
    pub quaternion: Quaternion,
    pub transform: Transform,
    pub transform_stamped: TransformStamped,
    pub tf: TfMessage,
    pub scan: LaserScan,
    pub image: Image,
    pub compressed: CompressedImage,
    pub roi: RegionOfInterest,
    pub camera_info: CameraInfo,
    pub point_field: PointField,
    pub cloud: PointCloud2,
    pub joints: JointState,
    pub scip: ScipFrame,
    pub clock: ClockSample,
    pub servo_command: ServoCommand,
    pub servo_state: ServoState,
    pub sweep: SweepEvent,
}

pub fn header(seconds: i32, frame: &str) -> Header {
    Header {
        stamp: Time {
            sec: seconds,
            nanosec: 123_456_789,
        },
        frame_id: frame.into(),
    }
}

pub fn samples() -> Samples {
    let transform = Transform {
        translation: Vector3 {
            x: 0.09,
            y: -0.25,
            z: 0.02,
        },
        rotation: Quaternion {
            x: 0.0,
            y: 0.258_819_045_102_520_8,
            z: 0.0,
            w: 0.965_925_826_289_068_3,
        },
    };
    let transform_stamped = TransformStamped {
        header: header(1_797_238_801, "rig"),
        child_frame_id: "laser".into(),
        transform,
    };
    let roi = RegionOfInterest {
        x_offset: 1,
        y_offset: 2,
        height: 3,
        width: 4,
        do_rectify: true,
    };
    let fields = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, n)| PointField {
            name: (*n).into(),
            offset: 4 * i as u32,
            datatype: PointField::FLOAT32,
            count: 1,
        })
        .collect::<Vec<_>>();
    Samples {
        time: Time {
            sec: -2,
            nanosec: 300_000_000,
        },
        header: header(1_797_238_800, "camera_optical"),
        vector3: Vector3 {
            x: 1.5,
            y: -2.25,
            z: 1e-9,
        },
        quaternion: Quaternion {
            x: 0.5,
            y: -0.5,
            z: 0.5,
            w: -0.5,
        },
        transform,
        transform_stamped: transform_stamped.clone(),
        tf: TfMessage {
            transforms: vec![transform_stamped.clone(), transform_stamped],
        },
        scan: LaserScan {
            header: header(1_797_238_802, "laser"),
            angle_min: -2.0862,
            angle_max: 2.0923,
            angle_increment: 0.006_135_923,
            time_increment: 2.44e-5,
            scan_time: 0.025,
            range_min: 0.02,
            range_max: 5.6,
            ranges: (0..682).map(|i| 0.02 + i as f32 * 0.001).collect(),
            intensities: vec![],
        },
        image: Image {
            header: header(1_797_238_803, "camera_optical"),
            height: 3,
            width: 4,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 12,
            data: (0..36).collect(),
        },
        compressed: CompressedImage {
            header: header(1_797_238_804, "camera_optical"),
            format: "png".into(),
            data: vec![0x89, b'P', b'N', b'G', 0, 255],
        },
        roi,
        camera_info: CameraInfo {
            header: header(1_797_238_805, "camera_optical"),
            height: 480,
            width: 752,
            distortion_model: "plumb_bob".into(),
            d: vec![-0.21, 0.08, 0.0007, -0.0004, -0.012],
            k: [585.0, 0.0, 371.3, 0.0, 583.2, 244.9, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [
                585.0, 0.0, 371.3, 0.0, 0.0, 583.2, 244.9, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            binning_x: 1,
            binning_y: 2,
            roi,
        },
        point_field: PointField {
            name: "rgb".into(),
            offset: 16,
            datatype: PointField::FLOAT32,
            count: 1,
        },
        cloud: PointCloud2 {
            header: header(1_797_238_806, "rig"),
            height: 2,
            width: 1,
            fields,
            is_bigendian: false,
            point_step: 12,
            row_step: 12,
            data: (0..24).collect(),
            is_dense: true,
        },
        joints: JointState {
            header: header(1_797_238_807, "rig"),
            name: vec!["tilt".into()],
            position: vec![0.25],
            velocity: vec![-1.0],
            effort: vec![],
        },
        scip: ScipFrame {
            header: header(1_797_238_808, "laser"),
            sequence: 42,
            first_byte_time: Time {
                sec: 1_797_238_807,
                nanosec: 999_000_000,
            },
            wall_time_ns: 1_797_238_808_123_456_789,
            discarded_bytes: 3,
            data: b"MD0044072501000;t1\n00P\n\n".to_vec(),
        },
        clock: ClockSample {
            header: header(1_797_238_809, "laser"),
            send_time: Time {
                sec: 1_797_238_808,
                nanosec: 999_000_000,
            },
            receive_time: Time {
                sec: 1_797_238_809,
                nanosec: 1_000_000,
            },
            device_ms: 16_777_215,
            burst: 7,
            tag: "s0042".into(),
        },
        servo_command: ServoCommand {
            header: header(1_797_238_810, "rig"),
            channel: 5,
            kind: ServoCommand::KIND_TARGET,
            value: 6000,
            angle_rad: 0.125,
        },
        servo_state: ServoState {
            header: header(1_797_238_811, "rig"),
            request_time: Time {
                sec: 1_797_238_810,
                nanosec: 990_000_000,
            },
            channel: 5,
            position_quarter_us: 5876,
            moving: true,
            error_bits: 0x0110,
            angle_rad: -0.054,
        },
        sweep: SweepEvent {
            header: header(1_797_238_812, "rig"),
            event: SweepEvent::EVENT_END,
            mode: SweepEvent::MODE_STEP,
            sweep_index: 9,
            start_angle_rad: -0.5,
            end_angle_rad: 0.5,
            angular_speed_rad_per_s: 0.0,
            scans_per_step: 4,
        },
    }
}

/// A topic per message type and the expected values as JSON, in the order written.
pub struct SampleRecording {
    pub path: PathBuf,
    /// `(topic, type name, value as JSON)`.
    pub expected: Vec<(String, String, serde_json::Value)>,
}

fn put<T: scanrig_log::msg::RosMessage + Serialize>(
    writer: &LogWriter,
    expected: &mut Vec<(String, String, serde_json::Value)>,
    topic: &str,
    log_time_ns: u64,
    msg: &T,
) {
    let channel = writer.add_channel::<T>(topic).unwrap();
    writer
        .write(
            channel,
            MessageTimes {
                log_time_ns,
                publish_time_ns: log_time_ns,
            },
            msg,
        )
        .unwrap();
    expected.push((
        topic.into(),
        T::TYPE_NAME.into(),
        serde_json::to_value(msg).unwrap(),
    ));
}

/// Writes one message of every type, each on its own topic, into `path`.
pub fn write_every_type(path: &Path) -> SampleRecording {
    let s = samples();
    let writer = LogWriter::create(path, WriterOptions::default()).unwrap();
    let mut e = Vec::new();
    let mut t = T0_NS;
    let mut next = || {
        t += 1_000_000;
        t
    };
    put(&writer, &mut e, "/test/time", next(), &s.time);
    put(&writer, &mut e, "/test/header", next(), &s.header);
    put(&writer, &mut e, "/test/vector3", next(), &s.vector3);
    put(&writer, &mut e, "/test/quaternion", next(), &s.quaternion);
    put(&writer, &mut e, "/test/transform", next(), &s.transform);
    put(
        &writer,
        &mut e,
        "/test/transform_stamped",
        next(),
        &s.transform_stamped,
    );
    put(&writer, &mut e, "/tf", next(), &s.tf);
    put(&writer, &mut e, "/urg/scan", next(), &s.scan);
    put(&writer, &mut e, "/camera/image_raw", next(), &s.image);
    put(
        &writer,
        &mut e,
        "/camera/image_raw/compressed",
        next(),
        &s.compressed,
    );
    put(&writer, &mut e, "/test/roi", next(), &s.roi);
    put(
        &writer,
        &mut e,
        "/camera/camera_info",
        next(),
        &s.camera_info,
    );
    put(&writer, &mut e, "/test/point_field", next(), &s.point_field);
    put(&writer, &mut e, "/sweep/points", next(), &s.cloud);
    put(&writer, &mut e, "/servo/joint_states", next(), &s.joints);
    put(&writer, &mut e, "/urg/scip", next(), &s.scip);
    put(&writer, &mut e, "/urg/clock", next(), &s.clock);
    put(&writer, &mut e, "/servo/command", next(), &s.servo_command);
    put(&writer, &mut e, "/servo/state", next(), &s.servo_state);
    put(&writer, &mut e, "/rig/sweep", next(), &s.sweep);
    let mut meta = std::collections::BTreeMap::new();
    meta.insert("note".to_string(), "every type".to_string());
    writer.write_metadata("scanrig.recording", meta).unwrap();
    writer
        .attach(
            "rig.toml",
            "application/toml",
            T0_NS,
            b"[urg]\nport = \"/dev/urg\"\n",
        )
        .unwrap();
    writer.finish().unwrap();
    SampleRecording {
        path: path.to_path_buf(),
        expected: e,
    }
}

/// How far an estimated transform is from the true one: (rotation °, translation mm).
pub fn transform_error(
    fit: &scanrig_core::rig::RigidTransform,
    truth: &scanrig_core::rig::RigidTransform,
) -> (f64, f64) {
    let translation_mm = 1000.0
        * (0..3)
            .map(|k| (fit.translation_m[k] - truth.translation_m[k]).powi(2))
            .sum::<f64>()
            .sqrt();
    let dot: f64 = (0..4)
        .map(|k| fit.rotation_xyzw[k] * truth.rotation_xyzw[k])
        .sum();
    let rotation_deg = (2.0 * dot.abs().clamp(0.0, 1.0).acos()).to_degrees();
    (rotation_deg, translation_mm)
}

/// A folder for what a test binary makes once and keeps in a `static` for all its tests
/// (statics are never dropped, so it outlives the run): named after this process, it is
/// removed by the next test run that makes one (`scanrig_core::scratch`).
pub fn shared_fixture_dir() -> tempfile::TempDir {
    scanrig_core::scratch::scratch_dir(&std::env::temp_dir(), "scanrig-test-").expect("temp dir")
}

/// Runs the `scanrig` binary.
pub fn scanrig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args(args)
        .output()
        .expect("scanrig runs")
}

/// Asserts that `json` is an object whose keys are exactly `expected` (a report's schema).
pub fn assert_keys(json: &serde_json::Value, expected: &[&str]) {
    let keys: std::collections::BTreeSet<&str> = json
        .as_object()
        .unwrap_or_else(|| panic!("not an object: {json}"))
        .keys()
        .map(String::as_str)
        .collect();
    let expected: std::collections::BTreeSet<&str> = expected.iter().copied().collect();
    assert_eq!(keys, expected, "{json}");
}

/// The JSON a `scanrig ... --json` run printed; the run must have succeeded.
pub fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

/// The Python with the independent readers (`rosbags`, `mcap`, `mcap-ros2-support`), from
/// `SCANRIG_PYTHON` (set by `tools/test` and CI). Without it the check is skipped with a
/// message, unless `SCANRIG_REQUIRE_PYTHON=1`, which makes a missing Python a failure.
pub fn python() -> Option<PathBuf> {
    match std::env::var_os("SCANRIG_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None if std::env::var_os("SCANRIG_REQUIRE_PYTHON").is_some_and(|v| v == "1") => {
            panic!("SCANRIG_REQUIRE_PYTHON=1 but SCANRIG_PYTHON is not set")
        }
        None => {
            eprintln!(
                "SKIPPED: independent Python check; run the tests through tools/test \
                 (or set SCANRIG_PYTHON to a Python with rosbags, mcap, mcap-ros2-support)"
            );
            None
        }
    }
}

/// Runs `tools/<script>` with the test Python; panics with its output if it fails.
pub fn run_python_tool(python: &Path, script: &str, args: &[&Path]) -> String {
    let tool = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tools")
        .join(script);
    let out = Command::new(python)
        .arg(&tool)
        .args(args)
        .output()
        .expect("python runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{script} failed\nstdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// Writes the expected values next to the recording for the Python checks.
pub fn write_expected(recording: &SampleRecording) -> PathBuf {
    let path = recording.path.with_extension("expected.json");
    let rows: Vec<serde_json::Value> = recording
        .expected
        .iter()
        .map(|(topic, ty, value)| serde_json::json!({"topic": topic, "type": ty, "value": value}))
        .collect();
    std::fs::write(&path, serde_json::to_vec_pretty(&rows).unwrap()).unwrap();
    path
}

/// A running `scanrig sim --json`, its standard output still open: the whole rig prints its
/// counters there when it stops, and a closed pipe would kill it with SIGPIPE.
pub struct Sim {
    child: Child,
    stdout: BufReader<ChildStdout>,
}

/// `scanrig sim --json ARGS…` started with its runtime folder (`XDG_RUNTIME_DIR`) in
/// `runtime_dir`, and the JSON line it prints when its devices are up.
pub fn start_sim(args: &[&str], runtime_dir: &Path) -> (Sim, serde_json::Value) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_scanrig"))
        .args(["sim", "--json"])
        .args(args)
        .env("XDG_RUNTIME_DIR", runtime_dir)
        .stdout(Stdio::piped())
        .spawn()
        .expect("scanrig sim starts");
    let mut stdout = BufReader::new(child.stdout.take().expect("piped"));
    let mut line = String::new();
    stdout
        .read_line(&mut line)
        .expect("scanrig sim prints its devices");
    let started = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line:?}"));
    (Sim { child, stdout }, started)
}

/// Stops the simulator with SIGTERM, as a user's Ctrl-C or a service manager would, asserts
/// that it exits cleanly, and returns what it printed after its first line.
pub fn stop_cleanly(mut sim: Sim) -> String {
    let signalled = Command::new("kill")
        .args(["-TERM", &sim.child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(signalled.success());
    let mut rest = String::new();
    sim.stdout
        .read_to_string(&mut rest)
        .expect("scanrig sim's output");
    let status = sim.child.wait().expect("the child is waited for");
    assert!(status.success(), "{status}");
    rest
}

use super::*;
use scanrig_devices::camera::encode::Storage;

const BASE: &str = "[urg]\nport = \"/dev/urg\"\n[servo]\nport = \"/dev/maestro\"\n";

/// `text` written to `rig.toml` in a fresh folder, loaded.
fn load(text: &str) -> (tempfile::TempDir, Result<RigConfig, ConfigError>) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rig.toml");
    std::fs::write(&path, text).unwrap();
    let result = RigConfig::load(&path).map(|(config, _)| config);
    (dir, result)
}

#[test]
fn the_example_configs_parse() {
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools");
    for name in ["rig.example.toml", "rig.sim.toml"] {
        if let Err(e) = RigConfig::load(&tools.join(name)) {
            panic!("{e}");
        }
    }
}

/// The example of `docs/formats.md` ("Example rig.toml") is a valid configuration.
#[test]
fn the_documented_example_parses() {
    const DOC: &str = include_str!("../../../../../docs/formats.md");
    let example = &DOC[DOC
        .find("### Example rig.toml")
        .expect("the rig.toml example")..];
    let start = example.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let len = example[start..].find("```").expect("the block's end");
    if let Err(e) = RigConfig::parse(&example[start..start + len]) {
        panic!("docs/formats.md's rig.toml example: {e}");
    }
}

#[test]
fn the_sim_config_records_png_frames_from_the_rigs_socket() {
    let tools = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools");
    let (config, _) = RigConfig::load(&tools.join("rig.sim.toml")).unwrap();
    let Some(CameraSourceConfig::Socket(socket)) = &config.camera.source else {
        panic!("{:?}", config.camera);
    };
    assert!(
        socket.path.ends_with("scanrig-sim/camera.sock"),
        "{socket:?}"
    );
    assert_eq!(config.camera.stored_as(), Storage::Png);
    assert_eq!(config.sweep.mode, SweepMode::Nodding);
    assert_eq!(config.servo.framing(), Framing::Compact);
    assert_eq!(config.output.chunk_compression(), ChunkCompression::Zstd(3));
}

#[test]
fn defaults_fill_what_a_minimal_config_leaves_out() {
    let config = RigConfig::parse(BASE).unwrap();
    assert_eq!(
        config.urg.endpoint,
        Endpoint::Serial {
            path: "/dev/urg".into(),
            baud: 115_200
        }
    );
    assert_eq!(config.servo.protocol, ServoProtocol::Compact);
    assert_eq!(config.servo.device_number, DeviceNumber::DEFAULT);
    assert_eq!(config.sweep, SweepConfig::default());
    assert_eq!(config.camera, CameraConfig::default());
    assert_eq!(config.camera.source, None);
    assert_eq!(config.output, OutputConfig::default());
    assert_eq!(config.output.compression, Compression::Zstd);
}

#[test]
fn each_choice_is_read_into_its_variant() {
    let text =
        BASE.replace(
            "[urg]\nport = \"/dev/urg\"",
            "[urg]\ntcp = \"192.168.0.10:10940\"",
        )
        .replace(
            "[servo]",
            "[servo]\nprotocol = \"pololu\"\ndevice_number = 7",
        ) + "[sweep]\nmode = \"step\"\nstart_deg = -4\nend_deg = 4\nspeed_deg_per_s = 1\n\
           step_deg = 2\nsettle_s = 0.1\nscans_per_step = 2\n\
           [camera]\nsource = \"v4l2\"\npath = \"/dev/video2\"\nwidth = 640\nheight = 480\n\
           fps = 30\nstorage = \"jpeg\"\njpeg_quality = 75\n\
           [output]\ncompression = \"none\"\n";
    let config = RigConfig::parse(&text).unwrap();
    assert_eq!(
        config.urg.endpoint,
        Endpoint::Tcp {
            address: "192.168.0.10:10940".into()
        }
    );
    assert_eq!(
        config.servo.framing(),
        Framing::Pololu {
            device_number: DeviceNumber::new(7).unwrap()
        }
    );
    assert_eq!(config.sweep.mode, SweepMode::Step);
    assert_eq!(
        config.camera.source,
        Some(CameraSourceConfig::V4l2(V4l2Source {
            path: "/dev/video2".into(),
            width: 640,
            height: 480,
            fps: Some(30),
        }))
    );
    assert_eq!(config.camera.stored_as(), Storage::Jpeg { quality: 75 });
    assert_eq!(config.output.chunk_compression(), ChunkCompression::None);
    let folder = format!(
        "{BASE}[camera]\nsource = \"folder\"\npath = \"stills\"\nrate_hz = 2\nstorage = \"raw\"\n"
    );
    assert_eq!(
        RigConfig::parse(&folder).unwrap().camera.source,
        Some(CameraSourceConfig::Folder(FolderSource {
            path: "stills".into(),
            rate_hz: 2.0,
        }))
    );
    let none = format!("{BASE}[camera]\nsource = \"none\"\n");
    assert_eq!(
        RigConfig::parse(&none).unwrap().camera,
        CameraConfig::default()
    );
    let gst = format!(
        "{BASE}[camera]\nsource = \"gstreamer\"\nstorage = \"png\"\n\
         pipeline = \"videotestsrc ! appsink name=sink\"\n"
    );
    assert!(matches!(
        RigConfig::parse(&gst).unwrap().camera.source,
        Some(CameraSourceConfig::Gstreamer(_))
    ));
}

/// A bad value of every enum field: the message names the file, the value's line, the field
/// and the accepted values.
#[test]
fn an_unknown_choice_names_the_file_the_line_and_the_accepted_values() {
    let sweep = "[sweep]\nmode = \"wobble\"\nstart_deg = 0\nend_deg = 1\nspeed_deg_per_s = 1\n\
                 step_deg = 1\nsettle_s = 0\nscans_per_step = 1\n";
    let cases = [
        (
            BASE.replace("[servo]", "[servo]\nprotocol = \"mini-ssc\""),
            4,
            "servo.protocol: unknown variant `mini-ssc`, expected `compact` or `pololu`",
        ),
        (
            format!("{BASE}{sweep}"),
            6,
            "sweep.mode: unknown variant `wobble`, expected `nodding` or `step`",
        ),
        (
            format!("{BASE}[camera]\npath = \"/dev/video0\"\nsource = \"usb\"\n"),
            7,
            "camera.source: unknown variant `usb`, expected one of `none`, `socket`, `folder`, \
             `v4l2`, `gstreamer`",
        ),
        (
            format!("{BASE}[camera]\nsource = \"socket\"\npath = \"s\"\nstorage = \"gif\"\n"),
            8,
            "camera.storage: unknown variant `gif`, expected one of `raw`, `png`, `jpeg`",
        ),
        (
            format!("{BASE}[output]\nzstd_level = 3\ncompression = \"brotli\"\n"),
            7,
            "output.compression: unknown variant `brotli`, expected one of `zstd`, `lz4`, `none`",
        ),
    ];
    for (text, line, message) in cases {
        let (dir, result) = load(&text);
        let error = result.unwrap_err().to_string();
        let path = dir.path().join("rig.toml");
        assert_eq!(
            error,
            format!("{}: line {line}: {message}", path.display()),
            "{text}"
        );
    }
}

#[test]
fn a_field_the_source_does_not_take_is_refused_at_the_camera_table() {
    let text = format!(
        "{BASE}[camera]\nsource = \"socket\"\npath = \"s\"\nwidth = 640\nstorage = \"raw\"\n"
    );
    let error = RigConfig::parse(&text).unwrap_err().to_string();
    assert_eq!(
        error,
        "line 5: camera: source \"socket\": unknown field `width`, expected `path` or \
         `clock_offset_s`"
    );
    let none = format!("{BASE}[camera]\nsource = \"none\"\npath = \"s\"\n");
    let error = RigConfig::parse(&none).unwrap_err().to_string();
    assert!(
        error.contains("source \"none\": unknown field `path`"),
        "{error}"
    );
    let missing = format!("{BASE}[camera]\nsource = \"folder\"\n");
    let error = RigConfig::parse(&missing).unwrap_err().to_string();
    assert!(
        error.contains("source \"folder\": missing field `path`"),
        "{error}"
    );
}

#[test]
fn bad_fields_are_named() {
    let cases = [
        (
            BASE.replace("[servo]", "[servo]\npoll_hz = 10"),
            "servo.poll_hz",
        ),
        (
            BASE.replace("port = \"/dev/urg\"", "port = \"/dev/urg\"\ntcp = \"h:1\""),
            "line 1: urg: give exactly one of `port` or `tcp`",
        ),
        (
            BASE.replace("port = \"/dev/urg\"", "tcp = \"h:1\"\nbaud = 9600"),
            "urg: `baud` is for a serial `port`",
        ),
        (
            BASE.replace("[servo]", "[servo]\ndevice_number = 200"),
            "line 4: servo.device_number: device number 200 is out of range",
        ),
        (
            BASE.replace("[servo]\nport = \"/dev/maestro\"", "[servo]\nbaud = 9600"),
            "servo.port: missing field",
        ),
        (BASE.replace("[servo]", "[servo]\nbogus = 1"), "bogus"),
        (
            format!(
                "{BASE}[camera]\nsource = \"socket\"\npath = \"s\"\nstorage = \"jpeg\"\njpeg_quality = 0\n"
            ),
            "camera.jpeg_quality: must be 1 to 100",
        ),
        (
            format!(
                "{BASE}[camera]\nsource = \"folder\"\npath = \"s\"\nrate_hz = 0\nstorage = \"png\"\n"
            ),
            "camera.rate_hz: must be positive",
        ),
        (
            format!("{BASE}[output]\nzstd_level = 30\n"),
            "output.zstd_level",
        ),
        (format!("{BASE}[urg]\n"), "line 5: duplicate key"),
        (
            format!("{BASE}[camera]\nsource = \"socket\"\npath = \"s\"\n"),
            "line 5: camera.storage: missing field",
        ),
    ];
    for (text, expected) in cases {
        let err = RigConfig::parse(&text).unwrap_err().to_string();
        assert!(err.contains(expected), "{expected}: {err}");
    }
}

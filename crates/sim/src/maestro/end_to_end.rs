//! The recorder's driver against the emulator over a real pseudo-terminal, opened with
//! `serialport` exactly as a field device is: every command in every framing, ground truth
//! through the runner, and unplug/replug.

use std::path::Path;
use std::thread;
use std::time::{Duration, Instant};

use serialport::SerialPort;

use super::{MaestroConfig, MaestroEmulator, MaestroRunner};
use crate::servo::{ServoModel, ServoParams};
use scanrig_devices::servo::device::{DeviceConfig, DeviceError, MaestroDevice, open_serial};
use scanrig_devices::servo::maestro::{DeviceNumber, Encoder, ErrorFlags, Framing};

type Driver = MaestroDevice<Box<dyn SerialPort>>;

const BAUD: u32 = 115_200;

fn runner(config: MaestroConfig, link: &Path) -> MaestroRunner {
    let mut emulator = MaestroEmulator::new(config).expect("valid config");
    let servo = ServoModel::new(ServoParams::ideal(0.001745, 0.0)).expect("valid");
    emulator.attach_servo(0, servo).expect("channel 0");
    MaestroRunner::spawn(emulator, Some(link), Instant::now()).expect("pty")
}

fn driver(path: &Path, encoder: Encoder) -> Driver {
    let config = DeviceConfig {
        encoder,
        reply_timeout: Duration::from_secs(1),
    };
    MaestroDevice::new(open_serial(path, BAUD).expect("port opens"), config)
}

/// Polls Get Moving State until the move is over (bounded, so a bug fails instead of hanging).
fn wait_until_still(maestro: &mut Driver) {
    for _ in 0..200 {
        if !maestro.get_moving_state().expect("answered").value {
            return;
        }
        thread::sleep(Duration::from_millis(5));
    }
    panic!("still moving after 1 s");
}

#[test]
fn every_command_in_every_framing() {
    let pololu = Framing::Pololu {
        device_number: DeviceNumber::new(7).expect("in range"),
    };
    for framing in [Framing::Compact, pololu] {
        for crc_enabled in [false, true] {
            let dir = tempfile::tempdir().expect("temp dir");
            let link = dir.path().join("maestro");
            let config = MaestroConfig {
                device_number: DeviceNumber::new(7).expect("in range"),
                crc_enabled,
                ..MaestroConfig::default()
            };
            let sim = runner(config, &link);
            let encoder = Encoder {
                framing,
                crc_enabled,
            };
            let mut maestro = driver(&link, encoder);
            let case = format!("{framing:?}, CRC {crc_enabled}");

            assert_eq!(
                maestro.get_errors().expect("answered").value,
                ErrorFlags::NONE
            );
            maestro.set_target(0, 7000).expect("sent");
            let position = maestro.get_position(0).expect("answered");
            assert_eq!(position.value, 7000, "{case}");
            assert!(position.request_time_ns <= position.reply_time_ns);
            maestro
                .set_multiple_targets(1, &[5000, 6500])
                .expect("sent");
            assert_eq!(maestro.get_position(1).expect("answered").value, 5000);
            assert_eq!(maestro.get_position(2).expect("answered").value, 6500);

            maestro.set_speed(0, 60).expect("sent");
            maestro.set_acceleration(0, 255).expect("sent");
            maestro.set_target(0, 5000).expect("sent");
            assert!(
                maestro.get_moving_state().expect("answered").value,
                "{case}"
            );
            wait_until_still(&mut maestro);
            assert_eq!(maestro.get_position(0).expect("answered").value, 5000);
            let now = Instant::now();
            let truth = sim.shaft_angle_rad_at(0, now).expect("servo on channel 0");
            assert!((truth - ServoParams::ideal(0.001745, 0.0).angle_rad(1250.0)).abs() < 1e-12);

            maestro.go_home().expect("sent");
            wait_until_still(&mut maestro);
            for channel in 0..3 {
                assert_eq!(maestro.get_position(channel).expect("answered").value, 6000);
            }
            // Channel 6 does not exist on a Micro Maestro: a protocol error.
            maestro.set_target(6, 6000).expect("sent");
            let errors = maestro.get_errors().expect("answered").value;
            assert_eq!(errors, ErrorFlags::SERIAL_PROTOCOL, "{case}");
            assert_eq!(
                maestro.get_errors().expect("answered").value,
                ErrorFlags::NONE
            );

            let counters = sim.emulator().counters();
            assert_eq!(counters.protocol_errors, 1, "{case}");
            // Six commands without a reply were carried out; the one for channel 6 was not.
            assert_eq!(counters.requests, counters.replies + 6, "{case}");
            sim.stop().expect("clean stop");
        }
    }
}

#[test]
fn unplug_is_a_disconnection_and_replug_serves_again() {
    let dir = tempfile::tempdir().expect("temp dir");
    let link = dir.path().join("maestro");
    let sim = runner(MaestroConfig::default(), &link);
    let mut maestro = driver(&link, Encoder::default());
    maestro.set_target(0, 6800).expect("sent");
    assert_eq!(maestro.get_position(0).expect("answered").value, 6800);

    sim.unplug();
    assert_eq!(sim.path(), None);
    assert!(!link.exists());
    for _ in 0..3 {
        let error = maestro.get_position(0).expect_err("the device is gone");
        assert!(error.is_disconnected(), "{error}");
    }
    assert!(
        maestro
            .set_target(0, 6000)
            .is_err_and(|e| e.is_disconnected())
    );
    assert!(matches!(
        open_serial(&link, BAUD),
        Err(DeviceError::Disconnected { .. })
    ));

    sim.replug().expect("new pty");
    assert_eq!(sim.path().as_deref(), Some(link.as_path()));
    let mut maestro = driver(&link, Encoder::default());
    // The emulator kept running: the target set before the unplug is still there.
    assert_eq!(maestro.get_position(0).expect("answered").value, 6800);
    sim.stop().expect("clean stop");
}

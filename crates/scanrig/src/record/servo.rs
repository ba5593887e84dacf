//! The servo thread: runs the sweep schedule, polls the controller at the configured rate,
//! and publishes what replay needs (`/servo/state`, every command on `/servo/command`) and
//! what viewers need (`/servo/joint_states`, `/tf` rig→laser from the nominal mechanics).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::config::SweepMode;
use super::presence::Presence;
use super::schedule::{Action, Observation, Schedule, SweepBounds};
use super::sink::{Item, SinkHandle};
use super::{Gap, ServoConfig};
use scanrig_core::clock::HostClock;
use scanrig_core::rig::ScannerMechanics;
use scanrig_devices::servo::device::{DeviceConfig, DeviceError, MaestroDevice, open_serial};
use scanrig_devices::servo::maestro::Encoder;
use scanrig_log::msg::builtin_interfaces::Time;
use scanrig_log::msg::scanrig_msgs::{ServoCommand, ServoState, SweepEvent};
use scanrig_log::msg::sensor_msgs::JointState;
use scanrig_log::msg::std_msgs::Header;
use scanrig_log::msg::tf2_msgs::TfMessage;
use scanrig_log::msg::transforms::rig_to_laser;

/// What the servo thread needs.
pub struct ServoContext {
    pub config: ServoConfig,
    pub schedule: Schedule,
    pub mechanics: ScannerMechanics,
    pub clock: HostClock,
    pub sink: SinkHandle,
    pub stop: Arc<AtomicBool>,
    pub scans: Arc<AtomicU64>,
    /// Sweeps started, for the laser's clock bursts and `--sweeps`.
    pub sweeps_started: Arc<AtomicU32>,
    pub sweeps_done: Arc<AtomicU32>,
}

/// What the servo thread did.
#[derive(Debug, Default)]
pub struct ServoReport {
    pub polls: u64,
    pub commands: u64,
    pub gaps: Vec<Gap>,
    pub last_error: Option<String>,
}

type Device = MaestroDevice<Box<dyn serialport::SerialPort>, HostClock>;

/// Runs until `stop` is set.
pub fn run(mut ctx: ServoContext) -> ServoReport {
    let mut report = ServoReport::default();
    let mut presence = Presence::new("servo");
    // `drive` holds the context mutably, so the retry loop keeps its own handles.
    let (stop, clock, sink) = (Arc::clone(&ctx.stop), ctx.clock, ctx.sink.clone());
    presence.keep_trying(
        &stop,
        || clock.now_ns(),
        || sink.count_errors(1),
        |presence| {
            open(&ctx).and_then(|mut device| {
                presence.back(ctx.clock.now_ns());
                drive(&mut ctx, &mut device, &mut report)
            })
        },
    );
    report.last_error = presence.last_error.clone();
    report.gaps = presence.finish(ctx.clock.now_ns());
    report
}

fn open(ctx: &ServoContext) -> Result<Device, DeviceError> {
    let port = open_serial(&ctx.config.port, ctx.config.baud)?;
    let config = DeviceConfig {
        encoder: Encoder {
            framing: ctx.config.framing(),
            crc_enabled: ctx.config.crc,
        },
        ..DeviceConfig::default()
    };
    Ok(MaestroDevice::with_clock(port, config, ctx.clock))
}

/// Polls and commands until stopped or the device fails.
fn drive(
    ctx: &mut ServoContext,
    device: &mut Device,
    report: &mut ServoReport,
) -> Result<(), DeviceError> {
    let channel = ctx.config.channel;
    if ctx.config.acceleration > 0 {
        let sent = device.set_acceleration(channel, ctx.config.acceleration)?;
        command(
            ctx,
            sent.request_time_ns,
            ServoCommand::KIND_ACCELERATION,
            u16::from(ctx.config.acceleration),
            f64::NAN,
        );
    }
    let period = Duration::from_secs_f64(1.0 / ctx.config.poll_hz);
    let mut next_poll = Instant::now();
    let mut polls_since_errors = u32::MAX;
    while !ctx.stop.load(Ordering::Relaxed) {
        let position = device.get_position(channel)?;
        let moving = device.get_moving_state()?;
        // Get Errors clears the flags; a few times a second is enough to see them.
        polls_since_errors = polls_since_errors.saturating_add(1);
        let error_bits = if polls_since_errors >= 10 {
            polls_since_errors = 0;
            device.get_errors()?.value.bits()
        } else {
            0
        };
        publish_state(
            ctx,
            channel,
            position.value,
            moving.value,
            error_bits,
            position.request_time_ns,
            position.reply_time_ns,
        );
        report.polls += 1;
        let seen = Observation {
            now_ns: position.reply_time_ns,
            position_quarter_us: position.value,
            moving: moving.value,
            scans: ctx.scans.load(Ordering::Relaxed),
        };
        for action in ctx.schedule.update(seen) {
            act(ctx, device, channel, action, report)?;
        }
        ctx.sweeps_done
            .store(ctx.schedule.sweeps_done(), Ordering::Relaxed);
        next_poll += period;
        let now = Instant::now();
        if next_poll > now {
            std::thread::sleep(next_poll - now);
        } else {
            next_poll = now; // fell behind (a slow port): poll as fast as it answers
        }
    }
    Ok(())
}

fn act(
    ctx: &ServoContext,
    device: &mut Device,
    channel: u8,
    action: Action,
    report: &mut ServoReport,
) -> Result<(), DeviceError> {
    match action {
        Action::SetSpeed(speed) => {
            let sent = device.set_speed(channel, speed)?;
            command(
                ctx,
                sent.request_time_ns,
                ServoCommand::KIND_SPEED,
                speed,
                f64::NAN,
            );
        }
        Action::SetTarget {
            target_quarter_us,
            angle_rad,
        } => {
            let sent = device.set_target(channel, target_quarter_us)?;
            command(
                ctx,
                sent.request_time_ns,
                ServoCommand::KIND_TARGET,
                target_quarter_us,
                angle_rad,
            );
        }
        Action::SweepStart(bounds) => {
            ctx.sweeps_started.fetch_add(1, Ordering::Relaxed);
            sweep_event(ctx, SweepEvent::EVENT_START, bounds);
            return Ok(());
        }
        Action::SweepEnd(bounds) => {
            sweep_event(ctx, SweepEvent::EVENT_END, bounds);
            return Ok(());
        }
    }
    report.commands += 1;
    Ok(())
}

fn command(ctx: &ServoContext, time_ns: i64, kind: u8, value: u16, angle_rad: f64) {
    let msg = ServoCommand {
        header: Header::new(time_ns, "rig"),
        channel: ctx.config.channel,
        kind,
        value,
        angle_rad,
    };
    ctx.sink.send(time_ns, Item::ServoCommand(msg));
}

fn sweep_event(ctx: &ServoContext, event: u8, bounds: SweepBounds) {
    let now = ctx.clock.now_ns();
    let (mode, angular_speed_rad_per_s) = match ctx.schedule.mode() {
        SweepMode::Nodding => (
            SweepEvent::MODE_NODDING,
            ctx.schedule.nodding_rate_rad_per_s(),
        ),
        SweepMode::Step => (SweepEvent::MODE_STEP, 0.0),
    };
    let msg = SweepEvent {
        header: Header::new(now, "rig"),
        event,
        mode,
        sweep_index: bounds.index,
        start_angle_rad: bounds.start_angle_rad,
        end_angle_rad: bounds.end_angle_rad,
        angular_speed_rad_per_s,
        scans_per_step: ctx.schedule.scans_per_step(),
    };
    ctx.sink.send(now, Item::Sweep(msg));
}

#[allow(clippy::too_many_arguments)]
fn publish_state(
    ctx: &ServoContext,
    channel: u8,
    position_quarter_us: u16,
    moving: bool,
    error_bits: u16,
    request_ns: i64,
    reply_ns: i64,
) {
    let angle_rad = ctx.mechanics.tilt_rad_from_quarter_us(position_quarter_us);
    // The position was sampled between request and reply: stamp the midpoint.
    let stamp_ns = request_ns + (reply_ns - request_ns) / 2;
    let state = ServoState {
        header: Header::new(stamp_ns, "rig"),
        request_time: Time::from_nanos(request_ns),
        channel,
        position_quarter_us,
        moving,
        error_bits,
        angle_rad,
    };
    ctx.sink.send(reply_ns, Item::ServoState(state));
    let joints = JointState {
        header: Header::new(stamp_ns, "rig"),
        name: vec!["tilt".into()],
        position: vec![angle_rad],
        velocity: vec![],
        effort: vec![],
    };
    ctx.sink.send(reply_ns, Item::Joints(joints));
    let tf = TfMessage {
        transforms: vec![rig_to_laser(&ctx.mechanics, angle_rad, stamp_ns)],
    };
    ctx.sink.send(reply_ns, Item::Tf(tf));
}

//! Clock synchronisation against the URG emulator on a virtual clock: a device clock 5 s ahead
//! running 100 ppm fast, 0–3 ms random transport delay each way, ten minutes of scans. The
//! offline estimate of each scan's step-0 time must be within 0.5 ms RMS of the emulator's
//! truth, the online one within 2 ms after its first 10 s, and nothing may jump across a
//! 24-bit counter wrap.

use scanrig_core::clock::{
    ClockSample, OfflineClock, OfflineConfig, OnlineClock, OnlineConfig, ScanArrival,
};
use scanrig_core::numerics::rng::Rng;
use scanrig_sim::urg::{ClockConfig, EmulatorConfig, UrgEmulator};
use scanrig_urg::device::stream_every_step;
use scanrig_urg::scip::{Command, Decoder, Event, Tag, TimeMode};
use scanrig_urg::scip::{Parameters, Reply};

const MS: i64 = 1_000_000;

/// A host talking to the emulator through a link with random delay, on virtual time.
struct VirtualLink {
    emulator: UrgEmulator,
    decoder: Decoder,
    rng: Rng,
    now_ns: i64,
}

impl VirtualLink {
    fn delay_ns(&mut self) -> i64 {
        (self.rng.uniform() * 3.0 * MS as f64) as i64
    }

    /// Sends a request now; returns the reply and the host times it was sent and received.
    fn exchange(&mut self, command: Command, tag: &str) -> (Reply, i64, i64) {
        let send_ns = self.now_ns;
        let arrive_ns = send_ns + self.delay_ns();
        let tag = Tag::new(tag).unwrap();
        let bytes = self.emulator.feed(&command.encode(Some(&tag)), arrive_ns);
        let recv_ns = arrive_ns + self.delay_ns();
        self.decoder.push(&bytes);
        let reply = loop {
            match self.decoder.next_event() {
                Some(Event::Reply(r)) if r.echo.tag_bytes() == Some(tag.as_str().as_bytes()) => {
                    break r;
                }
                Some(_) => continue,
                None => panic!("no reply to {command:?}"),
            }
        };
        self.now_ns = recv_ns + MS;
        (reply, send_ns, recv_ns)
    }

    fn burst(&mut self, n: usize, tag_base: u64) -> Vec<ClockSample> {
        self.exchange(Command::Tm(TimeMode::Enter), &format!("E{tag_base}"));
        let samples = (0..n)
            .map(|i| {
                let (reply, send, recv) =
                    self.exchange(Command::Tm(TimeMode::Read), &format!("R{tag_base}x{i}"));
                ClockSample {
                    host_send_ns: send,
                    host_recv_ns: recv,
                    device_ms: reply.time_ms().unwrap(),
                }
            })
            .collect();
        self.exchange(Command::Tm(TimeMode::Leave), &format!("L{tag_base}"));
        samples
    }

    /// Streams until `until_ns`; returns (arrival, true step-0 time) per scan.
    fn stream_until(
        &mut self,
        until_ns: i64,
        params: &Parameters,
        tag: &str,
    ) -> Vec<(ScanArrival, i64)> {
        self.exchange(stream_every_step(params).unwrap(), tag);
        let mut out = Vec::new();
        while self.now_ns < until_ns {
            self.now_ns += MS;
            let bytes = self.emulator.poll(self.now_ns);
            if bytes.is_empty() {
                continue;
            }
            // USB transfer of ~2 KB plus the link's random delay.
            let recv_ns = self.now_ns + 3 * MS + self.delay_ns();
            self.decoder.push(&bytes);
            while let Some(event) = self.decoder.next_event() {
                if let Event::Reply(reply) = event
                    && let Some(scan) = reply.scan()
                {
                    let truth = self
                        .emulator
                        .scan_log()
                        .records()
                        .last()
                        .unwrap()
                        .step0_host_ns;
                    out.push((
                        ScanArrival {
                            device_ms: scan.timestamp_ms,
                            host_recv_ns: recv_ns,
                        },
                        truth,
                    ));
                }
            }
        }
        self.exchange(Command::Qt, &format!("{tag}q"));
        out
    }
}

fn rms_ms(errors: impl Iterator<Item = i64>) -> f64 {
    let (sum, n) = errors.fold((0.0, 0), |(s, n), e| {
        (s + (e as f64 / MS as f64).powi(2), n + 1)
    });
    (sum / n as f64).sqrt()
}

/// A real motor is regulated to its nominal speed only to a fraction of a percent and is not
/// locked to the millisecond counter, so step 0 falls anywhere within a counter millisecond.
/// (With a period of exactly 25 counter ms, every scan would share one sub-millisecond phase,
/// an offset no estimator can see.)
const MOTOR_PERIOD_MS: f64 = 25.0 * (1.0 + 3e-4);

fn run(offset_ms: f64, minutes: i64) -> (f64, f64, f64) {
    let config = EmulatorConfig {
        clock: ClockConfig {
            offset_ms,
            drift: 100e-6,
        },
        scan_period_ms: Some(MOTOR_PERIOD_MS),
        ..EmulatorConfig::default()
    };
    let start_ns = 1_000 * MS;
    let mut link = VirtualLink {
        emulator: UrgEmulator::in_room(config, start_ns).unwrap(),
        decoder: Decoder::new(),
        rng: Rng::seed_from(42),
        now_ns: start_ns + 100 * MS,
    };
    let (pp, _, _) = link.exchange(Command::Pp, "pp");
    let params = Parameters::from_reply(&pp).unwrap();
    let mut online = OnlineClock::new(OnlineConfig::default());
    let mut samples = Vec::new();
    let mut scans = Vec::new();
    let mut online_errors = Vec::new();
    let end_ns = link.now_ns + minutes * 60_000 * MS;
    let mut round = 0;
    while link.now_ns < end_ns {
        // A burst, then a minute of streaming, as the recorder's schedule pauses the laser.
        let burst = link.burst(10, round);
        online.add_burst(&burst).unwrap();
        samples.extend(burst);
        let until = (link.now_ns + 60_000 * MS).min(end_ns);
        for (arrival, truth) in link.stream_until(until, &params, &format!("m{round}")) {
            if let Ok(estimate) = online.on_scan(arrival)
                && arrival.host_recv_ns > start_ns + 10_000 * MS
            {
                online_errors.push(estimate - truth);
            }
            scans.push((arrival, truth));
        }
        round += 1;
    }
    let arrivals: Vec<ScanArrival> = scans.iter().map(|(a, _)| *a).collect();
    let offline = OfflineClock::fit(&samples, &arrivals, &OfflineConfig::default()).unwrap();
    let offline_errors: Vec<i64> = offline
        .scan_stamps_ns()
        .iter()
        .zip(&scans)
        .map(|(est, (_, truth))| est - truth)
        .collect();
    // Successive stamps must follow the truth's steps: no jump anywhere (across the wrap too).
    let worst_step_error_ms = offline
        .scan_stamps_ns()
        .windows(2)
        .zip(scans.windows(2))
        .map(|(e, t)| ((e[1] - e[0]) - (t[1].1 - t[0].1)).abs() as f64 / MS as f64)
        .fold(0.0, f64::max);
    (
        rms_ms(offline_errors.into_iter()),
        rms_ms(online_errors.into_iter()),
        worst_step_error_ms,
    )
}

#[test]
fn ten_minutes_at_5_s_offset_and_100_ppm() {
    let (offline_rms, online_rms, step_error) = run(5_000.0, 10);
    eprintln!(
        "offline RMS {offline_rms:.3} ms, online RMS {online_rms:.3} ms, worst step error {step_error:.3} ms"
    );
    assert!(offline_rms < 0.5, "offline RMS {offline_rms} ms");
    assert!(online_rms < 2.0, "online RMS {online_rms} ms");
    assert!(step_error < 2.0, "a stamp jumped by {step_error} ms");
}

#[test]
fn nothing_jumps_across_the_24_bit_wrap() {
    // The counter starts 2 minutes before its wrap at 2^24 ms.
    let (offline_rms, online_rms, step_error) = run(16_777_216.0 - 120_000.0, 4);
    eprintln!(
        "across the wrap: offline RMS {offline_rms:.3} ms, online {online_rms:.3} ms, worst step error {step_error:.3} ms"
    );
    assert!(
        offline_rms < 0.5 && online_rms < 2.0,
        "{offline_rms} {online_rms}"
    );
    assert!(
        step_error < 2.0,
        "a stamp jumped by {step_error} ms across the wrap"
    );
}

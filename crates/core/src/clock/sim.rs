//! Test support: a simulated URG clock and the stream of TM1 bursts and scans a driver would
//! see, in virtual time, deterministic from a seed.
//!
//! Device model (the emulator in `sim` is to match it): true device time in ms is
//! `offset + (1 + drift)·(host ms since origin)`, restarting at 0 on a reset; the counter reads
//! `floor(device time) mod 2^24`. Optionally the drift changes linearly with time (a warming
//! crystal), so the device time gains a quadratic term. Scans start every 25 ms of *device* time; a scan's bytes
//! arrive after the rest of the sweep (25·725/1024 ms), 3–6 ms transfer and 0–3 ms jitter.
//! TM1 requests and replies each take 0–3 ms; the laser is off during a burst.

use super::sample::{ClockSample, ScanArrival};
use super::unwrap::COUNTER_MODULUS_MS;
use crate::numerics::rng::SplitMix64;

/// Uniform in [lo, hi) from `rng`.
fn uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.uniform()
}

/// What the simulated run looks like.
#[derive(Debug, Clone, Copy)]
pub(super) struct Scenario {
    pub(super) seed: u64,
    pub(super) duration_s: f64,
    /// Device time at host time 0 (the origin), ms.
    pub(super) offset_ms: f64,
    /// Device rate error at the origin, ppm (positive: device fast).
    pub(super) drift_ppm: f64,
    /// Change of the rate error per hour, ppm.
    pub(super) drift_ramp_ppm_per_h: f64,
    pub(super) burst_size: usize,
    /// Range of the pause between bursts, s; `None` for a single burst at the start.
    pub(super) burst_interval_s: Option<(f64, f64)>,
    /// Host time of a counter reset (RS), s.
    pub(super) reset_at_s: Option<f64>,
    /// A 1 s transfer stall (every scan in it arrives late, bunched) every this many s.
    pub(super) stall_every_s: Option<f64>,
    /// Host monotonic time at the origin: days of uptime, to exercise large values.
    pub(super) host_origin_ns: i64,
}

impl Scenario {
    /// The brief's test bench: 10 minutes, 5 s offset, 100 ppm, bursts of 10 every 30–60 s.
    pub(super) fn standard(seed: u64) -> Self {
        Self {
            seed,
            duration_s: 600.0,
            offset_ms: 5_000.0,
            drift_ppm: 100.0,
            drift_ramp_ppm_per_h: 0.0,
            burst_size: 10,
            burst_interval_s: Some((30.0, 60.0)),
            reset_at_s: None,
            stall_every_s: None,
            host_origin_ns: 3 * 86_400 * 1_000_000_000,
        }
    }
}

/// One input to the estimators, in the order a driver would deliver it.
#[derive(Debug, Clone)]
pub(super) enum Event {
    Burst(Vec<ClockSample>),
    Scan {
        scan: ScanArrival,
        /// True host time of the scan's step 0, ns.
        true_step0_ns: i64,
    },
}

impl Event {
    fn host_ns(&self) -> i64 {
        match self {
            Event::Burst(samples) => samples.last().map_or(i64::MIN, |s| s.host_recv_ns),
            Event::Scan { scan, .. } => scan.host_recv_ns,
        }
    }
}

const SCAN_PERIOD_DEVICE_MS: f64 = 25.0;
/// From step 0 to the last measured step (AMAX 725 of ARES 1024).
const REST_OF_SWEEP_MS: f64 = SCAN_PERIOD_DEVICE_MS * 725.0 / 1024.0;
/// QT before a burst: the last scan is captured this long before TM0.
const LASER_STOP_MS: f64 = 50.0;
/// TM2, BM, MD and the first sweep after a burst.
const LASER_RESTART_MS: f64 = 100.0;
/// RS and the driver's re-initialisation.
const RESET_RECOVERY_MS: f64 = 200.0;

/// The true device clock: `offset + elapsed(host)`, one offset per epoch (host start ms, offset).
struct DeviceClock {
    drift: f64,
    /// d(drift)/d(host ms).
    drift_ramp_per_ms: f64,
    segments: Vec<(f64, f64)>,
}

impl DeviceClock {
    fn new(scenario: &Scenario) -> Self {
        Self {
            drift: scenario.drift_ppm * 1e-6,
            drift_ramp_per_ms: scenario.drift_ramp_ppm_per_h * 1e-6 / 3.6e6,
            segments: vec![(0.0, scenario.offset_ms)],
        }
    }

    /// Device ms elapsed since the origin at host ms `h`: the integral of the rate.
    fn elapsed_ms(&self, h: f64) -> f64 {
        h * (1.0 + self.drift + 0.5 * self.drift_ramp_per_ms * h)
    }

    fn rate(&self, h: f64) -> f64 {
        1.0 + self.drift + self.drift_ramp_per_ms * h
    }

    fn offset_ms(&self, host_ms: f64) -> f64 {
        self.segments
            .iter()
            .rev()
            .find(|(start, _)| *start <= host_ms)
            .or(self.segments.first())
            .map_or(0.0, |(_, offset)| *offset)
    }

    fn device_ms(&self, host_ms: f64) -> f64 {
        self.offset_ms(host_ms) + self.elapsed_ms(host_ms)
    }

    /// Host time at which the device reaches `device_ms`, in the epoch current at `host_ms`.
    fn host_ms(&self, device_ms: f64, host_ms: f64) -> f64 {
        let target = device_ms - self.offset_ms(host_ms);
        let mut h = target / self.rate(0.0);
        for _ in 0..4 {
            h -= (self.elapsed_ms(h) - target) / self.rate(h);
        }
        h
    }

    fn counter(&self, device_ms: f64) -> u32 {
        (device_ms.floor() as i64).rem_euclid(COUNTER_MODULUS_MS) as u32
    }

    fn reset(&mut self, host_ms: f64) {
        self.segments.push((host_ms, -self.elapsed_ms(host_ms)));
    }
}

/// Generates the run's events in arrival order.
pub(super) fn run(scenario: &Scenario) -> Vec<Event> {
    let mut sim = Sim {
        scenario: *scenario,
        rng: SplitMix64::new(scenario.seed),
        clock: DeviceClock::new(scenario),
        events: Vec::new(),
    };
    let duration_ms = scenario.duration_s * 1e3;
    let mut reset_ms = scenario.reset_at_s.map(|s| s * 1e3);
    let mut t_ms = 0.0;
    let mut next_burst_ms = 0.0;
    while t_ms < duration_ms {
        if t_ms >= next_burst_ms {
            t_ms = sim.burst(t_ms) + LASER_RESTART_MS;
            next_burst_ms = match scenario.burst_interval_s {
                Some((lo, hi)) => t_ms + uniform(&mut sim.rng, lo, hi) * 1e3,
                None => f64::INFINITY,
            };
        }
        let stop_ms = (next_burst_ms - LASER_STOP_MS)
            .min(reset_ms.unwrap_or(f64::INFINITY))
            .min(duration_ms);
        sim.scans(t_ms, stop_ms);
        match reset_ms {
            Some(r) if stop_ms >= r => {
                let at_ms = r.max(t_ms);
                sim.clock.reset(at_ms);
                t_ms = at_ms + RESET_RECOVERY_MS;
                reset_ms = None;
            }
            _ => t_ms = next_burst_ms.min(duration_ms),
        }
    }
    sim.events.sort_by_key(Event::host_ns);
    sim.events
}

struct Sim {
    scenario: Scenario,
    rng: SplitMix64,
    clock: DeviceClock,
    events: Vec<Event>,
}

impl Sim {
    fn host_ns(&self, host_ms: f64) -> i64 {
        self.scenario.host_origin_ns + (host_ms * 1e6).round() as i64
    }

    /// TM0, the TM1 exchanges, TM2, starting at `t_ms`; returns when the burst ends.
    fn burst(&mut self, mut t_ms: f64) -> f64 {
        t_ms += 2.0; // TM0's reply
        let mut samples = Vec::with_capacity(self.scenario.burst_size);
        for _ in 0..self.scenario.burst_size {
            let up_ms = uniform(&mut self.rng, 0.0, 3.0);
            let down_ms = uniform(&mut self.rng, 0.0, 3.0);
            let read_ms = t_ms + up_ms;
            samples.push(ClockSample {
                host_send_ns: self.host_ns(t_ms),
                host_recv_ns: self.host_ns(read_ms + down_ms),
                device_ms: self.clock.counter(self.clock.device_ms(read_ms)),
            });
            t_ms = read_ms + down_ms + 0.2;
        }
        self.events.push(Event::Burst(samples));
        t_ms + 2.0 // TM2's reply
    }

    /// Scans whose step 0 falls in [start, stop), host ms, at a random phase.
    fn scans(&mut self, start_ms: f64, stop_ms: f64) {
        let first_ms = start_ms + uniform(&mut self.rng, 0.0, SCAN_PERIOD_DEVICE_MS);
        let mut device_ms = self.clock.device_ms(first_ms);
        loop {
            let capture_ms = self.clock.host_ms(device_ms, first_ms);
            if capture_ms >= stop_ms {
                break;
            }
            let mut arrival_ms = capture_ms
                + REST_OF_SWEEP_MS
                + uniform(&mut self.rng, 3.0, 6.0)
                + uniform(&mut self.rng, 0.0, 3.0);
            if let Some(every_s) = self.scenario.stall_every_s {
                let stall_start_ms = (arrival_ms / (every_s * 1e3)).floor() * every_s * 1e3;
                let stall_end_ms = stall_start_ms + 1_000.0;
                if stall_start_ms > 0.0 && arrival_ms < stall_end_ms {
                    arrival_ms = stall_end_ms + 0.01 * (arrival_ms - stall_start_ms);
                }
            }
            let scan = ScanArrival {
                device_ms: self.clock.counter(device_ms),
                host_recv_ns: self.host_ns(arrival_ms),
            };
            let true_step0_ns = self.host_ns(capture_ms);
            self.events.push(Event::Scan {
                scan,
                true_step0_ns,
            });
            device_ms += SCAN_PERIOD_DEVICE_MS;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_deterministic_and_in_range() {
        let draw = |seed| {
            let mut rng = SplitMix64::new(seed);
            (0..1000)
                .map(|_| uniform(&mut rng, 0.0, 3.0))
                .collect::<Vec<_>>()
        };
        let a = draw(7);
        assert_eq!(a, draw(7));
        assert_ne!(a, draw(8));
        assert!(a.iter().all(|v| (0.0..3.0).contains(v)));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!((mean - 1.5).abs() < 0.1, "mean {mean}");
    }

    #[test]
    fn standard_run_has_the_brief_shape() {
        let events = run(&Scenario::standard(1));
        let bursts = events
            .iter()
            .filter(|e| matches!(e, Event::Burst(_)))
            .count();
        let scans = events.len() - bursts;
        // 600 s in bursts 30–60 s apart; 40 scans/s minus the pauses.
        assert!((11..=21).contains(&bursts), "{bursts} bursts");
        assert!((23_000..24_000).contains(&scans), "{scans} scans");
        assert!(events.windows(2).all(|w| w[0].host_ns() <= w[1].host_ns()));
        for event in &events {
            if let Event::Scan {
                scan,
                true_step0_ns,
            } = event
            {
                let delay_ms = (scan.host_recv_ns - true_step0_ns) as f64 / 1e6;
                assert!((20.6..27.8).contains(&delay_ms), "delay {delay_ms} ms");
            }
        }
    }

    #[test]
    fn counter_floors_the_device_time() {
        let clock = DeviceClock::new(&Scenario::standard(0));
        // At host 10 s the device is at 5000 + 10001 = 15001 ms exactly (up to rounding).
        assert_eq!(clock.counter(clock.device_ms(10_000.0) + 0.4), 15_001);
        assert_eq!(clock.counter(-0.5), (COUNTER_MODULUS_MS - 1) as u32);
    }

    #[test]
    fn warming_clock_inverts_exactly() {
        let mut clock = DeviceClock::new(&Scenario {
            drift_ramp_ppm_per_h: 20.0,
            ..Scenario::standard(0)
        });
        clock.reset(1_000_000.0);
        for host_ms in [0.0, 999_999.0, 1_000_001.0, 3_600_000.0] {
            let back = clock.host_ms(clock.device_ms(host_ms), host_ms);
            assert!((back - host_ms).abs() < 1e-6, "{host_ms} → {back}");
        }
        // One hour in, the rate error has grown from 100 to 120 ppm.
        assert!((clock.rate(3_600_000.0) - 1.000_12).abs() < 1e-12);
    }
}

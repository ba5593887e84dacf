//! End-to-end accuracy of both estimators against the simulated device clock (`sim.rs`), over
//! 10 minutes of virtual time. `cargo test --lib clock:: -- --nocapture` prints the figures.

use super::sim::{Event, Scenario, run};
use super::*;

const NS_PER_MS: f64 = 1e6;
/// The online bound applies after the estimator's first 10 s.
const ONLINE_SETTLE_NS: i64 = 10_000_000_000;
const OFFLINE_RMS_BOUND_MS: f64 = 0.5;
const ONLINE_RMS_BOUND_MS: f64 = 2.0;

struct Outcome {
    truth_ns: Vec<i64>,
    online_ns: Vec<Option<i64>>,
    offline: OfflineClock,
    online: OnlineClock,
    samples: Vec<ClockSample>,
    scans: Vec<ScanArrival>,
}

fn simulate(scenario: &Scenario, online: OnlineConfig, offline: &OfflineConfig) -> Outcome {
    let mut clock = OnlineClock::new(online);
    let (mut samples, mut scans, mut truth_ns, mut online_ns) = (vec![], vec![], vec![], vec![]);
    for event in run(scenario) {
        match event {
            Event::Burst(burst) => {
                clock.add_burst(&burst).expect("simulated bursts are valid");
                samples.extend(burst);
            }
            Event::Scan {
                scan,
                true_step0_ns,
            } => {
                online_ns.push(clock.on_scan(scan).ok());
                scans.push(scan);
                truth_ns.push(true_step0_ns);
            }
        }
    }
    let offline = OfflineClock::fit(&samples, &scans, offline).expect("offline fit");
    Outcome {
        truth_ns,
        online_ns,
        offline,
        online: clock,
        samples,
        scans,
    }
}

#[derive(Debug, Clone, Copy)]
struct Errors {
    rms_ms: f64,
    max_ms: f64,
    missing: usize,
}

impl Outcome {
    fn offline_errors(&self) -> Errors {
        let stamps = self.offline.scan_stamps_ns().iter().map(|s| Some(*s));
        errors(&self.truth_ns, stamps, i64::MIN)
    }

    fn online_errors(&self, scenario: &Scenario) -> Errors {
        let from_ns = scenario.host_origin_ns + ONLINE_SETTLE_NS;
        errors(&self.truth_ns, self.online_ns.iter().copied(), from_ns)
    }
}

/// Stamp errors of the scans whose true step 0 is at or after `from_ns`.
fn errors(truth_ns: &[i64], stamps: impl Iterator<Item = Option<i64>>, from_ns: i64) -> Errors {
    let mut sum_sq = 0.0;
    let mut max_ms = 0.0f64;
    let (mut n, mut missing) = (0usize, 0usize);
    for (truth, stamp) in truth_ns.iter().zip(stamps) {
        if *truth < from_ns {
            continue;
        }
        let Some(stamp) = stamp else {
            missing += 1;
            continue;
        };
        let error_ms = (stamp - truth) as f64 / NS_PER_MS;
        sum_sq += error_ms * error_ms;
        max_ms = max_ms.max(error_ms.abs());
        n += 1;
    }
    Errors {
        rms_ms: (sum_sq / n.max(1) as f64).sqrt(),
        max_ms,
        missing,
    }
}

fn report(name: &str, outcome: &Outcome, scenario: &Scenario) -> (Errors, Errors) {
    let offline = outcome.offline_errors();
    let online = outcome.online_errors(scenario);
    let q = outcome.offline.quality();
    eprintln!(
        "{name} seed {}: offline rms {:.3} max {:.3} ms, drift {:.3}±{:.3} ppm, tm1 rms {:.3} ms \
         ({} tm1, {} envelope); online after 10 s rms {:.3} max {:.3} ms, {} unstamped, drift {:.2} ppm",
        scenario.seed,
        offline.rms_ms,
        offline.max_ms,
        q.drift_ppm,
        q.drift_std_dev_ppm,
        q.tm1_residual_rms_ns / NS_PER_MS,
        q.tm1_samples_used,
        q.envelope_points_used,
        online.rms_ms,
        online.max_ms,
        online.missing,
        outcome.online.quality().map_or(f64::NAN, |q| q.drift_ppm),
    );
    (offline, online)
}

fn assert_bounds(offline: Errors, online: Errors) {
    assert!(
        offline.rms_ms <= OFFLINE_RMS_BOUND_MS,
        "offline {offline:?}"
    );
    assert!(online.rms_ms <= ONLINE_RMS_BOUND_MS, "online {online:?}");
}

#[test]
fn ten_minutes_meet_the_accuracy_bounds() {
    for seed in 1..=4 {
        let scenario = Scenario::standard(seed);
        let outcome = simulate(
            &scenario,
            OnlineConfig::default(),
            &OfflineConfig::default(),
        );
        let (offline, online) = report("standard", &outcome, &scenario);
        assert_bounds(offline, online);
        assert_eq!(online.missing, 0);
        // Quantisation alone costs 0.29 ms RMS: the fit itself must add little.
        assert!(offline.rms_ms < 0.35, "offline {offline:?}");
        let q = outcome.offline.quality();
        assert!((q.drift_ppm - 100.0).abs() < 1.5, "{q:?}");
        assert!(q.drift_std_dev_ppm < 0.5, "{q:?}");
        assert_eq!(outcome.offline.epochs().len(), 1);
        let online_q = outcome.online.quality().expect("synchronised");
        assert!((online_q.drift_ppm - 100.0).abs() < 3.0, "{online_q:?}");
        let innovation_ms = outcome.online.last_innovation_ns().expect("bursts") / NS_PER_MS;
        assert!(innovation_ms.abs() < 1.0, "innovation {innovation_ms} ms");
    }
}

/// The same estimators with drift pinned to zero by the prior: 100 ppm over 10 minutes is
/// 60 ms, which no offset can hide, so the bounds are not met by accident.
#[test]
fn ignoring_drift_fails_the_bounds() {
    let scenario = Scenario::standard(1);
    let fit = FitConfig {
        drift_prior_sigma_ppm: 1e-3,
        ..FitConfig::default()
    };
    let offline = OfflineConfig {
        fit,
        ..OfflineConfig::default()
    };
    let online = OnlineConfig {
        fit,
        ..OnlineConfig::default()
    };
    let outcome = simulate(&scenario, online, &offline);
    let (offline, online) = report("no drift", &outcome, &scenario);
    assert!(offline.rms_ms > 5.0 * OFFLINE_RMS_BOUND_MS, "{offline:?}");
    assert!(online.rms_ms > ONLINE_RMS_BOUND_MS, "{online:?}");
}

/// With one burst at the start the absolute offset rests on ~10 TM1 exchanges (σ ≈ 0.2 ms),
/// and the scans, 25 ms apart on the device clock, keep one quantisation phase for the whole
/// run: a constant error of up to ±0.5 ms nobody can see. What must hold is that the error does
/// not grow: the drift comes from the envelope.
#[test]
fn start_burst_only_takes_drift_from_the_scan_envelope() {
    let scenario = Scenario {
        burst_interval_s: None,
        ..Scenario::standard(5)
    };
    let outcome = simulate(
        &scenario,
        OnlineConfig::default(),
        &OfflineConfig::default(),
    );
    let (offline, online) = report("start burst only", &outcome, &scenario);
    let q = outcome.offline.quality();
    assert!((q.drift_ppm - 100.0).abs() < 0.5, "{q:?}");
    let spread = |stamps: &mut dyn Iterator<Item = (i64, i64)>| {
        let errors_ms: Vec<f64> = stamps.map(|(s, t)| (s - t) as f64 / NS_PER_MS).collect();
        let lo = errors_ms.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = errors_ms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        hi - lo
    };
    let truth = || outcome.truth_ns.iter().copied();
    let offline_stamps = outcome.offline.scan_stamps_ns().iter().copied();
    let offline_spread_ms = spread(&mut offline_stamps.zip(truth()));
    let settled_ns = scenario.host_origin_ns + ONLINE_SETTLE_NS;
    let mut online_stamps = outcome
        .online_ns
        .iter()
        .zip(truth())
        .filter_map(|(s, t)| Some(((*s)?, t)))
        .filter(|(_, t)| *t >= settled_ns);
    let online_spread_ms = spread(&mut online_stamps);
    eprintln!(
        "start burst only: error spread offline {offline_spread_ms:.3} ms, online {online_spread_ms:.3} ms"
    );
    assert!(
        offline_spread_ms < 0.25,
        "offline spread {offline_spread_ms} ms"
    );
    assert!(
        online_spread_ms < 1.0,
        "online spread {online_spread_ms} ms"
    );
    assert!(offline.rms_ms < 1.2 && online.rms_ms < ONLINE_RMS_BOUND_MS);
    // The TM1 samples alone (one burst, 30 ms long) cannot tell the drift.
    let tm1_only = summarize(&outcome.samples, &OfflineConfig::default()).expect("samples");
    assert_eq!(tm1_only.bursts, 1);
    assert!(tm1_only.quality.drift_std_dev_ppm > 50.0, "{tm1_only:?}");
}

#[test]
fn counter_wrap_is_seamless() {
    // The counter wraps 5 minutes in.
    let scenario = Scenario {
        offset_ms: (COUNTER_MODULUS_MS - 300_000) as f64,
        ..Scenario::standard(6)
    };
    let outcome = simulate(
        &scenario,
        OnlineConfig::default(),
        &OfflineConfig::default(),
    );
    let (offline, online) = report("wrap", &outcome, &scenario);
    assert_bounds(offline, online);
    assert_eq!(outcome.offline.epochs().len(), 1);
    assert_eq!(outcome.online.epoch(), Some(0));
    let wrapped = outcome
        .scans
        .windows(2)
        .any(|w| w[1].device_ms < w[0].device_ms);
    assert!(wrapped, "the run must cross the wrap");
    let online: Vec<i64> = outcome.online_ns.iter().flatten().copied().collect();
    for stamps in [outcome.offline.scan_stamps_ns(), &online[..]] {
        assert!(stamps.windows(2).all(|w| w[0] < w[1]), "stamps go back");
    }
    // Around the wrap the error is no different from anywhere else.
    let wrap_ns = scenario.host_origin_ns + 300_000 * 1_000_000;
    let near = |t: &i64| (t - wrap_ns).abs() < 5_000_000_000;
    for (truth, stamp) in outcome
        .truth_ns
        .iter()
        .zip(outcome.offline.scan_stamps_ns())
    {
        if near(truth) {
            assert!(
                (stamp - truth).abs() < 1_000_000,
                "offline {stamp} vs {truth}"
            );
        }
    }
    for (truth, stamp) in outcome.truth_ns.iter().zip(&outcome.online_ns) {
        if let (true, Some(stamp)) = (near(truth), stamp) {
            assert!(
                (stamp - truth).abs() < 3_000_000,
                "online {stamp} vs {truth}"
            );
        }
    }
}

#[test]
fn device_reset_is_detected_and_both_epochs_are_fitted() {
    let scenario = Scenario {
        reset_at_s: Some(300.0),
        ..Scenario::standard(7)
    };
    let outcome = simulate(
        &scenario,
        OnlineConfig::default(),
        &OfflineConfig::default(),
    );
    let (offline, online) = report("reset", &outcome, &scenario);
    assert_bounds(offline, online);
    assert_eq!(outcome.offline.epochs().len(), 2);
    assert!(outcome.offline.epochs().iter().all(|e| e.anchored_by_tm1));
    assert_eq!(outcome.online.epoch(), Some(1));
    // Between the reset and the first envelope point of the new epoch (one block of scans),
    // the online estimator has no anchor; everything else is stamped.
    let block = FitConfig::default().envelope_block_scans;
    assert!(online.missing <= block, "{online:?}");
}

#[test]
fn transfer_stalls_are_rejected() {
    let scenario = Scenario {
        stall_every_s: Some(45.0),
        ..Scenario::standard(8)
    };
    let outcome = simulate(
        &scenario,
        OnlineConfig::default(),
        &OfflineConfig::default(),
    );
    let (offline, online) = report("stalls", &outcome, &scenario);
    assert_bounds(offline, online);
    let q = outcome.offline.quality();
    assert!((q.drift_ppm - 100.0).abs() < 0.5, "{q:?}");
}

/// A warming crystal: the drift climbs from 100 to 120 ppm over an hour. The piecewise-linear
/// offline line follows it; one straight line over the hour cannot (±5 ms of curvature).
#[test]
fn changing_drift_is_followed_piecewise() {
    let scenario = Scenario {
        duration_s: 3_600.0,
        drift_ramp_ppm_per_h: 20.0,
        ..Scenario::standard(10)
    };
    let outcome = simulate(
        &scenario,
        OnlineConfig::default(),
        &OfflineConfig::default(),
    );
    let (offline, online) = report("warming", &outcome, &scenario);
    assert_bounds(offline, online);
    assert!(outcome.offline.epochs()[0].segments >= 12);
    let straight = OfflineConfig {
        knot_spacing_ms: f64::INFINITY,
        ..OfflineConfig::default()
    };
    let one_line = OfflineClock::fit(&outcome.samples, &outcome.scans, &straight).expect("fit");
    let stamps = one_line.scan_stamps_ns().iter().map(|s| Some(*s));
    let one_line = errors(&outcome.truth_ns, stamps, i64::MIN);
    eprintln!("warming, one straight line: rms {:.3} ms", one_line.rms_ms);
    assert!(one_line.rms_ms > 2.0 * OFFLINE_RMS_BOUND_MS, "{one_line:?}");
}

#[test]
fn summary_reports_sync_quality() {
    let outcome = simulate(
        &Scenario::standard(9),
        OnlineConfig::default(),
        &OfflineConfig::default(),
    );
    let summary = summarize(&outcome.samples, &OfflineConfig::default()).expect("samples");
    eprintln!("summary {summary:?}");
    assert_eq!(summary.samples, outcome.samples.len());
    assert_eq!(summary.bursts * 10, summary.samples);
    assert_eq!((summary.invalid_samples, summary.epochs), (0, 1));
    assert!(summary.round_trip_min_ns >= 0 && summary.round_trip_max_ns <= 6_000_000);
    assert!(summary.round_trip_min_ns <= summary.round_trip_median_ns);
    assert!(summary.round_trip_median_ns <= summary.round_trip_max_ns);
    let q = summary.quality;
    assert!(
        q.tm1_residual_rms_ns < 1e6 && q.tm1_residual_max_ns < 3e6,
        "{q:?}"
    );
    assert!((q.drift_ppm - 100.0).abs() < 2.0, "{q:?}");
    assert_eq!(q.tm1_samples_used, 8 * summary.bursts);
}

#[test]
fn bad_input_gives_typed_errors() {
    let mut online = OnlineClock::new(OnlineConfig::default());
    let scan = ScanArrival {
        device_ms: 5,
        host_recv_ns: 1_000,
    };
    assert_eq!(online.on_scan(scan), Err(ClockError::NotSynchronised));
    assert!(online.quality().is_none());
    let corrupt = ClockSample {
        host_send_ns: 10,
        host_recv_ns: 5,
        device_ms: 5,
    };
    assert_eq!(online.add_burst(&[]), Err(ClockError::EmptyBurst));
    assert_eq!(online.add_burst(&[corrupt]), Err(ClockError::EmptyBurst));
    let config = OfflineConfig::default();
    assert_eq!(
        OfflineClock::fit(&[corrupt], &[scan], &config).err(),
        Some(ClockError::NoTm1Samples)
    );
    assert_eq!(
        summarize(&[], &config).err(),
        Some(ClockError::NoTm1Samples)
    );
    let good = ClockSample {
        host_send_ns: 0,
        host_recv_ns: 2_000_000,
        device_ms: 4,
    };
    let fit = OfflineClock::fit(&[good], &[], &config).expect("one sample is an anchor");
    assert_eq!(
        fit.host_ns(DeviceTime { epoch: 3, ms: 0 }),
        Err(ClockError::UnknownEpoch { epoch: 3 })
    );
}

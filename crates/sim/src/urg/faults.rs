//! Seeded, deterministic transmission faults: the same seed and the same requests at the same
//! times corrupt the same bytes.
//!
//! Faults act on each outgoing reply (or scan) as it enters the wire, in this order:
//!
//! ```text
//!   disconnect?  ── the link goes down (the runner unplugs), the reply and all after it are lost
//!   garbage?     ── random bytes before the reply (line noise, a partial old reply)
//!   per byte:    drop?  flip one bit?
//!   delay?       ── the reply (and, the wire being serial, everything after it) goes out later
//! ```

use super::counters::Counters;
use scanrig_core::numerics::rng::SplitMix64;

/// Which faults to inject, and how often. Probabilities are in [0, 1]; all zero (the
/// default) injects nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FaultConfig {
    pub seed: u64,
    /// Per byte: one random bit of the byte inverted.
    pub flip_byte_probability: f64,
    /// Per byte: the byte never sent.
    pub drop_byte_probability: f64,
    /// Per reply: held back by a uniform delay in (0, `max_delay_ns`].
    pub delay_probability: f64,
    pub max_delay_ns: i64,
    /// Per reply: 1..=`max_garbage_len` random bytes sent before it.
    pub garbage_probability: f64,
    pub max_garbage_len: usize,
    /// Per reply: the device disconnects instead of sending it, and comes back
    /// `reconnect_after_ns` later.
    pub disconnect_probability: f64,
    pub reconnect_after_ns: i64,
}

impl FaultConfig {
    /// Whether any fault can happen.
    pub fn is_active(&self) -> bool {
        [
            self.flip_byte_probability,
            self.drop_byte_probability,
            self.delay_probability,
            self.garbage_probability,
            self.disconnect_probability,
        ]
        .iter()
        .any(|&p| p > 0.0)
    }

    /// The first setting that is out of range, by name.
    pub(crate) fn invalid_field(&self) -> Option<&'static str> {
        let probability = |p: f64| (0.0..=1.0).contains(&p);
        [
            (
                "flip_byte_probability",
                probability(self.flip_byte_probability),
            ),
            (
                "drop_byte_probability",
                probability(self.drop_byte_probability),
            ),
            ("delay_probability", probability(self.delay_probability)),
            ("garbage_probability", probability(self.garbage_probability)),
            (
                "disconnect_probability",
                probability(self.disconnect_probability),
            ),
            (
                "max_delay_ns",
                self.delay_probability == 0.0 || self.max_delay_ns > 0,
            ),
            (
                "max_garbage_len",
                self.garbage_probability == 0.0 || self.max_garbage_len > 0,
            ),
            (
                "reconnect_after_ns",
                self.disconnect_probability == 0.0 || self.reconnect_after_ns > 0,
            ),
        ]
        .into_iter()
        .find_map(|(name, ok)| (!ok).then_some(name))
    }
}

/// A reply after the faults.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Faulted {
    /// Send these bytes, `delay_ns` after the reply was ready.
    Send { bytes: Vec<u8>, delay_ns: i64 },
    /// Disconnect for this long instead.
    Disconnect { down_ns: i64 },
}

/// The fault injector: the configuration and its random stream.
#[derive(Debug)]
pub(crate) struct Faults {
    config: FaultConfig,
    rng: SplitMix64,
}

impl Faults {
    pub(crate) fn new(config: FaultConfig) -> Self {
        Self {
            config,
            rng: SplitMix64::new(config.seed),
        }
    }

    /// Applies the faults to one reply, counting each in `counters`.
    pub(crate) fn apply(&mut self, reply: Vec<u8>, counters: &mut Counters) -> Faulted {
        let c = self.config;
        if !c.is_active() {
            return Faulted::Send {
                bytes: reply,
                delay_ns: 0,
            };
        }
        if self.rng.chance(c.disconnect_probability) {
            counters.injected_disconnects += 1;
            return Faulted::Disconnect {
                down_ns: c.reconnect_after_ns,
            };
        }
        let mut bytes = Vec::with_capacity(reply.len() + 8);
        if self.rng.chance(c.garbage_probability) {
            let len = 1 + self.rng.below(c.max_garbage_len as u64) as usize;
            bytes.extend((0..len).map(|_| self.rng.below(256) as u8));
            counters.garbage_bytes += len as u64;
        }
        for byte in reply {
            if self.rng.chance(c.drop_byte_probability) {
                counters.dropped_bytes += 1;
            } else if self.rng.chance(c.flip_byte_probability) {
                counters.flipped_bytes += 1;
                bytes.push(byte ^ (1 << self.rng.below(8)));
            } else {
                bytes.push(byte);
            }
        }
        let delay_ns = if self.rng.chance(c.delay_probability) {
            counters.delayed_replies += 1;
            1 + self.rng.below(c.max_delay_ns.unsigned_abs()) as i64
        } else {
            0
        };
        Faulted::Send { bytes, delay_ns }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> FaultConfig {
        FaultConfig {
            seed: 42,
            flip_byte_probability: 0.01,
            drop_byte_probability: 0.01,
            delay_probability: 0.2,
            max_delay_ns: 5_000_000,
            garbage_probability: 0.1,
            max_garbage_len: 20,
            ..FaultConfig::default()
        }
    }

    fn run(config: FaultConfig) -> (Vec<Faulted>, Counters) {
        let mut faults = Faults::new(config);
        let mut counters = Counters::default();
        let out = (0..200)
            .map(|i| faults.apply(vec![b'a' + (i % 26) as u8; 100], &mut counters))
            .collect();
        (out, counters)
    }

    #[test]
    fn the_same_seed_gives_the_same_faults() {
        let (a, counts) = run(config());
        let (b, _) = run(config());
        assert_eq!(a, b);
        let (c, _) = run(FaultConfig {
            seed: 43,
            ..config()
        });
        assert_ne!(a, c);
        // 20 000 bytes at 1 % each; 200 replies at 20 % and 10 %.
        assert!((120..=280).contains(&counts.flipped_bytes), "{counts:?}");
        assert!((120..=280).contains(&counts.dropped_bytes), "{counts:?}");
        assert!((20..=60).contains(&counts.delayed_replies), "{counts:?}");
        assert!(counts.garbage_bytes > 0);
        let sent: usize = a
            .iter()
            .map(|f| match f {
                Faulted::Send { bytes, .. } => bytes.len(),
                Faulted::Disconnect { .. } => 0,
            })
            .sum();
        assert_eq!(
            sent as u64,
            20_000 - counts.dropped_bytes + counts.garbage_bytes
        );
    }

    #[test]
    fn no_faults_pass_bytes_through() {
        let mut faults = Faults::new(FaultConfig::default());
        let mut counters = Counters::default();
        assert_eq!(
            faults.apply(b"VV\n".to_vec(), &mut counters),
            Faulted::Send {
                bytes: b"VV\n".to_vec(),
                delay_ns: 0
            }
        );
        assert_eq!(counters, Counters::default());
    }

    #[test]
    fn disconnects_and_validation() {
        let every = FaultConfig {
            disconnect_probability: 1.0,
            reconnect_after_ns: 7,
            ..FaultConfig::default()
        };
        let mut counters = Counters::default();
        assert_eq!(
            Faults::new(every).apply(b"x".to_vec(), &mut counters),
            Faulted::Disconnect { down_ns: 7 }
        );
        assert_eq!(counters.injected_disconnects, 1);
        assert_eq!(every.invalid_field(), None);
        let bad = FaultConfig {
            flip_byte_probability: 1.5,
            ..FaultConfig::default()
        };
        assert_eq!(bad.invalid_field(), Some("flip_byte_probability"));
        let no_len = FaultConfig {
            garbage_probability: 0.5,
            ..FaultConfig::default()
        };
        assert_eq!(no_len.invalid_field(), Some("max_garbage_len"));
    }
}

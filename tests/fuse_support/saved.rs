//! [`SavedOutputs`]: fusion outputs kept as named arrays of 32-bit words in one
//! zstd-compressed file, so a test can compare new outputs with old ones value by value.
//!
//! Layout before compression, little-endian: per array, its name's length (u8) and bytes,
//! its word count (u32), then each word's difference from the one before it (wrapping; the
//! first from 0) as four byte planes — every difference's lowest byte, then every second
//! byte, and so on. Depths of neighbouring pixels differ in their low mantissa bits only,
//! so the differences' high planes are nearly all 0 or 0xFF and compress to little.

use std::collections::BTreeMap;

use scanrig::fuse::DepthMap;

/// Named arrays of 32-bit words: depths as `f32` bits, colours and counts as integers.
#[derive(Debug, Default, PartialEq)]
pub struct SavedOutputs {
    arrays: BTreeMap<String, Vec<u32>>,
}

/// zstd's level for the fixture: it is written once and read on every test run.
const LEVEL: i32 = 19;

/// The mantissa bits of f32's 23 a saved depth keeps, rounded to nearest: the lowest bits of
/// a noisy surface's depths are noise that no compressor can shrink, and 19 bits hold a
/// depth to 2⁻²⁰ (< 1e-6) of itself, a tenth of what a comparison allows.
pub const KEPT_MANTISSA_BITS: u32 = 19;

/// `depth`'s bits rounded to [`KEPT_MANTISSA_BITS`] (a carry into the exponent is the
/// correct rounding); NaN and infinities as they are.
fn kept_bits(depth: f32) -> u32 {
    let dropped = 23 - KEPT_MANTISSA_BITS;
    if !depth.is_finite() {
        return depth.to_bits();
    }
    let half = 1 << (dropped - 1);
    (depth.to_bits() + half) & !((1 << dropped) - 1)
}

impl SavedOutputs {
    pub fn insert(&mut self, name: &str, words: Vec<u32>) {
        self.arrays.insert(name.to_owned(), words);
    }

    /// A depth map as its width, height and then its depths' bits, each finite depth
    /// rounded to [`KEPT_MANTISSA_BITS`].
    pub fn insert_map(&mut self, name: &str, map: &DepthMap) {
        let words = [map.width, map.height]
            .into_iter()
            .chain(map.depth_m.iter().map(|&d| kept_bits(d)))
            .collect();
        self.insert(name, words);
    }

    /// The array `name`; an error names it when it is missing.
    pub fn words(&self, name: &str) -> Result<&[u32], String> {
        self.arrays
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| format!("no saved array {name:?}"))
    }

    /// The depth map saved by [`Self::insert_map`] as `name`.
    pub fn map(&self, name: &str) -> Result<DepthMap, String> {
        let words = self.words(name)?;
        let [width, height, depths @ ..] = words else {
            return Err(format!("{name:?} is too short for a depth map"));
        };
        if depths.len() != *width as usize * *height as usize {
            return Err(format!(
                "{name:?} holds {} depths for {width}×{height}",
                depths.len()
            ));
        }
        Ok(DepthMap {
            width: *width,
            height: *height,
            depth_m: depths.iter().map(|&b| f32::from_bits(b)).collect(),
        })
    }

    /// The compressed file.
    pub fn encode(&self) -> Vec<u8> {
        let mut raw = Vec::new();
        for (name, words) in &self.arrays {
            let name_len = u8::try_from(name.len()).expect("array names fit a byte");
            raw.push(name_len);
            raw.extend_from_slice(name.as_bytes());
            let count = u32::try_from(words.len()).expect("arrays fit u32 counts");
            raw.extend_from_slice(&count.to_le_bytes());
            let differences: Vec<u32> = std::iter::once(0)
                .chain(words.iter().copied())
                .zip(words)
                .map(|(before, &word)| word.wrapping_sub(before))
                .collect();
            for plane in 0..4 {
                raw.extend(differences.iter().map(|d| d.to_le_bytes()[plane]));
            }
        }
        zstd::bulk::compress(&raw, LEVEL).expect("zstd compresses in memory")
    }

    /// Reads what [`Self::encode`] wrote; errors say what is wrong and at which byte.
    pub fn decode(compressed: &[u8]) -> Result<Self, String> {
        let raw = zstd::stream::decode_all(compressed).map_err(|e| format!("zstd: {e}"))?;
        let mut arrays = BTreeMap::new();
        let mut at = 0;
        let mut take = |n: usize, what: &str| -> Result<&[u8], String> {
            let bytes = raw
                .get(at..at + n)
                .ok_or_else(|| format!("{what} cut short at byte {at}"))?;
            at += n;
            Ok(bytes)
        };
        while let Ok(&[name_len]) = take(1, "name length") {
            let name = String::from_utf8(take(usize::from(name_len), "name")?.to_vec())
                .map_err(|e| format!("array name: {e}"))?;
            let count_bytes = take(4, "word count")?;
            let count = u32::from_le_bytes(count_bytes.try_into().expect("four bytes")) as usize;
            let planes = take(4 * count, &name)?;
            let words = (0..count)
                .map(|i| u32::from_le_bytes(std::array::from_fn(|p| planes[p * count + i])))
                .scan(0u32, |word, difference| {
                    *word = word.wrapping_add(difference);
                    Some(*word)
                })
                .collect();
            arrays.insert(name, words);
        }
        Ok(SavedOutputs { arrays })
    }
}

//! Random streams derived from (scenario seed, stable key).
//!
//! Every random draw in a run comes from a stream named by a [`StreamKey`] such as
//! `("clock", node)` or `("link", tx, rx, antenna)`. The stream's generator is seeded from a
//! hash of the seed and the key alone, so adding a node, a method or a thread never shifts
//! another stream's numbers.
//!
//! Versioned contract (`STREAM_DERIVATION = "catoa-rng-v1"`): the key is serialised as the
//! label's UTF-8 bytes, a 0xFF separator, then each integer as 8 little-endian bytes; the
//! 64-bit seed and these bytes are hashed with 64-bit FNV-1a, four SplitMix64 outputs of that
//! hash form the 32-byte seed of a `rand_chacha::ChaCha12Rng`. Changing any of this changes
//! every number the simulator produces, so it requires a new version string.

use rand::SeedableRng;
pub use rand_chacha::ChaCha12Rng as StreamRng;

/// The stream-derivation contract's name, recorded in every summary.
pub const STREAM_DERIVATION: &str = "catoa-rng-v1";

#[cfg(test)]
const SNAPSHOT_CLOCK_0_SEED_1: u64 = 16_965_569_898_054_006_882;

/// A stable name of one random stream.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct StreamKey {
    label: &'static str,
    ids: Vec<u64>,
}

impl StreamKey {
    /// A key with only a label.
    pub fn new(label: &'static str) -> Self {
        StreamKey { label, ids: Vec::new() }
    }
    /// Append an integer component (node id, antenna index, period...).
    pub fn with(mut self, id: u64) -> Self {
        self.ids.push(id);
        self
    }
}

/// Shorthand: `key!("link", tx, rx, antenna)`.
#[macro_export]
macro_rules! key {
    ($label:expr $(, $id:expr)* $(,)?) => {
        $crate::rng::StreamKey::new($label)$(.with($id as u64))*
    };
}

fn fnv1a(state: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(state, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The 32-byte generator seed for `key` under scenario seed `seed`.
pub fn derive_seed(seed: u64, key: &StreamKey) -> [u8; 32] {
    let mut h = fnv1a(0xcbf2_9ce4_8422_2325, &seed.to_le_bytes());
    h = fnv1a(h, key.label.as_bytes());
    h = fnv1a(h, &[0xff]);
    for id in &key.ids {
        h = fnv1a(h, &id.to_le_bytes());
    }
    let mut out = [0u8; 32];
    let mut state = h;
    for chunk in out.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    out
}

/// The factory of all streams of one run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RngStreams {
    seed: u64,
}

impl RngStreams {
    /// The streams of one seed.
    pub fn new(seed: u64) -> Self {
        RngStreams { seed }
    }
    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// A fresh generator for `key`; calling twice gives the same sequence.
    pub fn stream(&self, key: &StreamKey) -> StreamRng {
        StreamRng::from_seed(derive_seed(self.seed, key))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    fn first(streams: &RngStreams, k: StreamKey) -> u64 {
        streams.stream(&k).random()
    }

    #[test]
    fn keys_and_seeds_separate_streams() {
        let s = RngStreams::new(7);
        let a = first(&s, key!("clock", 3));
        assert_ne!(a, first(&s, key!("clock", 4)));
        assert_ne!(a, first(&s, key!("hardware", 3)));
        assert_ne!(a, first(&RngStreams::new(8), key!("clock", 3)));
        // The label/integer boundary is part of the key: ("a", 1) is not ("a1").
        assert_ne!(derive_seed(1, &key!("link", 1, 2)), derive_seed(1, &key!("link", 12)));
    }

    #[test]
    fn hash_building_blocks_match_their_published_vectors() {
        // FNV-1a 64 of "a" and the first SplitMix64 output from state 0 (reference values).
        assert_eq!(fnv1a(0xcbf2_9ce4_8422_2325, b"a"), 0xaf63_dc4c_8601_ec8c);
        let mut st = 0u64;
        assert_eq!(splitmix64(&mut st), 0xe220_a839_7b1d_cdaf);
    }

    #[test]
    fn derivation_is_pinned() {
        // A snapshot of catoa-rng-v1 (recorded when the contract was written): if it changes,
        // every simulated number changes, so bump STREAM_DERIVATION and say so.
        let first: u64 = RngStreams::new(1).stream(&key!("clock", 0)).random();
        assert_eq!(first, SNAPSHOT_CLOCK_0_SEED_1);
    }
}

//! The counter-based random stream every sample draws from.
//!
//! Sample `i` of object `o` in a run with seed `s` reads its random numbers from
//! [`Stream::new(s, o, i)`](Stream::new); the numbers are a pure function of
//! `(s, o, i)` and of how many were read before, so any worker, in any order,
//! any number of times, computes the same sample (DESIGN.md, "Determinism").
//!
//! The generator is Philox4x32-10 (Salmon, Moraes, Dror, Shaw 2011, "Parallel
//! random numbers: as easy as 1, 2, 3"), checked against the Random123
//! known-answer vectors.
//!
//! # Data-format contract (layout version 1)
//!
//! Datasets are reproduced from these rules, so they must never change silently:
//!
//! 1. **Object id**: [`object_id`] is FNV-1a 64 of the object's UTF-8 name.
//! 2. **Stream key**: `k = philox4x32_10([o_lo, o_hi, 1, 0], [s_lo, s_hi])[0..2]`,
//!    where `o_lo`/`o_hi` (`s_lo`/`s_hi`) are the low/high 32 bits of the object id
//!    (of the run seed) and the third counter word `1` is [`LAYOUT_VERSION`].
//! 3. **Blocks**: block `j` (a `u64`, from 0) of sample `i` is
//!    `philox4x32_10([j_lo, i_lo, i_hi, j_hi], k)`.
//! 4. **Words**: the `u32` words are read in order: block 0 words 0..3, then block 1, ...
//! 5. **Derived values**: [`Stream::next_u64`] takes two consecutive words,
//!    the first as the low half; [`Stream::next_f64`] is `(next_u64 >> 11) * 2^-53`;
//!    [`Stream::unit_point`] is `K` consecutive `next_f64` values.

/// The version of the stream layout described in the module docs.
pub const LAYOUT_VERSION: u32 = 1;

// Philox4x32 multipliers and Weyl key increments (Salmon et al. 2011, table 2).
const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// One Philox4x32 round: two 32x32->64 multiplies, a swap and a key xor.
#[inline(always)]
fn philox_round(c: [u32; 4], k: [u32; 2]) -> [u32; 4] {
    let p0 = u64::from(PHILOX_M0) * u64::from(c[0]);
    let p1 = u64::from(PHILOX_M1) * u64::from(c[2]);
    [
        ((p1 >> 32) as u32) ^ c[1] ^ k[0],
        p1 as u32,
        ((p0 >> 32) as u32) ^ c[3] ^ k[1],
        p0 as u32,
    ]
}

/// The Philox4x32-10 block function: encrypts `counter` under `key`.
#[inline]
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    c = philox_round(c, k);
    for _ in 1..10 {
        // The key schedule bumps before every round but the first.
        k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
        c = philox_round(c, k);
    }
    c
}

/// Low and high 32-bit halves of a `u64`.
#[inline(always)]
fn split(x: u64) -> (u32, u32) {
    (x as u32, (x >> 32) as u32)
}

/// The Philox key of the streams of one object in one run (contract rule 2).
pub fn stream_key(run_seed: u64, object_id: u64) -> [u32; 2] {
    let (s_lo, s_hi) = split(run_seed);
    let (o_lo, o_hi) = split(object_id);
    let out = philox4x32_10([o_lo, o_hi, LAYOUT_VERSION, 0], [s_lo, s_hi]);
    [out[0], out[1]]
}

/// A stable 64-bit id of an object name: FNV-1a 64 of its UTF-8 bytes (contract rule 1).
pub fn object_id(name: &str) -> u64 {
    const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;
    name.bytes().fold(FNV_OFFSET, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(FNV_PRIME)
    })
}

/// The random numbers of one sample: a Philox4x32-10 stream keyed by (run seed, object id, sample index).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stream {
    key: [u32; 2],
    sample_index: u64,
    /// The index of the next block to generate.
    next_block: u64,
    buf: [u32; 4],
    /// Index of the next unread word of `buf`; 4 when `buf` is used up.
    pos: usize,
}

impl Stream {
    /// The stream of sample `sample_index` of object `object_id` in the run seeded `run_seed`.
    pub fn new(run_seed: u64, object_id: u64, sample_index: u64) -> Self {
        Self::from_key(stream_key(run_seed, object_id), sample_index)
    }

    /// The stream of sample `sample_index` under an already derived key (see [`stream_key`]).
    pub fn from_key(key: [u32; 2], sample_index: u64) -> Self {
        Self {
            key,
            sample_index,
            next_block: 0,
            buf: [0; 4],
            pos: 4,
        }
    }

    /// The sample index this stream belongs to.
    pub fn sample_index(&self) -> u64 {
        self.sample_index
    }

    /// Generates the next block into the buffer (contract rule 3).
    #[inline]
    fn refill(&mut self) {
        let (j_lo, j_hi) = split(self.next_block);
        let (i_lo, i_hi) = split(self.sample_index);
        self.buf = philox4x32_10([j_lo, i_lo, i_hi, j_hi], self.key);
        // 2^64 blocks cannot be consumed; wrapping only keeps this total.
        self.next_block = self.next_block.wrapping_add(1);
        self.pos = 0;
    }

    /// The next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        if self.pos >= 4 {
            self.refill();
        }
        let w = self.buf.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        w
    }

    /// The next 64 random bits: two words, the first one as the low half.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let lo = u64::from(self.next_u32());
        let hi = u64::from(self.next_u32());
        lo | (hi << 32)
    }

    /// A uniform number in `[0, 1)` with 53 random bits (the top bits of [`Self::next_u64`]).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        const TWO_POW_M53: f64 = 1.0 / (1u64 << 53) as f64;
        (self.next_u64() >> 11) as f64 * TWO_POW_M53
    }

    /// A uniform point of `[0, 1)^K`: `K` consecutive [`Self::next_f64`] values.
    #[inline]
    pub fn unit_point<const K: usize>(&mut self) -> [f64; K] {
        std::array::from_fn(|_| self.next_f64())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random123's tests/kat_vectors, the three philox4x32 10 lines: (counter, key, expected).
    const KAT: [([u32; 4], [u32; 2], [u32; 4]); 3] = [
        (
            [0, 0, 0, 0],
            [0, 0],
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8],
        ),
        (
            [u32::MAX; 4],
            [u32::MAX; 2],
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd],
        ),
        (
            [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
            [0xa4093822, 0x299f31d0],
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1],
        ),
    ];

    #[test]
    fn philox_matches_random123_known_answers() {
        for (ctr, key, want) in KAT {
            assert_eq!(
                philox4x32_10(ctr, key),
                want,
                "ctr {ctr:08x?} key {key:08x?}"
            );
        }
    }

    #[test]
    fn fnv1a_matches_published_vectors() {
        assert_eq!(object_id(""), 0xcbf29ce484222325);
        assert_eq!(object_id("a"), 0xaf63dc4c8601ec8c);
        assert_eq!(object_id("foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn stream_follows_the_documented_layout() {
        let (seed, obj, idx) = (
            0x0123_4567_89ab_cdef_u64,
            object_id("mug"),
            0xdead_beef_0042_u64,
        );
        let key = philox4x32_10(
            [obj as u32, (obj >> 32) as u32, LAYOUT_VERSION, 0],
            [seed as u32, (seed >> 32) as u32],
        );
        let key = [key[0], key[1]];
        assert_eq!(stream_key(seed, obj), key);
        let mut s = Stream::new(seed, obj, idx);
        for j in 0u64..3 {
            let block = philox4x32_10(
                [j as u32, idx as u32, (idx >> 32) as u32, (j >> 32) as u32],
                key,
            );
            for w in block {
                assert_eq!(s.next_u32(), w);
            }
        }
        // next_u64 / next_f64 are built from the following words in order.
        let mut words = Stream::new(seed, obj, idx);
        for _ in 0..12 {
            words.next_u32();
        }
        let (a, b) = (u64::from(words.next_u32()), u64::from(words.next_u32()));
        let u = s.next_u64();
        assert_eq!(u, a | (b << 32));
        let (c, d) = (u64::from(words.next_u32()), u64::from(words.next_u32()));
        let f = s.next_f64();
        assert_eq!(f, ((c | (d << 32)) >> 11) as f64 / (1u64 << 53) as f64);
    }

    #[test]
    fn streams_are_deterministic_and_cloneable() {
        let mut a = Stream::new(7, 11, 13);
        let mut b = Stream::new(7, 11, 13);
        let va: Vec<u64> = (0..100).map(|_| a.next_u64()).collect();
        let vb: Vec<u64> = (0..100).map(|_| b.next_u64()).collect();
        assert_eq!(va, vb);
        // A clone mid-way continues identically (e.g. a restarted worker's replay).
        let mut c = a.clone();
        assert_eq!(a.next_f64().to_bits(), c.next_f64().to_bits());
        assert_eq!(a.unit_point::<5>(), c.unit_point::<5>());
    }

    #[test]
    fn different_keys_and_indices_give_different_streams() {
        let first = |seed, obj, idx| {
            let mut s = Stream::new(seed, obj, idx);
            (0..8).map(|_| s.next_u32()).collect::<Vec<_>>()
        };
        let base = first(1, 2, 3);
        let others = [
            first(2, 2, 3),
            first(1, 3, 3),
            first(1, 2, 4),
            first(2, 1, 3), // seed and object swapped
            first(1, 2, 3 + (1 << 32)),
            first(1 << 32, 2, 3),
            first(1, 2 << 32, 3),
        ];
        for (k, o) in others.iter().enumerate() {
            assert_ne!(&base, o, "variant {k}");
            // Not merely different: no word in common at the same position.
            let same = base.iter().zip(o).filter(|(x, y)| x == y).count();
            assert_eq!(same, 0, "variant {k}");
        }
        assert_ne!(stream_key(1, 2), stream_key(2, 1));
    }

    /// Pearson chi-square statistic of observed counts against equal expected counts.
    fn chi_square_uniform(counts: &[u64]) -> f64 {
        let n: u64 = counts.iter().sum();
        let e = n as f64 / counts.len() as f64;
        counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum()
    }

    /// Upper chi-square quantile for `dof` degrees of freedom at p = 1e-4 (Wilson-Hilferty).
    fn chi_square_critical(dof: usize) -> f64 {
        let k = dof as f64;
        let z = 3.719; // standard normal quantile of 1 - 1e-4
        k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
    }

    #[test]
    fn chi_square_rejects_a_skewed_histogram() {
        // Guards the helper itself: a 10 % skew over 64 buckets must be caught.
        let counts: Vec<u64> = (0..64).map(|b| if b < 32 { 1100 } else { 900 }).collect();
        assert!(chi_square_uniform(&counts) > chi_square_critical(63));
    }

    #[test]
    fn f64_values_are_uniform_in_unit_interval() {
        let mut s = Stream::new(42, object_id("knife"), 0);
        let mut counts = vec![0u64; 100];
        for _ in 0..200_000 {
            let x = s.next_f64();
            assert!((0.0..1.0).contains(&x), "{x}");
            counts[(x * 100.0) as usize] += 1;
        }
        assert!(chi_square_uniform(&counts) < chi_square_critical(99));
    }

    #[test]
    fn u32_bytes_are_uniform() {
        let mut s = Stream::new(3, 5, 8);
        let mut counts = vec![0u64; 256];
        for _ in 0..100_000 {
            let w = s.next_u32();
            for shift in [0, 8, 16, 24] {
                counts[((w >> shift) & 0xff) as usize] += 1;
            }
        }
        assert!(chi_square_uniform(&counts) < chi_square_critical(255));
    }

    #[test]
    fn first_values_across_sample_indices_are_uniform_and_uncorrelated() {
        // Workers read the first few values of consecutive indices: those must
        // look independent too, not only the values within one stream.
        let key = stream_key(99, object_id("hammer"));
        let n = 50_000;
        let pts: Vec<[f64; 3]> = (0..n)
            .map(|i| Stream::from_key(key, i).unit_point::<3>())
            .collect();
        let mut counts = vec![0u64; 512];
        for p in &pts {
            let b = |x: f64| ((x * 8.0) as usize).min(7);
            counts[b(p[0]) * 64 + b(p[1]) * 8 + b(p[2])] += 1;
        }
        assert!(chi_square_uniform(&counts) < chi_square_critical(511));
        // Lag-1 correlation between consecutive indices.
        let xs: Vec<f64> = pts.iter().map(|p| p[0]).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
        let cov = xs
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>();
        // |r| < 5 / sqrt(n) is a 5-sigma bound for independent values.
        assert!((cov / var).abs() < 5.0 / (n as f64).sqrt());
    }

    #[test]
    fn unit_point_is_in_the_half_open_cube() {
        let mut s = Stream::new(0, 0, 0);
        for _ in 0..10_000 {
            let p = s.unit_point::<6>();
            assert!(p.iter().all(|x| (0.0..1.0).contains(x)));
        }
    }
}

//! The project's one random source: xoshiro256++ with Box-Muller normals.
//!
//! Written out (30 lines) rather than taken from a crate so that its stream is fixed forever
//! (runs stay reproducible across dependency upgrades) and its whole state is five plain numbers
//! that a checkpoint can store.

/// A seeded pseudo-random generator. Same seed, same stream, on every machine.
#[derive(Clone, Debug, PartialEq)]
pub struct Rng {
    s: [u64; 4],
    /// Box-Muller makes normals in pairs; the second waits here.
    spare_normal: Option<f64>,
}

impl Rng {
    /// Seeds the four state words through SplitMix64, as the xoshiro authors recommend.
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        Rng {
            s: [next(), next(), next(), next()],
            spare_normal: None,
        }
    }

    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [low, high).
    pub fn uniform_in(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.uniform()
    }

    /// Uniform index in [0, n), without modulo bias worth measuring (n << 2^64).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n as u128) >> 64) as usize
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare_normal.take() {
            return z;
        }
        // 1 - uniform() lies in (0, 1]: the log is finite.
        let r = (-2.0 * (1.0 - self.uniform()).ln()).sqrt();
        let theta = std::f64::consts::TAU * self.uniform();
        self.spare_normal = Some(r * theta.sin());
        r * theta.cos()
    }

    /// A child generator with an independent stream, for handing to a sub-component.
    pub fn fork(&mut self) -> Rng {
        Rng::new(self.next_u64())
    }

    /// The whole state as six words, for checkpoints: the four xoshiro words, then 1 and the
    /// waiting normal's bits, or 0 and 0 when none waits.
    pub fn to_words(&self) -> [u64; 6] {
        let [a, b, c, d] = self.s;
        match self.spare_normal {
            Some(z) => [a, b, c, d, 1, z.to_bits()],
            None => [a, b, c, d, 0, 0],
        }
    }

    /// The generator `to_words` described; `None` for words no generator has (the all-zero
    /// xoshiro state, which never leaves zero, or a bad flag).
    pub fn from_words(words: [u64; 6]) -> Option<Rng> {
        let s = [words[0], words[1], words[2], words[3]];
        let spare_normal = match (words[4], words[5]) {
            (0, 0) => None,
            (1, bits) => Some(f64::from_bits(bits)),
            _ => return None,
        };
        (s != [0; 4]).then_some(Rng { s, spare_normal })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_moments_match_a_standard_normal() {
        let mut rng = Rng::new(7);
        let n = 200_000;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for _ in 0..n {
            let z = rng.normal();
            sum += z;
            sum_sq += z * z;
        }
        let mean = sum / n as f64;
        let var = sum_sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
    }

    #[test]
    fn same_seed_same_stream_other_seed_other_stream() {
        let a: Vec<u64> = (0..4)
            .scan(Rng::new(1), |r, _| Some(r.next_u64()))
            .collect();
        let b: Vec<u64> = (0..4)
            .scan(Rng::new(1), |r, _| Some(r.next_u64()))
            .collect();
        let c: Vec<u64> = (0..4)
            .scan(Rng::new(2), |r, _| Some(r.next_u64()))
            .collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn words_restore_the_stream_with_its_waiting_normal() {
        let mut rng = Rng::new(5);
        rng.normal(); // leaves the pair's second normal waiting
        let mut copy = Rng::from_words(rng.to_words()).unwrap();
        assert_eq!(rng.to_words()[4], 1);
        assert_eq!(
            [rng.normal(), rng.normal(), rng.uniform()],
            [copy.normal(), copy.normal(), copy.uniform()]
        );
        assert_eq!(Rng::from_words([0, 0, 0, 0, 0, 0]), None);
        assert_eq!(Rng::from_words([1, 2, 3, 4, 2, 0]), None);
    }

    #[test]
    fn below_stays_in_range_and_covers_it() {
        let mut rng = Rng::new(3);
        let mut seen = [0usize; 5];
        for _ in 0..10_000 {
            seen[rng.below(5)] += 1;
        }
        assert!(seen.iter().all(|&c| c > 1_800 && c < 2_200), "{seen:?}");
    }
}

//! Seeding: every draw of the simulator comes from a `StdRng` seeded from the person's
//! seed, a tag naming what is drawn and the caller's seed, so results are reproducible
//! and independent of call order.
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// FNV-1a of a name: a tag that is stable across builds and platforms.
pub fn tag(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// A generator for `(person, what, seed)`.
pub fn rng(person: u64, what: u64, seed: u64) -> StdRng {
    StdRng::seed_from_u64(splitmix64(splitmix64(person ^ splitmix64(what)) ^ seed))
}

/// One standard normal draw.
pub fn normal(rng: &mut StdRng) -> f64 {
    StandardNormal.sample(rng)
}

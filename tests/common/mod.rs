//! Shared fixtures of the integration tests: the reference vectors of
//! `shared/vectors/reference_states.json` (an independent implementation of SPEC), copied
//! into `tests/data/` so the suite runs anywhere, and small comparison helpers.
#![allow(dead_code)]

use serde_json::Value;

/// The reference vectors.
pub fn reference() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/reference_states.json"
    );
    let text = std::fs::read_to_string(path).expect("tests/data/reference_states.json");
    serde_json::from_str(&text).expect("reference JSON")
}

/// A JSON array of numbers as a Vec.
pub fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// `|a - b| <= tol * max(1, |b|)` for every entry, with a message naming the entry.
pub fn assert_close_rel(what: &str, got: &[f64], want: &[f64], tol: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let err = (g - w).abs() / w.abs().max(1.0);
        assert!(
            err <= tol,
            "{what}[{i}]: got {g}, want {w} (rel err {err:e} > {tol:e})"
        );
    }
}

/// Deterministic pseudo-random numbers (xorshift64*), for property tests without a crate.
pub struct Rng(pub u64);

impl Rng {
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

//! How many sample intervals a gait gets per phase when only the single-support count is
//! chosen (`fbknee evaluate --samples N`, `fbknee.Gait(samples=N)`): one rule for every
//! front end.

use crate::error::Result;
use crate::gait::Gait;

/// Intervals per double-support phase that go with `ss` per single-support phase: a
/// quarter of them rounded up to an even number (32 gives the default 8, 12 gives 4, 44
/// gives 12).
pub fn double_support_samples(ss: usize) -> usize {
    let ds = ss.div_ceil(4);
    ds + ds % 2
}

impl Gait {
    /// The same gait with `ss` intervals per single-support phase and
    /// [`double_support_samples`]`(ss)` per double-support phase. `ss` must be a positive
    /// multiple of 4, at most [`crate::model::MAX_SAMPLES`]: else an `InvalidParameter`
    /// on `samples`.
    pub fn with_ss_samples(self, ss: usize) -> Result<Gait> {
        let ds = double_support_samples(ss);
        crate::model::check_samples("samples", ss, "samples_ds", ds)?;
        self.with_samples(ss, ds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gait::GaitKind;
    use crate::Error;

    #[test]
    fn double_support_gets_a_quarter_rounded_up_to_even() {
        for (ss, ds) in [
            (4, 2),
            (12, 4),
            (16, 4),
            (20, 6),
            (32, 8),
            (40, 10),
            (44, 12),
        ] {
            assert_eq!(double_support_samples(ss), ds, "{ss}");
        }
        assert_eq!(double_support_samples(64), 16);
    }

    #[test]
    fn single_support_counts_are_checked_under_their_name() {
        let g = Gait::new(&crate::Model::default(), GaitKind::Two, 0.6).unwrap();
        let s = g.clone().with_ss_samples(12).unwrap();
        assert_eq!((s.settings().samples_ss, s.settings().samples_ds), (12, 4));
        for bad in [0, 2, 6, 1028] {
            assert!(matches!(
                g.clone().with_ss_samples(bad),
                Err(Error::InvalidParameter { field, .. }) if field == "samples"
            ));
        }
    }
}

//! The reductions: maxima and minima to the bit, the sums (in lanes) to rounding.

use super::*;

proptest! {
    #![proptest_config(config())]

    #[test]
    fn reductions_match_serial(seed: u64, n in 1usize..2000) {
        agree(seed, n, |v| unsafe {
            vec![
                sys::N_VMaxNorm(v[0]),
                sys::N_VMin(v[0]),
                sys::N_VMinQuotient(v[0], v[1]),
                sys::N_VMinQuotient(v[0], v[3]),
                sys::N_VGetLength(v[0]) as f64,
            ]
        })?;
        agree_within(seed, n, SUM_TOL, |v| unsafe {
            vec![
                sys::N_VDotProd(v[0], v[1]),
                sys::N_VWrmsNorm(v[0], v[4]),
                sys::N_VWrmsNormMask(v[0], v[4], v[5]),
                sys::N_VWL2Norm(v[0], v[4]),
                sys::N_VL1Norm(v[0]),
            ]
        })?;
    }
}

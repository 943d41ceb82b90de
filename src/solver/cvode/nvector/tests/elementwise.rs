//! The element-wise operations, every special case of `N_VLinearSum` and every aliasing.

use super::*;

proptest! {
    #![proptest_config(config())]

    #[test]
    fn linear_sum_matches_serial(seed: u64, n in 0usize..70) {
        for (a, b) in SCALARS {
            // z distinct, z = x, z = y, and x = y = z.
            for (x, y, z) in [(0, 1, 2), (0, 1, 0), (0, 1, 1), (3, 3, 3)] {
                agree(seed, n, |v| { unsafe { sys::N_VLinearSum(a, v[x], b, v[y], v[z]) }; vec![] })?;
            }
        }
    }

    #[test]
    fn elementwise_ops_match_serial(seed: u64, n in 0usize..70) {
        for (x, z) in [(0, 1), (0, 0)] {
            for c in [1.0, -1.0, 0.3] {
                agree(seed, n, |v| { unsafe { sys::N_VScale(c, v[x], v[z]) }; vec![] })?;
                agree(seed, n, |v| { unsafe { sys::N_VAddConst(v[x], c, v[z]) }; vec![] })?;
                agree(seed, n, |v| { unsafe { sys::N_VCompare(c, v[x], v[z]) }; vec![] })?;
            }
            agree(seed, n, |v| { unsafe { sys::N_VAbs(v[x], v[z]) }; vec![] })?;
            agree(seed, n, |v| { unsafe { sys::N_VInv(v[x], v[z]) }; vec![] })?;
            agree(seed, n, |v| vec![unsafe { sys::N_VInvTest(v[x], v[z]) } as f64])?;
            agree(seed, n, |v| vec![unsafe { sys::N_VInvTest(v[4], v[z]) } as f64])?;
            agree(seed, n, |v| { unsafe { sys::N_VProd(v[x], v[2], v[z]) }; vec![] })?;
            agree(seed, n, |v| { unsafe { sys::N_VDiv(v[x], v[4], v[z]) }; vec![] })?;
        }
        agree(seed, n, |v| { unsafe { sys::N_VConst(0.7, v[0]) }; vec![] })?;
        agree(seed, n, |v| vec![unsafe { sys::N_VConstrMask(v[5], v[0], v[1]) } as f64])?;
    }
}

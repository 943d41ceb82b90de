//! The deferred sums and the predictor triangle against the same sums one by one in C.

use super::super::deferred::FUSED;
use super::*;
use std::cell::Cell;

proptest! {
    #![proptest_config(config())]

    #[test]
    fn deferred_sums_match_serial(seed: u64, n in 0usize..70, q in 1usize..=6, cut in 0usize..22) {
        // CVODE's predictor on z_0 … z_q (q = 6 is past the fused orders), with a read
        // after `cut` of the sums (a cut past the last sum reads nothing in between),
        // then the next step's triangle and a sum on other vectors, deferred too.
        let predictor = |v: &[N_Vector], z: &[usize], cut: usize| {
            let mut reads = vec![];
            let sums = (1..=q).flat_map(|k| (k..=q).rev().map(move |j| (j - 1, j)));
            for (i, (a, b)) in sums.enumerate() {
                if i == cut {
                    reads.push(unsafe { sys::N_VDotProd(v[z[0]], v[z[1]]) });
                }
                unsafe { sys::N_VLinearSum(1.0, v[z[a]], 1.0, v[z[b]], v[z[a]]) };
            }
            reads.push(unsafe { sys::N_VDotProd(v[z[0]], v[z[q]]) });
            reads
        };
        let order: Vec<usize> = (0..=q).map(|j| (j + 2) % (q + 1)).collect();
        // Triangles fused (of order 2 or more) in the uncut predictor on our vectors.
        let fused = Cell::new(None);
        agree_within(seed, n.max(1), 1e-13, |v| {
            let more = (0..7).map(|_| unsafe { sys::N_VClone(v[0]) }).collect::<Vec<_>>();
            let mut all = v.to_vec();
            all.extend(&more);
            for (k, &w) in more.iter().enumerate() {
                unsafe { sys::N_VLinearSum(0.5, v[k % 4], 0.25, v[(k + 1) % 4], w) };
            }
            let z: Vec<usize> = order.iter().map(|&j| 6 + j).collect();
            let mut reads = predictor(&all, &z, cut);
            let before = FUSED.with(Cell::get);
            reads.extend(predictor(&all, &z, usize::MAX));
            if fused.get().is_none() {
                fused.set(Some(FUSED.with(Cell::get) - before));
            }
            unsafe { sys::N_VLinearSum(1.0, v[0], 1.0, v[1], v[0]) };
            reads.extend(z.iter().map(|&j| unsafe { sys::N_VDotProd(all[j], all[j]) }));
            more.iter().for_each(|&w| unsafe { sys::N_VDestroy(w) });
            reads
        })?;
        // Past order 5 the list fills before the triangle ends; parts of it may be fused.
        if q <= 5 {
            prop_assert_eq!(fused.get(), Some(usize::from(q > 1)));
        }
    }
}

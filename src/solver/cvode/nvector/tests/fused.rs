//! The fused and vector-array operations, with z aliasing their inputs as CVODE lets it.

use super::*;
use std::ffi::c_int;
use std::ptr::null_mut;

proptest! {
    #![proptest_config(config())]

    #[test]
    fn fused_ops_match_serial(seed: u64, n in 0usize..1200) {
        let c = [1.0, 0.5, -1.0, 2.0, 0.25];
        let dots = [0.0; 4];
        for nvec in [1, 2, 3, 5] {
            // z distinct from the X, and z = X[0] with c_0 = 1 and with c_0 ≠ 1.
            for (z, c0) in [(5, 1.0), (0, 1.0), (0, 3.0)] {
                agree(seed, n, |v| {
                    let mut c = c;
                    c[0] = c0;
                    let mut x: Vec<_> = v[..nvec].to_vec();
                    unsafe { sys::N_VLinearCombination(nvec as c_int, c.as_mut_ptr(), x.as_mut_ptr(), v[z]) };
                    vec![]
                })?;
            }
        }
        for nvec in [1, 2] {
            // Z distinct from Y, and Z = Y; x as drawn, x = 0 (whose pass is skipped), and x
            // zero but in a window of up to 17 elements (only whose span is visited).
            let lo = (seed % (n as u64 + 1)) as usize;
            let window = lo..n.min(lo + 1 + (seed / 7 % 17) as usize);
            for (ys, zs) in [([1, 2], [3, 5]), ([1, 2], [1, 2])] {
                for x_kind in ["drawn", "zero", "window"] {
                    agree(seed, n, |v| {
                        let mut a = c;
                        let mut y: Vec<_> = ys[..nvec].iter().map(|&k| v[k]).collect();
                        let mut z: Vec<_> = zs[..nvec].iter().map(|&k| v[k]).collect();
                        unsafe {
                            if x_kind == "zero" {
                                sys::N_VConst(0.0, v[0]);
                            } else if x_kind == "window" && n > 0 {
                                let x = std::slice::from_raw_parts_mut(sys::N_VGetArrayPointer(v[0]), n);
                                x.iter_mut().enumerate().filter(|(i, _)| !window.contains(i)).for_each(|(_, e)| *e = 0.0);
                            }
                            sys::N_VScaleAddMulti(nvec as c_int, a.as_mut_ptr(), v[0], y.as_mut_ptr(), z.as_mut_ptr())
                        };
                        vec![]
                    })?;
                }
            }
        }
        for nvec in [1, 4] {
            agree_within(seed, n, SUM_TOL, |v| {
                let mut y: Vec<_> = v[1..1 + nvec].to_vec();
                let mut d = dots;
                unsafe { sys::N_VDotProdMulti(nvec as c_int, v[0], y.as_mut_ptr(), d.as_mut_ptr()) };
                d.to_vec()
            })?;
        }
    }

    /// The one-pass multiple dot product sums each product exactly as the single one.
    #[test]
    fn dot_prod_multi_is_dot_prod(seed: u64, n in 0usize..1200) {
        let ctx = Context::new().unwrap();
        let v: Vec<Vector> = inputs(seed, n).iter().map(|d| Vector::new(d, &ctx, true).unwrap()).collect();
        let mut y: Vec<_> = v[1..5].iter().map(|v| v.0).collect();
        let mut d = [0.0; 4];
        // SAFETY: live vectors of one length, four outputs.
        prop_assert_eq!(unsafe { sys::N_VDotProdMulti(4, v[0].0, y.as_mut_ptr(), d.as_mut_ptr()) }, 0);
        for (k, &yk) in y.iter().enumerate() {
            // SAFETY: as above.
            prop_assert_eq!(d[k].to_bits(), unsafe { sys::N_VDotProd(v[0].0, yk) }.to_bits());
        }
    }

    #[test]
    fn vector_array_ops_match_serial(seed: u64, n in 0usize..1200) {
        for nvec in [1usize, 2] {
            let (xs, ys, zs) = (&[0usize, 1][..nvec], &[2usize, 3][..nvec], &[4usize, 5][..nvec]);
            let pick = |v: &[N_Vector], ks: &[usize]| ks.iter().map(|&k| v[k]).collect::<Vec<_>>();
            for (a, b) in SCALARS {
                // Z distinct, Z = X, Z = Y.
                for z in [zs, xs, ys] {
                    agree(seed, n, |v| {
                        let (mut x, mut y, mut z) = (pick(v, xs), pick(v, ys), pick(v, z));
                        unsafe { sys::N_VLinearSumVectorArray(nvec as c_int, a, x.as_mut_ptr(), b, y.as_mut_ptr(), z.as_mut_ptr()) };
                        vec![]
                    })?;
                }
            }
            for z in [zs, xs] {
                agree(seed, n, |v| {
                    let (mut c, mut x, mut z) = ([-1.0, 0.3], pick(v, xs), pick(v, z));
                    unsafe { sys::N_VScaleVectorArray(nvec as c_int, c.as_mut_ptr(), x.as_mut_ptr(), z.as_mut_ptr()) };
                    vec![]
                })?;
            }
            agree(seed, n, |v| {
                let mut z = pick(v, zs);
                unsafe { sys::N_VConstVectorArray(nvec as c_int, -0.4, z.as_mut_ptr()) };
                vec![]
            })?;
            agree_within(seed, n.max(1), SUM_TOL, |v| {
                let (mut x, mut w, mut nrm) = (pick(v, xs), vec![v[4]; nvec], [0.0; 2]);
                unsafe {
                    sys::N_VWrmsNormVectorArray(nvec as c_int, x.as_mut_ptr(), w.as_mut_ptr(), nrm.as_mut_ptr());
                    let mut masked = [0.0; 2];
                    sys::N_VWrmsNormMaskVectorArray(nvec as c_int, x.as_mut_ptr(), w.as_mut_ptr(), v[5], masked.as_mut_ptr());
                    vec![nrm[0], nrm[1], masked[0], masked[1]]
                }
            })?;
            for nsum in [1usize, 2, 3] {
                // Z[j][i] = a_j X[i] + Y[j][i]: Y and Z are nsum rows of nvec vectors.
                agree(seed, n, |v| {
                    let mut a = [0.5, -1.0, 2.0];
                    let mut x = pick(v, xs);
                    let mut rows_y: Vec<Vec<N_Vector>> = (0..nsum).map(|j| vec![v[2 + j % 2]; nvec]).collect();
                    let mut rows_z: Vec<Vec<N_Vector>> = (0..nsum).map(|j| vec![v[4 + j % 2]; nvec]).collect();
                    let mut y: Vec<*mut N_Vector> = rows_y.iter_mut().map(|r| r.as_mut_ptr()).collect();
                    let mut z: Vec<*mut N_Vector> = rows_z.iter_mut().map(|r| r.as_mut_ptr()).collect();
                    let code = unsafe {
                        sys::N_VScaleAddMultiVectorArray(nvec as c_int, nsum as c_int, a.as_mut_ptr(), x.as_mut_ptr(), y.as_mut_ptr(), z.as_mut_ptr())
                    };
                    vec![code as f64]
                })?;
                // Z[i] = Σ_j c_j X[j][i], with Z distinct and with Z = X[0].
                for z in [zs, &[0usize, 1][..nvec]] {
                    agree(seed, n, |v| {
                        let mut c = [1.0, -0.5, 3.0];
                        let mut rows: Vec<Vec<N_Vector>> =
                            (0..nsum).map(|j| (0..nvec).map(|i| v[(j + i) % 4]).collect()).collect();
                        let mut x: Vec<*mut N_Vector> = rows.iter_mut().map(|r| r.as_mut_ptr()).collect();
                        let mut z = pick(v, z);
                        let code = unsafe {
                            sys::N_VLinearCombinationVectorArray(nvec as c_int, nsum as c_int, c.as_mut_ptr(), x.as_mut_ptr(), z.as_mut_ptr())
                        };
                        vec![code as f64]
                    })?;
                }
            }
        }
    }
}

#[test]
fn fused_ops_reject_empty_arrays() {
    let ctx = Context::new().unwrap();
    let v = Vector::new(&[1.0, 2.0], &ctx, true).unwrap();
    let mut c = [1.0];
    let mut z = [v.0];
    // SAFETY: live vectors (SUNDIALS dispatches on the first); nvec = 0 is invalid
    // input that the ops must refuse.
    assert_eq!(unsafe { sys::N_VLinearCombination(0, c.as_mut_ptr(), null_mut(), v.0) }, -1);
    assert_eq!(unsafe { sys::N_VConstVectorArray(0, 1.0, z.as_mut_ptr()) }, -1);
    assert_eq!(v.as_slice(), [1.0, 2.0]);
}

//! Each operation against Debian's `N_VNew_Serial`, fused and array operations enabled,
//! through SUNDIALS' generic `N_V*` entry points, one file for each of the vector's, and a
//! whole ERKStep integration on both (`erkstep`).

// Every unsafe block in the tests calls a vector operation on live vectors of one length, made
// by `agree` and `agree_within` below: one reason, said once here rather than at each of the calls.
#![allow(clippy::undocumented_unsafe_blocks)]

mod content;
mod deferred;
mod elementwise;
mod erkstep;
mod fused;
mod reductions;

use crate::solver::cvode::{Context, Vector};
use proptest::prelude::*;
use sundials_sys as sys;
use sys::N_Vector;

/// The cases each property test draws.
fn config() -> ProptestConfig {
    ProptestConfig { cases: 48, ..ProptestConfig::default() }
}

/// Six vectors of length n: four with entries in [−2, 2] (some exactly 0, ±1),
/// positive weights, and a constraint/mask vector with entries in {−2, −1, 0, 1, 2}.
fn inputs(seed: u64, n: usize) -> Vec<Vec<f64>> {
    let mut state = seed | 1;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut v: Vec<Vec<f64>> = (0..4)
        .map(|_| {
            (0..n)
                .map(|_| match (next() * 10.0) as u32 {
                    0 => 0.0,
                    1 => 1.0,
                    2 => -1.0,
                    _ => 4.0 * next() - 2.0,
                })
                .collect()
        })
        .collect();
    v.push((0..n).map(|_| 0.1 + next()).collect());
    v.push((0..n).map(|_| (5.0 * next()).floor() - 2.0).collect());
    v
}

/// Equal to the bit (NaNs aside): the kernels repeat the C code's arithmetic.
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Runs `op` on our vectors and on Debian's serial ones made from the same inputs and
/// checks that every vector's final contents agree to the bit, and the returned scalars
/// too.
fn agree(seed: u64, n: usize, op: impl Fn(&[N_Vector]) -> Vec<f64>) -> Result<(), TestCaseError> {
    agree_within(seed, n, 0.0, op)
}

/// As [`agree`], but the returned scalars (sums, which we add in lanes) need only agree
/// to `tol` relative to 1 + |Debian's|: a lost, doubled or misplaced term is off by far
/// more than the rounding of sums of fewer than 2000 terms of size at most 4.
fn agree_within(seed: u64, n: usize, tol: f64, op: impl Fn(&[N_Vector]) -> Vec<f64>) -> Result<(), TestCaseError> {
    let ctx = Context::new().unwrap();
    let data = inputs(seed, n);
    let make = |rust: bool| -> Vec<Vector> { data.iter().map(|d| Vector::new(d, &ctx, rust).unwrap()).collect() };
    let (ours, debian) = (make(true), make(false));
    for v in &debian {
        // SAFETY: a live serial vector.
        prop_assert_eq!(unsafe { sys::N_VEnableFusedOps_Serial(v.0, 1) }, 0);
    }
    let handles = |vs: &[Vector]| vs.iter().map(|v| v.0).collect::<Vec<_>>();
    let (r_ours, r_debian) = (op(&handles(&ours)), op(&handles(&debian)));
    prop_assert_eq!(r_ours.len(), r_debian.len());
    for (k, (a, b)) in r_ours.iter().zip(&r_debian).enumerate() {
        let close = same(*a, *b) || (a - b).abs() <= tol * (1.0 + b.abs());
        prop_assert!(close, "result {}: {} vs {}", k, a, b);
    }
    for (k, (a, b)) in ours.iter().zip(&debian).enumerate() {
        for (i, (x, y)) in a.as_slice().iter().zip(b.as_slice()).enumerate() {
            prop_assert!(same(*x, *y), "vector {} entry {}: {} vs {}", k, i, x, y);
        }
    }
    Ok(())
}

/// See [`agree_within`].
const SUM_TOL: f64 = 1e-12;

/// Scalars that hit every special case of the C kernels.
const SCALARS: [(f64, f64); 9] =
    [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (2.5, 2.5), (2.5, -2.5), (0.3, 1.0), (-1.0, 0.7), (0.3, 0.7), (0.0, 0.0)];

//! The check of `grainsort::verify`'s error estimates against converged runs (16N, rtol
//! 1e-11) on the scenes of docs/stability.md, "Error estimates": prints its table as
//! Markdown. tests/verify.rs runs a subset of it.
//!
//! `cargo run --release --example verify_bracket [K]` (K: only the K-th scene, from 0)

#[path = "../tests/common/bracket.rs"]
mod bracket;

fn main() {
    println!("| scene | quantity | estimated (spatial, temporal) | true error | ratio |");
    println!("|---|---|---|---|---|");
    let mut worst: f64 = 1.0;
    let only: Option<usize> = std::env::args().nth(1).and_then(|a| a.parse().ok());
    for (i, scene) in bracket::scenes().into_iter().enumerate() {
        if only.is_some_and(|k| k != i) {
            continue;
        }
        for r in bracket::check(&scene) {
            let ratio = r.ratio();
            worst = worst.max(ratio.max(1.0 / ratio));
            println!(
                "| {} | {} | {:.2e} ({:+.1e}, {:+.1e}) | {:.2e} | {:.2} |",
                r.scene, r.quantity, r.estimated, r.spatial, r.temporal, r.true_error, ratio
            );
        }
    }
    println!("\nworst factor between estimated and true error: {worst:.2}");
}

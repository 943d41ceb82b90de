//! Work-precision benchmark (issue #3): `cargo bench --bench work_precision`.
//!
//! Sweeps rtol = 1e-3 … 1e-11 (atol = 1e-3·rtol) for every method on four scenes, dry and
//! wet, and measures each run against `bdf-band` at rtol = atol = 1e-12 on the same grid
//! (grainsort::compare). Tolerances are visited from the default outwards, and a method
//! is not run further from the default than its first budget overrun in each direction. Then a spatial-convergence study against a fine grid. Writes
//! `work_precision.csv`, `spatial_convergence.csv`, `work_precision.svg` and
//! `work_precision.md` into docs/benchmarks/. Last, the wrapper's overhead: the C program
//! benches/c/cvode_band.c, built here with `cc`, drives the same CVODE on the same
//! discretisation, side by side with grainsort's `bdf-band`.
//!
//! Environment: `WP_BUDGET` seconds per run (default 30); `WP_QUICK=1` for a small
//! smoke run (three tolerances, grids a quarter the size, written to target/wp-quick/).

use grainsort::compare::{extrapolated_steps, run_method, MethodRun, Reference, Status};
use grainsort::discretise::FiniteVolume;
use grainsort::solver::{integrate, integrator, BandSink, Options, Problem, RhsError};
use grainsort::model::Model;
use grainsort::scene::{ProfileOutput, Spacing};
use grainsort::solver::Method;
use grainsort::{simulate, Scene};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The default tolerances, at which targets 1–3 and 5 are judged.
const DEFAULT_RTOL: f64 = 1e-6;

#[derive(Clone, Copy)]
enum Horizon {
    /// To 99 % sorting progress.
    Progress,
    /// To a fixed τ far past the time the steady state is reached.
    Long(f64),
}

#[derive(Clone, Copy)]
struct Case {
    model: Model,
    slope: f64,
    cells: usize,
    horizon: Horizon,
}

impl Case {
    fn label(&self) -> String {
        let model = if self.model == Model::Dry { "dry" } else { "wet" };
        let horizon = match self.horizon {
            Horizon::Progress => "99 %".to_string(),
            Horizon::Long(end) => format!("τ = {end:.0e}"),
        };
        format!("{model} {}° N={} {horizon}", self.slope, self.cells)
    }

    fn scene(&self) -> Scene {
        let mut s = Scene { model: self.model, slope_deg: self.slope, ..Scene::default() };
        s.grid.cells = self.cells;
        // Log-spaced outputs from τ = 100 (the centroid trajectory) to 10⁶.
        s.time.end = 1e6;
        s.time.output_count = Some(100);
        s.time.spacing = Spacing::Log;
        match self.horizon {
            Horizon::Progress => s.time.stop_at_progress = Some(0.99),
            Horizon::Long(end) => s.time.end = end,
        }
        s.output.profiles = ProfileOutput::None;
        s.resolved()
    }
}

/// One run of the sweep, measured.
struct Row {
    case: usize,
    rtol: Option<f64>,
    run: MethodRun,
    cpu_seconds: f64,
}

/// CPU time of this process (user + system), from /proc, in seconds.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are the 14th and 15th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest.split_whitespace().skip(11).take(2).filter_map(|v| v.parse().ok()).collect();
    f.iter().sum::<f64>() / 100.0
}

/// Runs one method; short runs are repeated and the fastest wall time kept, because the
/// machine is shared and the counters do not change.
fn measure(scene: &Scene, method: Method, budget: f64) -> (MethodRun, f64) {
    let cpu0 = cpu_seconds();
    let mut run = run_method(scene, method, Some(budget)).expect("valid scene");
    let mut repeats = 1;
    while run.status == Status::Completed && run.wall_seconds * (repeats as f64) < 1.0 && repeats < 3 {
        let again = run_method(scene, method, Some(budget)).expect("valid scene");
        assert_eq!(again.stats.steps, run.stats.steps, "{method}: a repeated run takes other steps");
        run.wall_seconds = run.wall_seconds.min(again.wall_seconds);
        repeats += 1;
    }
    (run, (cpu_seconds() - cpu0) / repeats as f64)
}

fn main() {
    let quick = std::env::var_os("WP_QUICK").is_some();
    let budget: f64 = std::env::var("WP_BUDGET").ok().and_then(|v| v.parse().ok()).unwrap_or(if quick { 5.0 } else { 30.0 });
    let out: PathBuf = if quick { "target/wp-quick".into() } else { "docs/benchmarks".into() };
    std::fs::create_dir_all(&out).expect("output directory");
    let scale = if quick { 4 } else { 1 };
    // From the default outwards, loosening then tightening: in each direction a method
    // stops at its first budget overrun, and the default-tolerance run is always there.
    let exponents: Vec<i32> = if quick { vec![6, 4, 8] } else { vec![6, 5, 4, 3, 7, 8, 9, 10, 11] };
    let rtols: Vec<f64> = exponents.iter().map(|k| format!("1e-{k}").parse().expect("a number")).collect();

    let mut cases = Vec::new();
    for model in [Model::Dry, Model::Wet] {
        for (slope, cells, horizon) in [
            (25.0, 200, Horizon::Progress),
            (20.0, 400, Horizon::Progress),
            (15.0, 1000, Horizon::Progress),
            (15.0, 1000, Horizon::Long(1e6)),
        ] {
            cases.push(Case { model, slope, cells: cells / scale, horizon });
        }
    }

    let mut rows: Vec<Row> = Vec::new();
    for (ci, case) in cases.iter().enumerate() {
        let scene = case.scene();
        let first = rows.len();
        for method in Method::ALL {
            // explicit-fixed does not use the tolerances: one run.
            let tolerances: Vec<Option<f64>> =
                if method == Method::ExplicitFixed { vec![None] } else { rtols.iter().map(|&r| Some(r)).collect() };
            let mut skip_looser = false;
            for rtol in tolerances {
                let looser = rtol.is_some_and(|r| r > DEFAULT_RTOL);
                if looser && skip_looser {
                    continue;
                }
                let mut s = scene.clone();
                if let Some(r) = rtol {
                    s.solver.rtol = r;
                    s.solver.atol = 1e-3 * r;
                }
                let (run, cpu_seconds) = measure(&s, method, budget);
                eprintln!(
                    "{} {method} rtol {}: {} steps, {:.3} s, {}",
                    case.label(),
                    rtol.map_or("–".into(), |r| format!("{r:e}")),
                    run.stats.steps,
                    run.wall_seconds,
                    run.outcome
                );
                let over = run.status == Status::BudgetExceeded;
                rows.push(Row { case: ci, rtol, run, cpu_seconds });
                if over && looser {
                    skip_looser = true;
                } else if over && rtol.is_some_and(|r| r < DEFAULT_RTOL) {
                    break;
                }
            }
        }
        let runs: Vec<MethodRun> = rows[first..].iter().map(|r| r.run.clone()).collect();
        match Reference::new(&scene, &runs) {
            Ok(reference) => {
                rows[first..].iter_mut().for_each(|r| reference.measure(&mut r.run));
                let (steps, wall) = reference.cost();
                eprintln!("{}: reference {steps} steps, {wall:.2} s", case.label());
            }
            Err(e) => eprintln!("{}: the reference failed: {e}", case.label()),
        }
    }

    let convergence = spatial_convergence(if quick { &[25, 50, 100] } else { &[50, 100, 200, 400, 800, 1600] }, if quick { 800 } else { 6400 });

    let overhead = c_overhead(if quick { &[(25.0, 50, 1477.0)] } else { &[(25.0, 200, 1477.0), (15.0, 1000, 1.5e4)] });

    write_csv(&out.join("work_precision.csv"), &cases, &rows);
    write_convergence_csv(&out.join("spatial_convergence.csv"), &convergence);
    plot(&out.join("work_precision.svg"), &cases, &rows).expect("SVG written");
    let md = markdown(&cases, &rows, &convergence, &overhead, budget);
    std::fs::write(out.join("work_precision.md"), md).expect("markdown written");
    eprintln!("wrote {}/work_precision.{{csv,svg,md}} and spatial_convergence.csv", out.display());
}

/// Error of each grid against the fine one, per model: (model, cells, X error, z_A error).
type Convergence = Vec<(Model, usize, f64, f64)>;

/// X at τ = 500 (mid-sorting at 25°) on nested uniform grids at tight tolerance, against
/// the fine grid interpolated linearly to the coarse centres.
fn spatial_convergence(grids: &[usize], fine: usize) -> Convergence {
    let solve = |model: Model, cells: usize| {
        let mut s = Scene { model, slope_deg: 25.0, ..Scene::default() };
        s.grid.cells = cells;
        s.time.end = 500.0;
        s.time.output_count = Some(1);
        s.solver.rtol = 1e-10;
        s.solver.atol = 1e-13;
        s.output.profiles = ProfileOutput::Final;
        simulate(&s).expect("convergence run").0
    };
    let mut out = Vec::new();
    for model in [Model::Dry, Model::Wet] {
        let reference = solve(model, fine);
        let z_ref = reference.centroids.last().expect("centroids").z_a;
        for &n in grids {
            let s = solve(model, n);
            let err = s.z.iter().zip(&s.final_state).fold(0.0f64, |m, (&z, &x)| {
                let j = reference.z.partition_point(|&zf| zf <= z).clamp(1, reference.z.len() - 1);
                let (z0, z1) = (reference.z[j - 1], reference.z[j]);
                let xf = reference.final_state[j - 1] + (z - z0) / (z1 - z0) * (reference.final_state[j] - reference.final_state[j - 1]);
                m.max((x - xf).abs())
            });
            let ce = (s.centroids.last().expect("centroids").z_a - z_ref).abs();
            eprintln!("convergence {model:?} N = {n}: max error {err:.3e}, z_A error {ce:.3e}");
            out.push((model, n, err, ce));
        }
    }
    out
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |v| format!("{v:e}"))
}

fn write_csv(path: &Path, cases: &[Case], rows: &[Row]) {
    let mut text = String::from(
        "scene,method,rtol,atol,status,tau_end,steps,rhs_evals,rhs_evals_jacobian,jacobian_evals,linear_setups,wall_seconds,cpu_seconds,error,centroid_error\n",
    );
    for r in rows {
        let s = &r.run.stats;
        writeln!(
            text,
            "{},{},{},{},{:?},{:e},{},{},{},{},{},{:e},{:e},{},{}",
            cases[r.case].label(),
            r.run.method,
            fmt_opt(r.rtol),
            fmt_opt(r.rtol.map(|r| 1e-3 * r)),
            r.run.status,
            r.run.tau_end,
            s.steps,
            s.rhs_evals,
            s.rhs_evals_jacobian,
            s.jacobian_evals,
            s.linear_setups,
            r.run.wall_seconds,
            r.cpu_seconds,
            fmt_opt(r.run.error),
            fmt_opt(r.run.centroid_error),
        )
        .unwrap();
    }
    std::fs::write(path, text).expect("CSV written");
}

fn write_convergence_csv(path: &Path, c: &Convergence) {
    let mut text = String::from("model,cells,max_error,centroid_error,order\n");
    for (i, &(model, n, e, ce)) in c.iter().enumerate() {
        let order = order(c, i).map_or(String::new(), |p| format!("{p:.3}"));
        writeln!(text, "{model:?},{n},{e:e},{ce:e},{order}").unwrap();
    }
    std::fs::write(path, text).expect("CSV written");
}

/// Measured order between grid i−1 and grid i of the same model.
fn order(c: &Convergence, i: usize) -> Option<f64> {
    let prev = c.get(i.checked_sub(1)?)?;
    let cur = &c[i];
    (prev.0 == cur.0).then(|| (prev.2 / cur.2).ln() / (cur.1 as f64 / prev.1 as f64).ln())
}

/// Log-log wall time against final-time error, one panel per scene, one line per method.
fn plot(path: &Path, cases: &[Case], rows: &[Row]) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (1800, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, cases.len().div_ceil(2)));
    for (ci, (panel, case)) in panels.iter().zip(cases).enumerate() {
        let points = |m: Method| -> Vec<(f64, f64)> {
            let mut pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.case == ci && r.run.method == m && r.run.status == Status::Completed)
                .filter_map(|r| r.run.error.filter(|&e| e > 0.0).map(|e| (e, r.run.wall_seconds.max(1e-4))))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            pts
        };
        let all: Vec<(f64, f64)> = Method::ALL.iter().flat_map(|&m| points(m)).collect();
        if all.is_empty() {
            continue;
        }
        let (x0, x1) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (y0, y1) = all.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        let mut chart = ChartBuilder::on(panel)
            .caption(case.label(), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 / 3.0..x1 * 3.0).log_scale(), (y0 / 2.0..y1 * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("max-norm error at final τ")
            .y_desc("wall time (s)")
            .x_label_formatter(&|v| format!("{v:.0e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        for (k, &m) in Method::ALL.iter().enumerate() {
            let pts = points(m);
            if pts.is_empty() {
                continue;
            }
            let color = Palette99::pick(k).mix(1.0);
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(m.name())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        chart.configure_series_labels().position(SeriesLabelPosition::LowerLeft).border_style(BLACK).background_style(WHITE.mix(0.85)).draw()?;
    }
    root.present()?;
    Ok(())
}

fn find<'a>(rows: &'a [Row], case: usize, method: Method, rtol: Option<f64>) -> Option<&'a Row> {
    rows.iter().find(|r| r.case == case && r.run.method == method && r.rtol == rtol)
}

fn verdict(met: bool) -> &'static str {
    if met {
        "met"
    } else {
        "**missed**"
    }
}

fn markdown(cases: &[Case], rows: &[Row], convergence: &Convergence, overhead: &[Overhead], budget: f64) -> String {
    let mut md = String::new();
    let default = Some(DEFAULT_RTOL);
    writeln!(md, "# Work-precision benchmark (generated)\n").unwrap();
    writeln!(
        md,
        "`cargo bench --bench work_precision`; grainsort {}, SUNDIALS {}. Errors are max-norm at each run's final τ and \
         along the centroid trajectory, against `bdf-band` with rtol = atol = 1e-12 on the same grid. \
         atol = 1e-3·rtol. Wall budget {budget} s per run; from the default tolerance outwards, a method \
         is not run past its first overrun. Wall times are the best of up to three runs on a shared 2-core machine; `cpu s` is \
         process CPU time. `explicit-fixed` (RK4 at its stability limit) does not use tolerances.\n",
        env!("CARGO_PKG_VERSION"),
        grainsort::sundials_version()
    )
    .unwrap();

    writeln!(md, "## Targets (dry model, default tolerances rtol = 1e-6, atol = 1e-9)\n").unwrap();
    let dry = |slope: f64, long: bool| {
        cases.iter().position(|c| {
            c.model == Model::Dry && c.slope == slope && matches!(c.horizon, Horizon::Long(_)) == long
        })
    };
    if let Some(ci) = dry(25.0, false) {
        if let (Some(b), Some(e)) = (find(rows, ci, Method::BdfBand, default), find(rows, ci, Method::Erk, default)) {
            let steps = e.run.stats.steps as f64 / b.run.stats.steps as f64;
            let wall = e.run.wall_seconds / b.run.wall_seconds;
            let (eb, ee) = (b.run.error.unwrap_or(f64::NAN), e.run.error.unwrap_or(f64::NAN));
            writeln!(
                md,
                "1. {}: erk/bdf-band steps = {steps:.1} (≥ 50: {}), wall = {wall:.1} (≥ 10: {}); errors bdf-band {eb:.2e}, erk {ee:.2e} ({}).",
                cases[ci].label(),
                verdict(steps >= 50.0),
                verdict(wall >= 10.0),
                if eb <= ee { "bdf-band's is equal or smaller" } else { "bdf-band's is larger" }
            )
            .unwrap();
            // At equal error: the cheapest erk run at least as accurate as bdf-band.
            let cheapest = rows
                .iter()
                .filter(|r| r.case == ci && r.run.method == Method::Erk && r.run.error.is_some_and(|x| x <= eb))
                .min_by(|a, b| a.run.wall_seconds.total_cmp(&b.run.wall_seconds));
            match cheapest {
                Some(r) => writeln!(
                    md,
                    "   At equal or smaller error (erk at rtol {}): steps ratio {:.1}, wall ratio {:.1}.",
                    fmt_opt(r.rtol),
                    r.run.stats.steps as f64 / b.run.stats.steps as f64,
                    r.run.wall_seconds / b.run.wall_seconds
                )
                .unwrap(),
                None => writeln!(md, "   No erk run reached bdf-band's error within the budget.").unwrap(),
            }
        }
    }
    if let Some(ci) = dry(15.0, true) {
        if let (Some(b), Some(e)) = (find(rows, ci, Method::BdfBand, default), find(rows, ci, Method::Erk, default)) {
            let goal = b.run.tau_end;
            let (steps, how) = match extrapolated_steps(&e.run, goal) {
                Some(x) => (x, format!("extrapolated linearly in τ from {} steps at the budget stop τ = {:.3e}", e.run.stats.steps, e.run.tau_end)),
                None => (e.run.stats.steps as f64, "counted".into()),
            };
            let ratio = steps / b.run.stats.steps as f64;
            writeln!(
                md,
                "2. {}: erk {steps:.3e} steps ({how}), bdf-band {}; ratio {ratio:.0} (≥ 300: {}). The ratio grows \
                 about linearly with the horizon, since erk's steps are stability-limited and bdf-band's barely grow.",
                cases[ci].label(),
                b.run.stats.steps,
                verdict(ratio >= 300.0)
            )
            .unwrap();
        }
    }
    writeln!(md, "3. Analytic against difference-quotient band Jacobian, per scene:").unwrap();
    for (ci, c) in cases.iter().enumerate() {
        if let (Some(b), Some(d)) = (find(rows, ci, Method::BdfBand, default), find(rows, ci, Method::BdfBandDq, default)) {
            let (rb, rd) = (b.run.stats.rhs_evals, d.run.stats.rhs_evals);
            let (wb, wd) = (b.run.wall_seconds, d.run.wall_seconds);
            writeln!(
                md,
                "   - {}: rhs evaluations {rb} vs {rd} ({}), wall {wb:.4} vs {wd:.4} s ({}).",
                c.label(),
                verdict(rb < rd),
                verdict(wb < wd)
            )
            .unwrap();
        }
    }
    writeln!(md, "4. Wrapper overhead: grainsort `bdf-band` against benches/c/cvode_band.c, the same CVODE from C \
                  (no events, no projection, 100 outputs, rtol 1e-6, atol 1e-9, best of 5):").unwrap();
    if overhead.is_empty() {
        writeln!(md, "   - not measured: the C program could not be built or run (see the bench's log).").unwrap();
    }
    for o in overhead {
        let ratio = o.rust_wall / o.c_wall;
        writeln!(
            md,
            "   - dry {}° N={} to τ = {:e}: steps {} (grainsort) vs {} (C), final states differ by {:.1e}; wall {:.4} vs {:.4} s, \
             ratio {ratio:.3} (≤ 1.1: {}).",
            o.slope, o.cells, o.tend, o.rust_steps, o.c_steps, o.difference, o.rust_wall, o.c_wall, verdict(ratio <= 1.1)
        )
        .unwrap();
    }
    writeln!(md, "   The SciPy peer (target 4, first half) is not implemented.").unwrap();
    writeln!(md, "5. Default method (bdf-band) against the fastest method at the default tolerances:").unwrap();
    for (ci, c) in cases.iter().enumerate() {
        let candidates = rows.iter().filter(|r| {
            r.case == ci && r.run.status == Status::Completed && (r.rtol == default || r.run.method == Method::ExplicitFixed)
        });
        let fastest = candidates.min_by(|a, b| a.run.wall_seconds.total_cmp(&b.run.wall_seconds));
        if let (Some(b), Some(f)) = (find(rows, ci, Method::BdfBand, default), fastest) {
            let ratio = b.run.wall_seconds / f.run.wall_seconds;
            writeln!(
                md,
                "   - {}: fastest {} {:.4} s, bdf-band {:.4} s, ratio {ratio:.2} (≤ 1.5: {}).",
                c.label(),
                f.run.method,
                f.run.wall_seconds,
                b.run.wall_seconds,
                verdict(ratio <= 1.5)
            )
            .unwrap();
        }
    }

    writeln!(md, "\n## All runs\n").unwrap();
    writeln!(md, "| scene | method | rtol | status | τ_end | steps | rhs evals | Jac | LU | wall s | cpu s | error | centroid error |").unwrap();
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|").unwrap();
    for r in rows {
        let s = &r.run.stats;
        let e = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.2e}"));
        writeln!(
            md,
            "| {} | {} | {} | {:?} | {:.4e} | {} | {} | {} | {} | {:.4} | {:.2} | {} | {} |",
            cases[r.case].label(),
            r.run.method,
            r.rtol.map_or("–".into(), |v| format!("{v:.0e}")),
            r.run.status,
            r.run.tau_end,
            s.steps,
            s.rhs_evals,
            s.jacobian_evals,
            s.linear_setups,
            r.run.wall_seconds,
            r.cpu_seconds,
            e(r.run.error),
            e(r.run.centroid_error)
        )
        .unwrap();
    }

    writeln!(md, "\n## Spatial convergence (25°, τ = 500, bdf-band rtol 1e-10, against the finest grid)\n").unwrap();
    writeln!(md, "| model | N | max error of X | order | error of z_A |").unwrap();
    writeln!(md, "|---|---|---|---|---|").unwrap();
    for (i, &(model, n, e, ce)) in convergence.iter().enumerate() {
        let p = order(convergence, i).map_or("–".into(), |p| format!("{p:.2}"));
        writeln!(md, "| {model:?} | {n} | {e:.3e} | {p} | {ce:.3e} |").unwrap();
    }
    md
}

/// grainsort's `bdf-band` and the C program on one scene.
struct Overhead {
    slope: f64,
    cells: usize,
    tend: f64,
    rust_steps: u64,
    c_steps: u64,
    rust_wall: f64,
    c_wall: f64,
    /// max |X_grainsort − X_C| at tend.
    difference: f64,
}

/// The finite volumes without the bound-preserving projection, which the C program lacks.
struct Unprojected<'a>(&'a FiniteVolume);

impl Problem for Unprojected<'_> {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn initial_state(&self) -> Vec<f64> {
        self.0.initial_state()
    }
    fn bandwidths(&self) -> (usize, usize) {
        self.0.bandwidths()
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), RhsError> {
        self.0.rhs(t, y, dy)
    }
    fn jacobian<S: BandSink>(&self, t: f64, y: &[f64], jac: &mut S) {
        self.0.jacobian(t, y, jac)
    }
}

/// Builds benches/c/cvode_band.c and runs it and grainsort side by side, best of five each.
fn c_overhead(scenes: &[(f64, usize, f64)]) -> Vec<Overhead> {
    let exe = Path::new("target/cvode_band");
    let built = std::process::Command::new("cc")
        .args(["-O2", "benches/c/cvode_band.c", "-o"])
        .arg(exe)
        .args(["-lsundials_cvode", "-lsundials_nvecserial", "-lsundials_sunmatrixband", "-lsundials_sunlinsolband", "-lm"])
        .status();
    if !built.is_ok_and(|s| s.success()) {
        eprintln!("the C program benches/c/cvode_band.c did not build: no overhead measurement");
        return Vec::new();
    }
    let (rtol, atol, nout) = (1e-6, 1e-9, 100);
    let mut out = Vec::new();
    for &(slope, cells, tend) in scenes {
        let mut scene = Scene { slope_deg: slope, ..Scene::default() };
        scene.grid.cells = cells;
        let physics = scene.physics();
        let op = FiniteVolume::new(&physics, &physics.coefficients(), scene.grid());
        let (a, t) = op.face_coefficients();
        let join = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(" ");
        let inv_w: Vec<f64> = op.weights().iter().map(|w| 1.0 / w).collect();
        let input = format!("{cells} {rtol:e} {atol:e} {tend:e} {nout}\n{}\n{}\n{}\n{}\n", join(&inv_w), join(a), join(t), join(&op.initial_state()));
        let run_c = || -> Option<(u64, f64, Vec<f64>)> {
            use std::io::Write;
            let mut child = std::process::Command::new(exe)
                .stdin(std::process::Stdio::piped())
                .stdout(std::process::Stdio::piped())
                .spawn()
                .ok()?;
            child.stdin.take()?.write_all(input.as_bytes()).ok()?;
            let text = String::from_utf8(child.wait_with_output().ok()?.stdout).ok()?;
            let mut lines = text.lines();
            let head: Vec<&str> = lines.next()?.split_whitespace().collect();
            let x = lines.map(|l| l.parse().ok()).collect::<Option<Vec<f64>>>()?;
            Some((head.first()?.parse().ok()?, head.get(4)?.parse().ok()?, x))
        };
        let problem = Unprojected(&op);
        let outputs: Vec<f64> = (0..=nout).map(|k| if k == nout { tend } else { tend * k as f64 / nout as f64 }).collect();
        let options = Options { rtol, atol, ..Options::default() };
        let run_rust = || {
            let start = std::time::Instant::now();
            let mut integ = integrator(&problem, &(), &options).expect("CVODE set up");
            integrate(integ.as_mut(), &outputs, &[], &[], &mut ()).expect("run");
            (integ.stats().steps, start.elapsed().as_secs_f64(), integ.state().to_vec())
        };
        let mut best: Option<Overhead> = None;
        for _ in 0..5 {
            let (Some((c_steps, c_wall, xc)), (rust_steps, rust_wall, xr)) = (run_c(), run_rust()) else {
                eprintln!("the C program failed: no overhead measurement");
                return out;
            };
            let difference = xc.iter().zip(&xr).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            let b = best.get_or_insert(Overhead { slope, cells, tend, rust_steps, c_steps, rust_wall, c_wall, difference });
            b.rust_wall = b.rust_wall.min(rust_wall);
            b.c_wall = b.c_wall.min(c_wall);
        }
        let b = best.expect("five runs");
        eprintln!("overhead {slope}° N = {cells}: grainsort {:.4} s, C {:.4} s", b.rust_wall, b.c_wall);
        out.push(b);
    }
    out
}

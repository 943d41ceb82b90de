//! The measured data of a fit: data sets of profile or centroid points, the unit of their
//! times, and their check against the scene.

use crate::model::{Evolution, Physics};
use crate::scene::{number, Scene, MAX_OUTPUTS, MAX_PROFILE_VALUES, MIN_TIME};
use serde::Serialize;
use std::collections::HashSet;

/// The range of a datum's `sigma`. Below 10⁻¹⁵ a noise is finer than doubles resolve values
/// of order 1 (and 1/σ² would overflow long before 10⁻¹⁶⁰); above 1 it exceeds the span of
/// every quantity measured (c_A, c_B, z_A, z_B lie in [0, 1]) and tells nothing.
pub const SIGMA_RANGE: [f64; 2] = [1e-15, 1.0];

/// A measured concentration lies in [0, c_M] with c_M at most this, the largest
/// `max_concentration` allowed.
pub const MAX_MEASURED_CONCENTRATION: f64 = 0.7405;

/// The margin around [0, [`MAX_MEASURED_CONCENTRATION`]] within which a measured c_A or c_B
/// is accepted, for its noise: the larger of this and 6σ.
pub const CONCENTRATION_MARGIN: f64 = 0.25;

/// Most data rows of a fit, over all its data sets: each row's values and their Jacobian row
/// are held in memory (up to about 2 GB at 14 free parameters).
pub const MAX_DATA_ROWS: usize = 1_000_000;

/// The unit of a data set's times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeUnit {
    /// The dimensionless τ, column `tau`.
    #[default]
    Tau,
    /// Seconds, column `t`: τ = t/√(r_AB/g) with the scene's `[grains]`; downstream metres,
    /// column `x_m`: x' = x/r_AB ([`Evolution::scale`]).
    Seconds,
}

impl TimeUnit {
    /// The name of the time column of a data file in this unit for `evolution`: `tau` or `t`,
    /// downstream `distance` or `x_m`.
    pub fn column(self, evolution: Evolution) -> &'static str {
        match (self, evolution) {
            (TimeUnit::Tau, _) => evolution.variable(),
            (TimeUnit::Seconds, Evolution::Time) => "t",
            (TimeUnit::Seconds, Evolution::Downstream) => "x_m",
        }
    }

    /// τ of a time in this unit for `physics`: the time itself, or t/√(r_AB/g) with the
    /// grains of `physics` (NaN without them). The one conversion of the data's times,
    /// redone with every model run's own parameters.
    pub fn tau(self, time: f64, physics: &Physics) -> f64 {
        match self {
            TimeUnit::Tau => time,
            TimeUnit::Seconds => physics.grains.map_or(f64::NAN, |g| time / physics.evolution.scale(&g)),
        }
    }
}

/// One measured point of a concentration profile (a row of `tau,z,c_a[,c_b][,sigma]`, or
/// `t` for `tau`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ProfilePoint {
    /// The time, in its data set's [`TimeUnit`].
    pub time: f64,
    /// Height z = y/h, inside the scene's domain.
    pub z: f64,
    /// c_A.
    pub c_a: f64,
    /// c_B, if measured.
    pub c_b: Option<f64>,
    /// Standard deviation of the noise of c_A (and c_B), if known, in [`SIGMA_RANGE`].
    pub sigma: Option<f64>,
}

/// One measured point of a centroid history (a row of `tau,z_a,z_b[,sigma]`, or `t` for `tau`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CentroidPoint {
    /// The time, in its data set's [`TimeUnit`].
    pub time: f64,
    /// z_A.
    pub z_a: f64,
    /// z_B.
    pub z_b: f64,
    /// Standard deviation of the noise of z_A and z_B, if known, in [`SIGMA_RANGE`].
    pub sigma: Option<f64>,
}

/// What a data set measured.
#[derive(Debug, Clone, PartialEq)]
pub enum Measurements {
    /// Concentration profiles.
    Profiles(Vec<ProfilePoint>),
    /// Centroid histories.
    Centroids(Vec<CentroidPoint>),
}

impl Measurements {
    /// The number of rows.
    pub fn len(&self) -> usize {
        match self {
            Measurements::Profiles(p) => p.len(),
            Measurements::Centroids(p) => p.len(),
        }
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One set of measurements, e.g. one data file.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSet {
    /// Its name in messages and results: the file's path for a file.
    pub name: String,
    /// The unit of its times.
    pub time_unit: TimeUnit,
    /// The points.
    pub measurements: Measurements,
}

/// A value of a data set that cannot be fitted, by row (0 for the first data row) and column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name}, row {row}, column `{column}`: {message}")]
pub struct DataError {
    /// The data set's name.
    pub name: String,
    /// The row, counted from 0 among the data rows.
    pub row: usize,
    /// The column's header.
    pub column: &'static str,
    /// What is wrong.
    pub message: String,
}

impl DataSet {
    /// Checks every value against the scene, alone: [`check_data`] of this one set.
    pub fn check(&self, scene: &Scene) -> Result<(), DataError> {
        check_data(std::slice::from_ref(self), scene)
    }

    /// Whether the data set gives its noise.
    pub(super) fn has_sigma(&self) -> bool {
        match &self.measurements {
            Measurements::Profiles(p) => p.first().is_some_and(|p| p.sigma.is_some()),
            Measurements::Centroids(p) => p.first().is_some_and(|p| p.sigma.is_some()),
        }
    }
}

/// Checks the data sets of a fit against the scene, with everything a datum can reach
/// downstream, so that the first problem is named by data set, row and column:
/// - finite numbers, and an optional column in every row or in none;
/// - times in seconds only with the scene's `[grains]`; every τ (at the scene's values, for
///   times in seconds) 0 or in [[`MIN_TIME`], the horizon `time.end`], and the last no earlier
///   than `solver.initial_step`;
/// - heights (and centroids) in the domain; c_A and c_B within
///   [−w, [`MAX_MEASURED_CONCENTRATION`] + w], w the larger of [`CONCENTRATION_MARGIN`] and
///   6σ; `sigma` in [`SIGMA_RANGE`];
/// - at most [`MAX_DATA_ROWS`] rows; the distinct times, with τ = 0 and the end, at most
///   [`MAX_OUTPUTS`], and times grid.cells at most [`MAX_PROFILE_VALUES`], the profiles the
///   model's runs hold (the fitted model is drawn at fewer extra times where they leave less
///   room).
pub fn check_data(data: &[DataSet], scene: &Scene) -> Result<(), DataError> {
    let physics = scene.physics.with_grains();
    let mut rows = 0usize;
    let mut distinct: HashSet<u64> = HashSet::new();
    let cells = scene.grid.cells.max(1);
    // τ = 0 and the end are output times too.
    let most_times = (MAX_PROFILE_VALUES / cells).min(MAX_OUTPUTS).saturating_sub(2);
    // The row of the latest time, for solver.initial_step.
    let mut last: Option<(usize, usize, f64)> = None;
    for (s, set) in data.iter().enumerate() {
        let check = SetCheck {
            set,
            physics: &physics,
            time_column: set.time_unit.column(physics.evolution),
            domain: scene.domain(),
            horizon: scene.horizon(),
        };
        check.size(rows)?;
        rows += set.measurements.len();
        for (row, tau) in check.taus()?.into_iter().enumerate() {
            if tau > 0.0 && distinct.insert(tau.to_bits()) && distinct.len() > most_times {
                return check.fail(
                    row,
                    check.time_column,
                    format!(
                        "more than {most_times} distinct times: each is an output of the model's runs, which hold \
                         grid.cells = {cells} × the output times (τ = 0 and the end besides) ≤ {MAX_PROFILE_VALUES} \
                         profile values and at most {MAX_OUTPUTS} output times"
                    ),
                );
            }
            if last.is_none_or(|l| tau > l.2) {
                last = Some((s, row, tau));
            }
        }
    }
    check_initial_step(data, scene, last)
}

/// The latest datum, (data set, row, τ), ends the model's runs: no earlier than the scene's
/// `solver.initial_step`.
fn check_initial_step(data: &[DataSet], scene: &Scene, last: Option<(usize, usize, f64)>) -> Result<(), DataError> {
    if let (Some(h), Some((s, row, tau))) = (scene.solver.initial_step, last) {
        if tau > 0.0 && tau < h {
            let set = &data[s];
            return Err(DataError {
                name: set.name.clone(),
                row,
                column: set.time_unit.column(scene.physics.evolution),
                message: format!(
                    "the last time, τ = {}, ends the model's runs before solver.initial_step = {}: give a smaller \
                     initial step or none",
                    number(tau),
                    number(h)
                ),
            });
        }
    }
    Ok(())
}

/// The checks of one data set's values against the scene, each naming the row and column of
/// what it refuses.
struct SetCheck<'a> {
    set: &'a DataSet,
    /// The scene's physics with the ratios of its grains, which convert times in seconds.
    physics: &'a Physics,
    /// The name of the set's time column.
    time_column: &'static str,
    domain: [f64; 2],
    horizon: f64,
}

impl SetCheck<'_> {
    fn fail<T>(&self, row: usize, column: &'static str, message: String) -> Result<T, DataError> {
        Err(DataError { name: self.set.name.clone(), row, column, message })
    }

    fn finite(&self, row: usize, column: &'static str, v: f64) -> Result<(), DataError> {
        if v.is_finite() {
            Ok(())
        } else {
            self.fail(row, column, format!("{} is not a finite number", number(v)))
        }
    }

    /// The set as a whole: some rows, times in seconds only with grains, and with the `rows`
    /// of the sets before it no more than a fit holds.
    fn size(&self, rows: usize) -> Result<(), DataError> {
        let (set, time_column) = (self.set, self.time_column);
        if set.measurements.is_empty() {
            return self.fail(0, time_column, "no data rows".into());
        }
        if set.time_unit == TimeUnit::Seconds && self.physics.grains.is_none() {
            return self.fail(
                0,
                time_column,
                "times in seconds need the scene's [grains], whose time scale √(r_AB/g) converts them to τ".into(),
            );
        }
        if rows + set.measurements.len() > MAX_DATA_ROWS {
            return self.fail(
                MAX_DATA_ROWS - rows,
                time_column,
                format!("more than {MAX_DATA_ROWS} data rows in the fit, the most held in memory"),
            );
        }
        Ok(())
    }

    /// The τ of every row, each row's values checked in the order of its columns.
    fn taus(&self) -> Result<Vec<f64>, DataError> {
        match &self.set.measurements {
            Measurements::Profiles(points) => {
                let mut taus = Vec::with_capacity(points.len());
                for (row, p) in points.iter().enumerate() {
                    taus.push(self.time(row, p.time)?);
                    self.height(row, "z", p.z)?;
                    self.sigma(row, p.sigma)?;
                    self.concentration(row, "c_a", p.c_a, p.sigma)?;
                    if let Some(c) = p.c_b {
                        self.concentration(row, "c_b", c, p.sigma)?;
                    }
                }
                self.all_or_none(&points.iter().map(|p| p.c_b.is_some()).collect::<Vec<_>>(), "c_b")?;
                self.all_or_none(&points.iter().map(|p| p.sigma.is_some()).collect::<Vec<_>>(), "sigma")?;
                Ok(taus)
            }
            Measurements::Centroids(points) => {
                let mut taus = Vec::with_capacity(points.len());
                for (row, p) in points.iter().enumerate() {
                    taus.push(self.time(row, p.time)?);
                    self.height(row, "z_a", p.z_a)?;
                    self.height(row, "z_b", p.z_b)?;
                    self.sigma(row, p.sigma)?;
                }
                self.all_or_none(&points.iter().map(|p| p.sigma.is_some()).collect::<Vec<_>>(), "sigma")?;
                Ok(taus)
            }
        }
    }

    /// The τ of a time, 0 or in [[`MIN_TIME`], the horizon].
    fn time(&self, row: usize, t: f64) -> Result<f64, DataError> {
        let (physics, time_column) = (self.physics, self.time_column);
        self.finite(row, time_column, t)?;
        let tau = self.set.time_unit.tau(t, physics);
        // A time in seconds is named with its τ at the scene's values.
        let what = match self.set.time_unit {
            TimeUnit::Tau => format!("{} = {}", physics.evolution.symbols().0, number(t)),
            TimeUnit::Seconds => {
                let (symbol, si, unit) = match physics.evolution {
                    Evolution::Time => ("τ", "t", "s"),
                    Evolution::Downstream => ("x'", "x", "m"),
                };
                format!("{si} = {} {unit} ({symbol} = {} at the scene's grains)", number(t), number(tau))
            }
        };
        if tau < 0.0 {
            return self.fail(row, time_column, format!("{what} is negative"));
        }
        if tau > 0.0 && tau < MIN_TIME {
            return self.fail(
                row,
                time_column,
                format!("{what} is neither 0 nor ≥ {MIN_TIME:e}, the smallest time the integrators step to"),
            );
        }
        if tau > self.horizon {
            return self.fail(
                row,
                time_column,
                format!("{what} is after the scene's horizon time.end = {}", number(self.horizon)),
            );
        }
        Ok(tau)
    }

    fn height(&self, row: usize, column: &'static str, v: f64) -> Result<(), DataError> {
        let [zb, zt] = self.domain;
        self.finite(row, column, v)?;
        if !(zb..=zt).contains(&v) {
            return self.fail(row, column, format!("height {} is outside the domain [{zb}, {zt}]", number(v)));
        }
        Ok(())
    }

    fn sigma(&self, row: usize, v: Option<f64>) -> Result<(), DataError> {
        match v {
            Some(s) if !(SIGMA_RANGE[0]..=SIGMA_RANGE[1]).contains(&s) => self.fail(
                row,
                "sigma",
                format!(
                    "{} is outside [{:e}, {}]: finer than doubles resolve the values, or coarser than their whole \
                     range [0, 1]",
                    number(s),
                    SIGMA_RANGE[0],
                    SIGMA_RANGE[1]
                ),
            ),
            _ => Ok(()),
        }
    }

    fn concentration(&self, row: usize, column: &'static str, v: f64, sigma: Option<f64>) -> Result<(), DataError> {
        self.finite(row, column, v)?;
        let w = sigma.map_or(CONCENTRATION_MARGIN, |s| (6.0 * s).max(CONCENTRATION_MARGIN));
        if !(-w..=MAX_MEASURED_CONCENTRATION + w).contains(&v) {
            return self.fail(
                row,
                column,
                format!(
                    "{} is outside [{}, {}]: a concentration lies in [0, c_M] with c_M ≤ \
                     {MAX_MEASURED_CONCENTRATION}, widened by {w} for the noise",
                    number(v),
                    -w,
                    MAX_MEASURED_CONCENTRATION + w
                ),
            );
        }
        Ok(())
    }

    /// An optional column is in every row or none.
    fn all_or_none(&self, present: &[bool], column: &'static str) -> Result<(), DataError> {
        match present.iter().position(|&p| p != present[0]) {
            Some(row) => self.fail(row, column, "empty where other rows have a value".into()),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_outside_the_scene_is_refused_by_row_and_column() {
        let mut scene = Scene::default();
        scene.time.end = Some(6000.0);
        let point = ProfilePoint { time: 10.0, z: 0.5, c_a: 0.2, c_b: None, sigma: None };
        let set = |points: Vec<ProfilePoint>| DataSet {
            name: "d.csv".into(),
            time_unit: TimeUnit::Tau,
            measurements: Measurements::Profiles(points),
        };
        set(vec![point]).check(&scene).unwrap();
        let e = set(vec![point, ProfilePoint { z: 1.5, ..point }]).check(&scene).unwrap_err();
        assert_eq!((e.row, e.column), (1, "z"));
        assert!(e.to_string().starts_with("d.csv, row 1, column `z`: height 1.5 is outside the domain"), "{e}");
        let e = set(vec![ProfilePoint { time: 1e9, ..point }]).check(&scene).unwrap_err();
        assert!(e.message.contains("after the scene's horizon"), "{e}");
        let e = set(vec![ProfilePoint { c_a: f64::NAN, ..point }]).check(&scene).unwrap_err();
        assert_eq!(e.column, "c_a");
        let e = set(vec![point, ProfilePoint { sigma: Some(0.1), ..point }]).check(&scene).unwrap_err();
        assert_eq!((e.row, e.column), (1, "sigma"));
    }
}

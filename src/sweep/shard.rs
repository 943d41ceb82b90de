//! Shards: the scenes of a sweep one task of a cluster runs, `K/N` or a SLURM array task's.

use super::{Point, SweepError};

/// A shard `K/N` (1 ≤ K ≤ N): the points whose index is K − 1 modulo N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 1.
    pub k: usize,
    /// N.
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = SweepError;
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = || SweepError::Shard(s.to_string());
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if k < 1 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    /// Whether this shard runs `point`.
    pub fn contains(&self, point: &Point) -> bool {
        self.has(point.index)
    }

    /// Whether this shard runs the scene at `index`.
    pub fn has(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }

    /// How many of `total` scenes the shard runs.
    pub fn count(&self, total: usize) -> usize {
        total.saturating_sub(self.k - 1).div_ceil(self.n)
    }

    /// The index of the shard's `j`-th scene (from 0).
    pub fn index(&self, j: usize) -> usize {
        self.k - 1 + j * self.n
    }

    /// The shard of this task of a SLURM job array, from the variables SLURM sets in each
    /// task (`var` reads one, e.g. `|v| std::env::var(v).ok()`): task `SLURM_ARRAY_TASK_ID`
    /// of the array `SLURM_ARRAY_TASK_MIN`–`SLURM_ARRAY_TASK_MAX` in steps of
    /// `SLURM_ARRAY_TASK_STEP` (1 when unset) is shard (ID − MIN)/STEP + 1 of
    /// (MAX − MIN)/STEP + 1, so `--array=1-16` gives K = ID of N = 16, as `--shard ID/16`.
    /// Without MIN and MAX, `SLURM_ARRAY_TASK_COUNT` gives N and MIN is taken as 1 when
    /// ID ≥ 1, else 0. An array given as a list (`--array=1,4,9`) is refused unless it is
    /// such a range, since its tasks would not cover every scene.
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Shard, SweepError> {
        let bad = |why: String| SweepError::Slurm(why);
        let number = |name: &str| -> Result<Option<usize>, SweepError> {
            match var(name) {
                None => Ok(None),
                Some(v) => {
                    v.trim().parse().map(Some).map_err(|_| bad(format!("{name} = {v:?} is not a non-negative integer")))
                }
            }
        };
        let Some(id) = number("SLURM_ARRAY_TASK_ID")? else {
            return Err(bad("SLURM_ARRAY_TASK_ID is not set: not a SLURM array job (use --shard K/N)".into()));
        };
        let step = number("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let count = number("SLURM_ARRAY_TASK_COUNT")?;
        let (min, n) = match (number("SLURM_ARRAY_TASK_MIN")?, number("SLURM_ARRAY_TASK_MAX")?, count) {
            (Some(min), Some(max), _) if min <= id && id <= max => (min, (max - min) / step + 1),
            (Some(min), Some(max), _) => {
                return Err(bad(format!("SLURM_ARRAY_TASK_ID = {id} is outside {min}-{max}")));
            }
            (_, _, Some(count)) if count >= 1 => (usize::from(id >= 1), count),
            _ => {
                return Err(bad(
                    "SLURM_ARRAY_TASK_MIN/MAX or SLURM_ARRAY_TASK_COUNT is not set: not a SLURM array job".into()
                ))
            }
        };
        if (id - min) % step != 0 || count.is_some_and(|c| c != n) || (id - min) / step >= n {
            return Err(bad(format!(
                "the array (task {id}, from {min} in steps of {step}, {} tasks) is not a plain range: \
                 use --array=1-N, or --shard K/N",
                count.unwrap_or(n)
            )));
        }
        Ok(Shard { k: (id - min) / step + 1, n })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--shard auto` picks the shard `--shard K/N` names for the same task.
    #[test]
    fn slurm_array_variables_give_the_shard() {
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |name: &str| vars.iter().find(|(k, _)| *k == name).map(|(_, v)| v.to_string())
        };
        let shard = |vars| Shard::from_slurm(env(vars));
        let s = |k, n| Ok(Shard { k, n });
        assert_eq!(
            shard(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_MAX", "16")]),
            s(3, 16)
        );
        assert_eq!(
            shard(&[("SLURM_ARRAY_TASK_ID", "0"), ("SLURM_ARRAY_TASK_MIN", "0"), ("SLURM_ARRAY_TASK_MAX", "3")]),
            s(1, 4)
        );
        assert_eq!(shard(&[("SLURM_ARRAY_TASK_ID", "4"), ("SLURM_ARRAY_TASK_COUNT", "4")]), s(4, 4));
        assert_eq!(shard(&[("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "4")]), s(3, 4));
        assert_eq!(
            shard(&[
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_MIN", "0"),
                ("SLURM_ARRAY_TASK_MAX", "6"),
                ("SLURM_ARRAY_TASK_STEP", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]),
            s(3, 4)
        );
        for (vars, says) in [
            (&[][..], "not a SLURM array job"),
            (&[("SLURM_ARRAY_TASK_ID", "2")][..], "not a SLURM array job"),
            (&[("SLURM_ARRAY_TASK_ID", "x"), ("SLURM_ARRAY_TASK_COUNT", "4")][..], "not a non-negative integer"),
            (
                &[("SLURM_ARRAY_TASK_ID", "9"), ("SLURM_ARRAY_TASK_MIN", "1"), ("SLURM_ARRAY_TASK_MAX", "4")][..],
                "outside",
            ),
            // --array=1,4,9: MIN 1, MAX 9, COUNT 3.
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "4"),
                    ("SLURM_ARRAY_TASK_MIN", "1"),
                    ("SLURM_ARRAY_TASK_MAX", "9"),
                    ("SLURM_ARRAY_TASK_COUNT", "3"),
                ][..],
                "not a plain range",
            ),
        ] {
            let e = Shard::from_slurm(env(vars)).unwrap_err().to_string();
            assert!(e.contains(says) && !e.contains('\n'), "{vars:?} gave {e}");
        }
    }
}

//! Sweeps started together on one directory, and sweeps killed (SIGKILL) at random moments
//! and run again: every scene ends up in `results.jsonl` exactly once, whole, and equal to
//! the same scene of an undisturbed sweep.

use grainsort::sweep::{parse_records, Record};
use std::collections::HashMap;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// 120 small scenes of some milliseconds each.
const SWEEP: &str = r#"
[base]
size_ratio = 1.2
[base.grid]
cells = 60
[base.time]
end = 2000.0
output_count = 8
[axes]
slope_deg = { from = 20.0, to = 28.0, count = 30 }
mass_ratio = [1.0, 1.5, 2.0, 3.0]
"#;
const SCENES: usize = 120;

/// 800 scenes of some milliseconds each: a few seconds, several batches of records.
fn longer() -> String {
    let longer = SWEEP.replace("cells = 60", "cells = 300").replace("count = 30", "count = 200");
    assert!(longer.contains("cells = 300") && longer.contains("count = 200"), "{longer}");
    longer
}

fn spawn(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_grainsort"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Every line of the file, which must each be a whole record, by key.
fn by_key(dir: &Path) -> HashMap<String, Vec<Record>> {
    let parsed = parse_records(&std::fs::read_to_string(dir.join("results.jsonl")).unwrap());
    assert!(parsed.damaged.is_empty() && parsed.cut.is_none(), "{:?} {:?}", parsed.damaged, parsed.cut);
    let mut map: HashMap<String, Vec<Record>> = HashMap::new();
    for r in parsed.records {
        map.entry(r.key.clone()).or_default().push(r);
    }
    map
}

/// Each scene once, with the figures of the reference sweep.
fn assert_complete(dir: &Path, reference: &HashMap<String, Vec<Record>>) {
    let got = by_key(dir);
    let doubled: Vec<_> = got.iter().filter(|(_, r)| r.len() > 1).map(|(k, r)| (k, r.len())).collect();
    assert!(doubled.is_empty(), "scenes recorded more than once: {doubled:?}");
    assert_eq!(got.len(), reference.len(), "scenes missing");
    for (key, records) in &got {
        let (a, b) = (&records[0], &reference[key][0]);
        assert!(
            a.summary.final_centroids == b.summary.final_centroids
                && a.summary.stats == b.summary.stats
                && a.run_dir == b.run_dir,
            "{key}: {a:?} against {b:?}"
        );
        assert!(dir.join(a.run_dir.as_ref().unwrap()).join("summary.json").is_file());
    }
}

/// The records of an undisturbed sweep of `file`, and how long it took.
fn reference(tmp: &Path, file: &str) -> (HashMap<String, Vec<Record>>, Duration) {
    let out = tmp.join("reference");
    let start = Instant::now();
    let status = Command::new(env!("CARGO_BIN_EXE_grainsort"))
        .args(["sweep", file, "-q", "--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    (by_key(&out), start.elapsed())
}

/// Several sweeps of one file, and one-scene shards beside them, started at once into one
/// directory: each either runs alone or is refused (exit 2, naming the holder), so nothing
/// is doubled; one more run completes what the refused ones left.
#[test]
fn sweeps_started_together_never_double_a_record() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let file = file.to_str().unwrap();
    let (reference, _) = reference(tmp.path(), file);
    for round in 0..3 {
        let out = tmp.path().join(format!("shared{round}"));
        let o = out.to_str().unwrap();
        let mut children: Vec<Child> =
            (0..3).map(|_| spawn(&["sweep", file, "-q", "--jobs", "1", "--out", o])).collect();
        children
            .extend((1..=5).map(|k| spawn(&["sweep", file, "-q", "--shard", &format!("{k}/{SCENES}"), "--out", o])));
        let mut ran = 0;
        for child in children {
            let out = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            match out.status.code() {
                Some(0) => ran += 1,
                Some(2) => assert!(
                    stderr.contains("is in use by grainsort sweep, pid ") && stderr.lines().count() == 1,
                    "{stderr}"
                ),
                c => panic!("exit {c:?}: {stderr}"),
            }
        }
        assert!(ran >= 1);
        // Before any rerun, which would join copies of a scene into one.
        let doubled = by_key(&out).into_values().filter(|r| r.len() > 1).count();
        assert_eq!(doubled, 0, "round {round}: {doubled} scenes recorded twice");
        let status = Command::new(env!("CARGO_BIN_EXE_grainsort"))
            .args(["sweep", file, "-q", "--out", o])
            .stdout(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
        assert_complete(&out, &reference);
    }
}

/// A small generator of kill times: the seed is printed, so that a failure can be replayed.
struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: u64) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 33) % n
    }
}

/// A sweep killed with SIGKILL at random moments (while it starts, computes, writes run
/// folders and writes a batch of records), each time run again, until it completes: nothing
/// lost, cut or doubled. Each run is killed within 1.5 s, so that it writes at most one batch
/// (`COMMIT_INTERVAL` is 1 s) and the sweep of several seconds needs at least three of them.
#[test]
fn sweeps_killed_at_random_moments_lose_and_double_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, longer()).unwrap();
    let file = file.to_str().unwrap();
    let (reference, took) = reference(tmp.path(), file);
    assert!(took > Duration::from_secs(3), "the sweep takes {took:?}: too short to be killed three times");
    let seed = std::env::var("KILL_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
    });
    println!("KILL_SEED={seed}");
    let mut rng = Lcg(seed);
    let out = tmp.path().join("killed");
    let o = out.to_str().unwrap();
    let (mut kills, start) = (0, Instant::now());
    loop {
        let mut child = spawn(&["sweep", file, "-q", "--jobs", "2", "--out", o]);
        let delay = Duration::from_micros(rng.below(1_500_000));
        let begun = Instant::now();
        while begun.elapsed() < delay {
            if child.try_wait().unwrap().is_some() {
                break;
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        match child.try_wait().unwrap() {
            Some(status) => {
                assert!(status.success(), "seed {seed}: {status}");
                break;
            }
            None => {
                child.kill().unwrap();
                child.wait().unwrap();
                kills += 1;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(240), "seed {seed}: the sweep never completed");
    }
    println!("{kills} kills");
    assert!(kills >= 3, "seed {seed}: only {kills} kills, the test did not exercise anything");
    assert_complete(&out, &reference);
}

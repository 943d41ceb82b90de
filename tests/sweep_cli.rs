//! `grainsort sweep` and `grainsort merge` end to end, on small scenes.

use grainsort::sweep::{parse_records, Record};
use std::path::Path;
use std::process::{Command, Output};

const SWEEP: &str = r#"
[base]
size_ratio = 1.1
[base.grid]
cells = 20
[base.time]
end = 400.0
output_count = 4
[axes]
slope_deg = [24.0, 25.0, 26.0]
mass_ratio = { from = 1.0, to = 2.0, count = 2 }
"#;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grainsort")).args(args).output().unwrap()
}

fn grainsort(args: &[&str]) -> String {
    let out = run(args);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "grainsort {args:?}: {stdout}{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

/// stdout and stderr of a command that must exit with `code`.
fn exits(code: i32, args: &[&str]) -> (String, String) {
    let out = run(args);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert_eq!(out.status.code(), Some(code), "grainsort {args:?}: {stdout}{stderr}");
    (stdout.into_owned(), stderr.into_owned())
}

/// The records of a sweep directory as the file has them, every line a record.
fn raw_records(dir: &Path) -> Vec<Record> {
    let parsed = parse_records(&std::fs::read_to_string(dir.join("results.jsonl")).unwrap());
    assert!(parsed.damaged.is_empty() && parsed.cut.is_none(), "{parsed:?}");
    parsed.records
}

fn records(dir: &Path) -> Vec<Record> {
    let mut r = raw_records(dir);
    r.sort_by_key(|r| r.index);
    // Wall and finishing times are the only things that may differ between two runs of one scene.
    r.iter_mut().for_each(|r| {
        r.summary.wall_seconds = 0.0;
        r.finished = None;
    });
    r
}

#[test]
fn shards_merge_to_the_unsharded_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let dir = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let file = file.to_str().unwrap();
    grainsort(&["sweep", file, "--jobs", "2", "--out", &dir("all")]);
    grainsort(&["sweep", file, "--shard", "1/2", "--jobs", "1", "--out", &dir("s1")]);
    grainsort(&["sweep", file, "--shard", "2/2", "--jobs", "1", "--out", &dir("s2")]);
    let (s1, s2) = (records(tmp.path().join("s1").as_path()), records(tmp.path().join("s2").as_path()));
    assert_eq!((s1.len(), s2.len()), (3, 3));
    assert!(s1.iter().all(|r| r.index % 2 == 0) && s2.iter().all(|r| r.index % 2 == 1));
    grainsort(&["merge", &dir("s1"), &dir("s2"), "--out", &dir("merged")]);
    let all = records(&tmp.path().join("all"));
    assert_eq!(all.len(), 6);
    assert!(all.iter().all(|r| r.is_ok() && r.summary.final_centroids.is_some()), "{all:?}");
    assert_eq!(records(&tmp.path().join("merged")), all);
    // Every merged scene keeps its files, in a folder named after its index and parameters.
    assert_eq!(all[3].run_dir.as_deref(), Some("runs/0003-slope_deg=25.0,mass_ratio=2.0"));
    for r in &all {
        assert!(tmp.path().join("merged").join(r.run_dir.as_ref().unwrap()).join("centroids.csv").is_file());
    }
}

/// A merge joins into what `--out` holds: the union, one record per scene, the newest kept.
#[test]
fn a_merge_joins_into_its_out_and_keeps_the_newest_record() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let dir = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let file = file.to_str().unwrap();
    for k in 1..=3 {
        grainsort(&["sweep", file, "--shard", &format!("{k}/3"), "--jobs", "1", "--out", &dir(&format!("s{k}"))]);
    }
    let stdout = grainsort(&["merge", &dir("s1"), &dir("s2"), &dir("s3"), "--out", &dir("m")]);
    assert!(stdout.contains("merged 6 scenes into") && stdout.contains("(6 new, 0 replaced)"), "{stdout}");
    let full = records(&tmp.path().join("m"));
    // The same shards again: nothing new, and the copies of what is there are skipped as such
    // (issue 22: they were called older).
    let stdout = grainsort(&["merge", &dir("s2"), &dir("s3"), "--out", &dir("m")]);
    assert!(
        stdout.contains("merged 6 scenes") && stdout.contains("(0 new, 0 replaced, 4 identical records skipped)"),
        "{stdout}"
    );
    assert_eq!(records(&tmp.path().join("m")), full);

    // A newer record of scene 1 (as a rerun of its shard gives) replaces the merged one.
    let s2 = tmp.path().join("s2/results.jsonl");
    let text = std::fs::read_to_string(&s2).unwrap();
    let mut newer = raw_records(&tmp.path().join("s2"));
    newer[0].finished = Some("2099-01-01T00:00:00Z".into());
    newer[0].summary.tau_end = 123.0;
    let line = serde_json::to_string(&newer[0]).unwrap();
    std::fs::write(&s2, text.lines().skip(1).map(|l| format!("{l}\n")).collect::<String>() + &line + "\n").unwrap();
    let stdout = grainsort(&["merge", &dir("s2"), "--out", &dir("m")]);
    assert!(
        stdout.contains("merged 6 scenes") && stdout.contains("(0 new, 1 replaced, 1 identical record skipped)"),
        "{stdout}"
    );
    let merged = raw_records(&tmp.path().join("m"));
    assert_eq!(merged.len(), 6);
    assert_eq!(
        merged.iter().filter(|r| r.summary.tau_end == 123.0).map(|r| r.index).collect::<Vec<_>>(),
        [newer[0].index]
    );
    // The older record of the shard it came from does not win it back.
    std::fs::write(&s2, &text).unwrap();
    let stdout = grainsort(&["merge", &dir("s1"), &dir("s2"), &dir("s3"), "--out", &dir("m")]);
    assert!(stdout.contains("(0 new, 0 replaced, 5 identical records skipped, 1 older record left out)"), "{stdout}");
    assert!(raw_records(&tmp.path().join("m")).iter().any(|r| r.summary.tau_end == 123.0));
}

/// Damaged and cut lines are reported with file and line, counted, and make merge exit 1.
#[test]
fn a_merge_reports_every_record_it_drops() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let dir = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let file = file.to_str().unwrap();
    grainsort(&["sweep", file, "--shard", "1/2", "--out", &dir("s1")]);
    grainsort(&["sweep", file, "--shard", "2/2", "--out", &dir("s2")]);
    let cut = tmp.path().join("s1/results.jsonl");
    let text = std::fs::read_to_string(&cut).unwrap();
    std::fs::write(&cut, &text[..text.len() - 30]).unwrap();
    let damaged = tmp.path().join("s2/results.jsonl");
    let text = std::fs::read_to_string(&damaged).unwrap();
    std::fs::write(&damaged, text.replacen("{\"key\"", "{\"kex\"", 1).replacen("\n", "\nnot json\n", 1)).unwrap();
    let (stdout, stderr) = exits(1, &["merge", &dir("s1"), &dir("s2"), "--out", &dir("m")]);
    assert!(
        stdout.contains("merged 4 scenes into") && stdout.contains("(4 new, 0 replaced); dropped 3 damaged records"),
        "{stdout}"
    );
    for (file, line) in [("s1", 3), ("s2", 1), ("s2", 2)] {
        let at = format!("{}/results.jsonl line {line}: record dropped", dir(file));
        assert!(stderr.contains(&at), "{at} in {stderr}");
    }
    assert!(stderr.lines().last().unwrap().starts_with("error: 3 damaged records dropped, the first"), "{stderr}");
    assert_eq!(records(&tmp.path().join("m")).len(), 4);
}

/// A sweep whose scenes failed exits 1 and says so; a rerun says they failed and
/// `--retry-failed` runs them again, replacing their records.
#[test]
fn failed_scenes_exit_1_and_rerun_when_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("f.toml");
    std::fs::write(&file, format!("{SWEEP}\"solver.max_steps\" = [5, 100000]\n")).unwrap();
    let (file, out) = (file.to_str().unwrap(), tmp.path().join("out"));
    let o = out.to_str().unwrap();
    let (stdout, stderr) = exits(1, &["sweep", file, "--out", o]);
    assert!(stdout.contains("6 ok, 6 failed, 0 already done"), "{stdout}");
    assert!(stderr.contains("6 of 12 scenes failed") && stderr.lines().count() == 1, "{stderr}");
    // Typed, as summary.json's failure is.
    let typed = |r: &Record| {
        r.summary.failure.as_ref().is_some_and(|f| {
            (f.kind.as_str(), f.flag.as_str(), f.code) == ("step-budget", "CV_TOO_MUCH_WORK", Some(-1))
                && f.tau == Some(r.summary.tau_end)
                && f.step.is_some_and(|h| h > 0.0)
        })
    };
    assert_eq!(raw_records(&out).iter().filter(|r| typed(r)).count(), 6);
    let summary = out.join(raw_records(&out).iter().find(|r| typed(r)).unwrap().run_dir.as_ref().unwrap());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary.join("summary.json")).unwrap()).unwrap();
    let record = raw_records(&out).into_iter().find(|r| typed(r) && summary["tau_end"] == r.summary.tau_end).unwrap();
    assert_eq!(serde_json::to_value(&record.summary.failure).unwrap(), summary["failure"]);
    let (stdout, _) = exits(1, &["sweep", file, "--out", o]);
    assert!(stdout.contains("0 ok, 0 failed, 12 already done (6 of them failed: --retry-failed"), "{stdout}");

    // A record that says failed (as a wall-time budget can) is run again and replaced; this one
    // as records were written before failures were typed, with a sentence.
    let results = out.join("results.jsonl");
    let good = raw_records(&out);
    let ok = good.iter().find(|r| r.is_ok()).unwrap().clone();
    let mut failed = serde_json::to_value(&ok).unwrap();
    failed["status"] = "solver-failure".into();
    failed["failure"] = "solver failed: WALL_BUDGET_EXCEEDED at τ = 1.250000e2 with step size 2.000e0".into();
    let text = std::fs::read_to_string(&results).unwrap();
    let line = serde_json::to_string(&ok).unwrap();
    std::fs::write(&results, text.replace(&line, &failed.to_string())).unwrap();
    let old = raw_records(&out).into_iter().find(|r| r.key == ok.key).unwrap().summary.failure.unwrap();
    assert_eq!((old.flag.as_str(), old.tau, old.step), ("WALL_BUDGET_EXCEEDED", Some(125.0), Some(2.0)));
    let (stdout, _) = exits(1, &["sweep", file, "--out", o]);
    assert!(stdout.contains("0 ok, 0 failed, 12 already done (7 of them failed"), "{stdout}");
    let (stdout, _) = exits(1, &["sweep", file, "--retry-failed", "--out", o]);
    assert!(stdout.contains("1 ok, 6 failed, 5 already done"), "{stdout}");
    let after = raw_records(&out);
    assert_eq!(after.len(), 12, "one record per scene");
    let again = after.iter().find(|r| r.key == ok.key).unwrap();
    assert!(
        again.is_ok() && again.summary.final_centroids == ok.summary.final_centroids && again.finished > ok.finished
    );
    let unchanged = |records: &[Record]| {
        let mut r: Vec<Record> = records.iter().filter(|r| r.is_ok() && r.key != ok.key).cloned().collect();
        r.sort_by_key(|r| r.index);
        r
    };
    assert_eq!(unchanged(&after), unchanged(&good));
}

/// `--shard auto` in a SLURM array task picks the scenes of `--shard ID/COUNT`; outside one it
/// is refused with one line.
#[test]
fn shard_auto_reads_the_slurm_array_task() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let dir = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let file = file.to_str().unwrap();
    let slurm = |id: &str, out: &str| {
        Command::new(env!("CARGO_BIN_EXE_grainsort"))
            .args(["sweep", file, "--shard", "auto", "--out", out])
            .env("SLURM_ARRAY_TASK_ID", id)
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_MAX", "4")
            .output()
            .unwrap()
    };
    for k in 1..=4 {
        assert!(slurm(&k.to_string(), &dir(&format!("auto{k}"))).status.success());
        grainsort(&["sweep", file, "--shard", &format!("{k}/4"), "--out", &dir(&format!("fixed{k}"))]);
        let keys = |d: &str| records(&tmp.path().join(d)).into_iter().map(|r| r.key).collect::<Vec<_>>();
        assert_eq!(keys(&format!("auto{k}")), keys(&format!("fixed{k}")));
    }
    let out = Command::new(env!("CARGO_BIN_EXE_grainsort"))
        .args(["sweep", file, "--shard", "auto", "--out", &dir("none")])
        .env_remove("SLURM_ARRAY_TASK_ID")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr.contains("not a SLURM array job") && stderr.lines().count() == 1, "{stderr}");
}

/// The generated job scripts, run as SLURM would run them (each array task with its
/// variables, then the merge), give the results of one local sweep.
#[test]
fn the_slurm_scripts_reproduce_a_local_sweep() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let dir = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    let file = file.to_str().unwrap();
    let stdout = grainsort(&[
        "slurm",
        file,
        "--shards",
        "4",
        "--out",
        &dir("big"),
        "--time",
        "00:10:00",
        "--partition",
        "debug",
    ]);
    let array = tmp.path().join("big/slurm/array.sh");
    let merge = tmp.path().join("big/slurm/merge.sh");
    assert!(
        stdout.contains(&format!(
            "jid=$(sbatch --parsable {}) && sbatch --dependency=afterany:${{jid%%;*}} {}",
            array.display(),
            merge.display()
        )),
        "{stdout}"
    );
    #[cfg(unix)]
    for path in [&array, &merge] {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path).unwrap().permissions().mode();
        assert_eq!(mode & 0o100, 0o100, "{} is executable", path.display());
    }
    let script = std::fs::read_to_string(&array).unwrap();
    for line in ["#SBATCH --array=1-4\n", "#SBATCH --time=00:10:00\n", "#SBATCH --partition=debug\n", "--shard auto"] {
        assert!(script.contains(line), "{line} in {script}");
    }
    for k in 1..=4 {
        let out = Command::new("bash")
            .arg(&array)
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .env("SLURM_ARRAY_TASK_MIN", "1")
            .env("SLURM_ARRAY_TASK_MAX", "4")
            .env("SLURM_CPUS_PER_TASK", "1")
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let out = Command::new("bash").arg(&merge).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    grainsort(&["sweep", file, "--out", &dir("local")]);
    assert_eq!(records(&tmp.path().join("big")), records(&tmp.path().join("local")));

    for (args, says) in [
        (vec!["--shards", "7"], "more than the 6 scenes"),
        (vec!["--shards", "2", "--time", "1h"], "--time \"1h\""),
        (vec!["--shards", "0"], "--shards"),
    ] {
        let (_, stderr) = exits(2, &[&["slurm", file, "--out", &dir("bad")][..], &args].concat());
        assert!(stderr.contains(says) && stderr.lines().count() == 1, "{args:?}: {stderr}");
    }
}

#[test]
fn a_rerun_skips_the_scenes_already_done() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let (file, out) = (file.to_str().unwrap(), tmp.path().join("out"));
    let results = out.join("results.jsonl");
    let out = out.to_str().unwrap();
    grainsort(&["sweep", file, "--jobs", "2", "--out", out]);
    let full = std::fs::read_to_string(&results).unwrap();
    let stdout = grainsort(&["sweep", file, "--out", out]);
    assert!(stdout.contains("6 already done, 0 to run"), "{stdout}");
    assert_eq!(std::fs::read_to_string(&results).unwrap(), full, "a rerun with nothing to do leaves the file alone");

    // An interrupted sweep: two scenes finished, the third cut off mid-line.
    let lines: Vec<&str> = full.lines().collect();
    std::fs::write(&results, format!("{}\n{}\n{}", lines[0], lines[1], &lines[2][..20])).unwrap();
    let stdout = grainsort(&["sweep", file, "--out", out]);
    assert!(stdout.contains("removed line 3 of") && stdout.contains("2 already done, 4 to run"), "{stdout}");
    assert!(stdout.contains("4 ok, 0 failed, 2 already done"), "{stdout}");
    let text = std::fs::read_to_string(&results).unwrap();
    assert!(text.starts_with(&format!("{}\n{}\n", lines[0], lines[1])), "finished lines are kept as they were");
    let mut before = records(Path::new(out));
    assert_eq!(before.len(), 6);
    before.dedup_by_key(|r| r.key.clone());
    assert_eq!(before.len(), 6, "each scene once");

    // A damaged line is not guessed at: the sweep names it and writes nothing.
    let text = std::fs::read_to_string(&results).unwrap();
    std::fs::write(&results, text.replacen("\n", "\n{\"key\": 1}\n", 1)).unwrap();
    let (_, stderr) = exits(2, &["sweep", file, "--out", out]);
    assert!(stderr.contains("results.jsonl line 2: not a record") && stderr.lines().count() == 1, "{stderr}");
}

/// Two processes on one directory: the second is refused while the first runs, naming it.
#[test]
fn a_second_sweep_on_a_directory_in_use_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("slow.toml");
    std::fs::write(&file, "[base]\ngrid.cells = 3000\ntime.end = 1e6\n[axes]\nslope_deg = [12.0, 13.0]\n").unwrap();
    let out = tmp.path().join("out");
    let mut first = Command::new(env!("CARGO_BIN_EXE_grainsort"))
        .args(["sweep", file.to_str().unwrap(), "-q", "--jobs", "1", "--out", out.to_str().unwrap()])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let lock = out.join("grainsort.lock");
    let holder = format!("pid {}", first.id());
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|t| t.contains(&holder)) {
        assert!(start.elapsed().as_secs() < 60, "the first sweep never took the lock");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let other = tmp.path().join("other");
    let (o, other) = (out.to_str().unwrap(), other.to_str().unwrap());
    for args in [vec!["sweep", file.to_str().unwrap(), "--out", o], vec!["merge", o, "--out", other]] {
        let (_, stderr) = exits(2, &args);
        assert!(
            stderr.contains("is in use by grainsort sweep, ")
                && stderr.contains(&holder)
                && stderr.lines().count() == 1,
            "{stderr}"
        );
    }
    first.kill().unwrap();
    first.wait().unwrap();
}

#[test]
fn a_bad_axis_is_refused_with_its_name() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, "[axes]\nslope_deg = [20.0, 95.0]\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_grainsort"))
        .args(["sweep", file.to_str().unwrap(), "--out", tmp.path().join("o").to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr.contains("slope_deg = 95.0") && stderr.contains("(0, 90)") && stderr.lines().count() == 1,
        "{stderr}"
    );
}

#[test]
fn plots_are_drawn_for_a_sweep_and_for_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let sweep = tmp.path().join("sweep");
    grainsort(&["sweep", file.to_str().unwrap(), "--out", sweep.to_str().unwrap()]);
    assert!(!sweep.join("sweep.svg").exists(), "no plots unless asked for");
    grainsort(&["plot", sweep.to_str().unwrap(), "--log-tau"]);
    let svg = |dir: &Path, name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    let summary = svg(&sweep, "sweep.svg");
    // x is the first varied numeric axis; the other axis makes one series per value.
    assert!(
        summary.contains("slope φ (degrees)") && summary.contains("m_A/m_B = 2") && summary.contains("t_0.95"),
        "{summary}"
    );
    let profiles = svg(&sweep, "profiles.svg");
    // Colour tells the scene, line style the quantity: each named once in the legend.
    assert!(profiles.contains("height z = y/h") && profiles.contains("\nφ = 26°, m_A/m_B = 1\n"), "{profiles}");
    assert_eq!(profiles.matches("\nc_B\n").count(), 1);
    assert!(profiles.contains("size_ratio") || profiles.contains("r_A/r_B = 1.1"), "the scene in the title");
    assert!(svg(&sweep, "centroids.svg").contains("(log scale)"));

    let run = tmp.path().join("run");
    let stdout = grainsort(&[
        "run",
        "--set",
        "grid.cells=20",
        "--set",
        "time.end=100",
        "--set",
        "time.spacing=\"linear\"",
        "--set",
        "output.plots=true",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(stdout.contains("profiles.svg") && stdout.contains("centroids.svg"), "{stdout}");
    let centroids = svg(&run, "centroids.svg");
    assert!(
        centroids.contains("z_A") && centroids.contains("dimensionless time τ") && !centroids.contains("(log scale)")
    );
}

/// A sweep whose product is huge is refused at once, with one line naming the axes, their
/// counts and the limit, by `sweep` and by `slurm`: no allocation of the product (which aborted
/// with "memory allocation of 512000000000000 bytes failed", or "capacity overflow").
#[test]
fn a_huge_sweep_is_refused_naming_its_axes_and_the_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let range = |key: &str| format!("{key} = {{ from = 0.5, to = 2.0, count = 1000000 }}\n");
    let two = format!("[axes]\nslope_deg = {{ from = 20.0, to = 30.0, count = 1000000 }}\n{}", range("alpha"));
    let four = format!("{two}{}{}", range("size_ratio"), range("mass_ratio"));
    let seven = format!("{four}{}{}{}", range("restitution"), range("depth_ratio"), range("mean_x"));
    for (name, text, scenes) in [
        ("two", &two, "1000000000000 scenes"),
        ("four", &four, "1000000000000000000000000 scenes"),
        ("seven", &seven, "more than 3.4e38 scenes"),
    ] {
        let file = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&file, text).unwrap();
        let (file, out) = (file.to_str().unwrap(), tmp.path().join(name));
        for args in [vec!["sweep", file, "--out"], vec!["slurm", file, "--shards", "2", "--out"]] {
            let (_, stderr) = exits(2, &[&args[..], &[out.to_str().unwrap()]].concat());
            assert!(
                stderr.contains("slope_deg (1000000) × alpha (1000000)")
                    && stderr.contains(scenes)
                    && stderr.contains("more than the 10000000 one sweep may have")
                    && stderr.lines().count() == 1,
                "{args:?}: {stderr}"
            );
        }
    }
    // A count beyond the limit is refused on its own axis.
    let file = tmp.path().join("count.toml");
    std::fs::write(&file, "[axes]\nslope_deg = { from = 20.0, to = 30.0, count = 1000000000000 }\n").unwrap();
    let (_, stderr) = exits(2, &["sweep", file.to_str().unwrap(), "--out", tmp.path().join("c").to_str().unwrap()]);
    assert!(stderr.contains("`count` = 1000000000000") && stderr.contains("[1, 10000000]"), "{stderr}");
}

/// A scene that repeats another is refused before anything runs, naming both; `slurm` refuses
/// one that repeats a scene of another shard, which a task keys only for its own shard.
#[test]
fn a_repeated_scene_is_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    // 20 and 20.0 are the same slope.
    std::fs::write(&file, "[base]\ngrid.cells = 20\ntime.end = 50.0\n[axes]\nslope_deg = [20.0, 25.0, 20]\n").unwrap();
    let file = file.to_str().unwrap();
    let out = tmp.path().join("o");
    let (_, stderr) = exits(2, &["sweep", file, "--out", out.to_str().unwrap()]);
    assert!(stderr.contains("slope_deg = 20: ") && stderr.contains("the same scene as scene 0 (slope_deg = 20.0)"));
    assert!(!out.exists(), "a refused sweep leaves no directory");
    let (_, stderr) = exits(2, &["slurm", file, "--shards", "2", "--out", tmp.path().join("s").to_str().unwrap()]);
    assert!(stderr.contains("the same scene as scene 0") && stderr.lines().count() == 1, "{stderr}");
    // Shard 1/2 holds scenes 0 and 2, shard 2/2 scene 1 alone.
    let (_, stderr) = exits(2, &["sweep", file, "--shard", "1/2", "--out", tmp.path().join("a").to_str().unwrap()]);
    assert!(stderr.contains("the same scene as scene 0"), "{stderr}");
    grainsort(&["sweep", file, "--shard", "2/2", "--out", tmp.path().join("b").to_str().unwrap()]);
}

/// Scenes are validated when they run: one refused there (a middle value; the first scene and
/// the last value of every axis are validated before the first scene) is a typed record of
/// status invalid-scene, without files, and the others run.
#[test]
fn a_scene_refused_when_it_runs_is_a_record() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, "[base]\ngrid.cells = 20\ntime.end = 50.0\n[axes]\nslope_deg = [20.0, 95.0, 25.0]\n")
        .unwrap();
    let out = tmp.path().join("o");
    let (stdout, stderr) = exits(1, &["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(stdout.contains("2 ok, 1 failed") && stderr.contains("1 of 3 scenes failed"), "{stdout}{stderr}");
    let refused = raw_records(&out).into_iter().find(|r| r.index == 1).unwrap();
    let failure = refused.summary.failure.clone().unwrap();
    assert_eq!(refused.status, grainsort::sweep::RecordStatus::InvalidScene);
    assert_eq!((failure.kind.as_str(), failure.flag.as_str(), failure.tau), ("invalid-scene", "INVALID_SCENE", None));
    assert!(failure.message.contains("`slope_deg` = 95.0") && failure.message.contains("(0, 90)"), "{failure:?}");
    assert_eq!(refused.run_dir, None);
    // The last value of an axis is refused before anything runs.
    std::fs::write(&file, "[axes]\nslope_deg = [20.0, 25.0, 95.0]\n").unwrap();
    let (_, stderr) = exits(2, &["sweep", file.to_str().unwrap(), "--out", tmp.path().join("p").to_str().unwrap()]);
    assert!(stderr.contains("slope_deg = 95.0") && stderr.lines().count() == 1, "{stderr}");
}

/// `--jobs` is 1 to 4096 threads for `sweep` and `stress` alike (Python's `jobs` too); 0 is
/// refused with one line, as Python refuses it.
#[test]
fn jobs_is_one_to_4096_threads_everywhere() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, SWEEP).unwrap();
    let out = tmp.path().join("o");
    let out = out.to_str().unwrap();
    for jobs in ["0", "4097", "-1", "x"] {
        for args in [vec!["sweep", file.to_str().unwrap()], vec!["stress", "--cells", "1"]] {
            let (_, stderr) = exits(2, &[&args[..], &["--jobs", jobs, "--out", out]].concat());
            assert!(
                stderr.contains("--jobs") && stderr.contains("[1, 4096]") && stderr.lines().count() == 1,
                "{args:?} --jobs {jobs}: {stderr}"
            );
        }
    }
    // Each value of --cells is a whole grid of scenes: a long list is refused before any is made.
    let many: Vec<String> = (0..17).map(|k| (100 + k).to_string()).collect();
    let (_, stderr) = exits(2, &["stress", "--cells", &many.join(","), "--out", out]);
    assert!(stderr.contains("--cells lists 17 cell counts: at most 16") && stderr.lines().count() == 1, "{stderr}");
}

#[test]
fn a_downstream_sweep_is_plotted_in_sorting_lengths() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, "[base]\nevolution = \"downstream\"\ngrid.cells = 20\n[axes]\nslope_deg = [24.0, 26.0]\n")
        .unwrap();
    let sweep = tmp.path().join("sweep");
    grainsort(&["sweep", file.to_str().unwrap(), "--out", sweep.to_str().unwrap()]);
    grainsort(&["plot", sweep.to_str().unwrap()]);
    let summary = std::fs::read_to_string(sweep.join("sweep.svg")).unwrap();
    assert!(
        summary.contains("L_0.95 (length to 95 % sorting)")
            && summary.contains("Length to 95 % sorting, final separation")
            && !summary.contains("t_0.95")
            && !summary.contains("ime to 95"),
        "{summary}"
    );
}

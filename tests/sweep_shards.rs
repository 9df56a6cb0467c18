//! Sweeps that survive their machine: killed with SIGKILL and resumed, split into shards and
//! merged, each ending byte-identical to one uninterrupted run; and the refusals.

use crate::common::{catoa, scenario_path, scratch_dir};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// 12 runs of about a second each: the ideal SM-NR scenario, 2 grid points × 6 seeds.
fn slow_sweep(dir: &Path, periods: u32) -> PathBuf {
    let file = dir.join("slow.toml");
    let scenario = scenario_path("scenarios/ideal-smnr.toml");
    std::fs::write(
        &file,
        format!(
            "name = \"slow\"\nscenario = {:?}\nseeds = {{ first = 1, count = 6 }}\n\n[set]\nperiods = {periods}\noutput.trace = false\n\n[grid]\nprotocol.skew_compensation = [true, false]\n",
            scenario.display().to_string()
        ),
    )
    .unwrap();
    file
}

fn sweep(args: &[&Path], extra: &[&str]) -> std::process::Output {
    let mut c = catoa();
    c.arg("sweep").env("RAYON_NUM_THREADS", "2");
    for a in args {
        c.arg(a);
    }
    c.args(extra).output().unwrap()
}

/// Every file under `dir`, relative path → bytes.
fn tree(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

fn assert_same_tree(a: &Path, b: &Path) {
    let (ta, tb) = (tree(a), tree(b));
    assert_eq!(ta.keys().collect::<Vec<_>>(), tb.keys().collect::<Vec<_>>(), "{} vs {}", a.display(), b.display());
    for (k, v) in &ta {
        assert!(v == &tb[k], "{k} differs between {} and {}", a.display(), b.display());
    }
}

#[test]
fn a_sweep_killed_three_times_and_resumed_ends_as_an_uninterrupted_one() {
    let dir = scratch_dir("sweep-kill");
    let file = slow_sweep(&dir, 30_000);
    let whole = dir.join("whole");
    let out = sweep(&[&file], &["--out", whole.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let resumed = dir.join("resumed");
    // Kill moments drawn once from a fixed seed (xorshift): 0.3–3.3 s into each attempt.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut done_before = Vec::new();
    for _ in 0..3 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let wait = Duration::from_millis(300 + x % 3000);
        let mut child = catoa()
            .env("RAYON_NUM_THREADS", "2")
            .arg("sweep")
            .arg(&file)
            .args(["--out", resumed.to_str().unwrap()])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(wait);
        child.kill().unwrap(); // SIGKILL on Unix
        child.wait().unwrap();
        let runs = resumed.join("runs");
        // Whatever is in runs/ is whole: every final-named file parses.
        let finished: Vec<String> = std::fs::read_dir(&runs)
            .map(|d| d.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
            .unwrap_or_default();
        for f in finished.iter().filter(|f| !f.starts_with('.')) {
            let text = std::fs::read_to_string(runs.join(f)).unwrap();
            serde_json::from_str::<serde_json::Value>(&text).unwrap_or_else(|e| panic!("{f} is half-written: {e}"));
        }
        done_before.push(finished.iter().filter(|f| !f.starts_with('.')).count());
    }
    // The last resume finishes, says how many were done, and nothing finished was lost.
    let out = sweep(&[&file], &["--out", resumed.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    let last = *done_before.last().unwrap();
    assert!(err.contains(&format!("{last} of 12 already done")), "{err} (runs found after the kills: {done_before:?})");
    assert!(done_before.windows(2).all(|w| w[0] <= w[1]), "a finished run was lost: {done_before:?}");
    assert!(last < 12, "the kills came too late to interrupt anything: {done_before:?}");
    assert_same_tree(&whole, &resumed);
    // Running again into the finished directory runs nothing and changes no byte.
    let out = sweep(&[&file], &["--out", resumed.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("12 of 12 already done, 0 to run"));
    assert_same_tree(&whole, &resumed);
}

#[test]
fn three_shards_merged_are_the_unsharded_sweep() {
    let dir = scratch_dir("sweep-shards");
    let file = slow_sweep(&dir, 200);
    let whole = dir.join("whole");
    assert!(sweep(&[&file], &["--out", whole.to_str().unwrap()]).status.success());
    let shards: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("s{k}"))).collect();
    for (k, s) in shards.iter().enumerate() {
        let out = sweep(&[&file], &["--shard", &format!("{}/3", k + 1), "--out", s.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(std::fs::read_dir(s.join("runs")).unwrap().count(), 4, "shard {} holds 4 of 12 runs", k + 1);
        assert!(!s.join("rows.csv").exists(), "a shard writes no outputs");
    }
    // A Slurm array task finds its shard in the environment.
    let slurm = dir.join("slurm2");
    let out = catoa()
        .arg("sweep")
        .arg(&file)
        .args(["--out", slurm.to_str().unwrap()])
        .envs([("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_MIN", "0"), ("SLURM_ARRAY_TASK_COUNT", "3")])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("shard 2/3: 4 runs"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_tree(&shards[1].join("runs"), &slurm.join("runs"));

    let merged = dir.join("merged");
    let mut args: Vec<&Path> = vec![Path::new("merge"), Path::new("--out"), &merged];
    args.extend(shards.iter().map(PathBuf::as_path));
    let out = sweep(&args, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_same_tree(&whole, &merged);
}

fn refused(out: std::process::Output, expect: &str) {
    crate::common::assert_refused(&out, expect);
}

#[test]
fn bad_shards_and_changed_sweeps_are_refused_naming_the_problem() {
    let dir = scratch_dir("sweep-refusals");
    let file = slow_sweep(&dir, 100);
    let out_dir = dir.join("never");
    for bad in ["0/3", "4/3"] {
        refused(
            sweep(&[&file], &["--shard", bad, "--out", out_dir.to_str().unwrap()]),
            &format!("--shard {bad}: K counts from 1 to N = 3"),
        );
        assert!(!out_dir.exists());
    }
    let inconsistent = catoa()
        .arg("sweep")
        .arg(&file)
        .args(["--out", out_dir.to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "3")
        .output()
        .unwrap();
    refused(inconsistent, "SLURM_ARRAY_TASK_ID is set without SLURM_ARRAY_TASK_COUNT or SLURM_ARRAY_TASK_MAX");
    assert!(!out_dir.exists());
    let (s1, s2) = (dir.join("s1"), dir.join("s2"));
    assert!(sweep(&[&file], &["--shard", "1/2", "--out", s1.to_str().unwrap()]).status.success());
    // A missing shard: the runs it holds are named.
    let merged = dir.join("merged");
    refused(
        sweep(&[Path::new("merge"), Path::new("--out"), &merged, &s1], &[]),
        "6 of 12 runs are in no shard: 1, 3, 5, 7, 9, 11",
    );
    assert!(!merged.exists(), "nothing written");
    // The same shard twice.
    refused(sweep(&[Path::new("merge"), Path::new("--out"), &merged, &s1, &s1], &[]), "runs given twice: run 0 in");
    // A shard of another sweep (one more seed): named with what differs.
    let other = dir.join("other.toml");
    std::fs::write(&other, std::fs::read_to_string(&file).unwrap().replace("count = 6", "count = 7")).unwrap();
    assert!(sweep(&[&other], &["--shard", "2/2", "--out", s2.to_str().unwrap()]).status.success());
    refused(sweep(&[Path::new("merge"), Path::new("--out"), &merged, &s1, &s2], &[]), "is another sweep than");
    refused(sweep(&[Path::new("merge"), Path::new("--out"), &merged, &s1, &s2], &[]), "the sweep file differs (line 3");
    assert!(!merged.exists(), "nothing written");
    // Resuming with a changed sweep file, or as another shard.
    refused(
        sweep(&[&other], &["--shard", "1/2", "--out", s1.to_str().unwrap()]),
        "holds another sweep, refusing to resume it: the sweep file differs (line 3",
    );
    refused(
        sweep(&[&file], &["--shard", "2/3", "--out", s1.to_str().unwrap()]),
        "it holds shard 1/2 and this is shard 2/3",
    );
    // A directory that is not a sweep's.
    let foreign = dir.join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    refused(sweep(&[&file], &["--out", foreign.to_str().unwrap()]), "is not a catoa sweep directory");
    assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1);
}

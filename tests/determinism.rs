//! Same scenario and seed → byte-identical outputs, whatever the thread count.

use crate::common::{catoa, scenario_path, scratch_dir};
use std::path::Path;

fn run_cli(out: &Path, threads: &str, sets: &[&str]) {
    let mut cmd = catoa();
    cmd.arg("run")
        .arg(scenario_path("scenarios/ideal-smnr.toml"))
        .arg("--out")
        .arg(out)
        .env("RAYON_NUM_THREADS", threads);
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let run = cmd.output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
}

fn same_files(a: &Path, b: &Path) {
    for name in ["summary.json", "trace.csv", "nodes.csv", "scenario.toml"] {
        let x = std::fs::read(a.join(name)).unwrap();
        let y = std::fs::read(b.join(name)).unwrap();
        assert!(x == y, "{name} differs between {a:?} and {b:?}");
    }
}

#[test]
fn same_seed_gives_identical_files_for_any_thread_count() {
    let dir = scratch_dir("determinism");
    let sets = ["periods=300"];
    run_cli(&dir.join("a"), "1", &sets);
    run_cli(&dir.join("b"), "2", &sets);
    run_cli(&dir.join("c"), "2", &sets);
    same_files(&dir.join("a"), &dir.join("b"));
    same_files(&dir.join("b"), &dir.join("c"));
    // And a different seed really changes the numbers.
    run_cli(&dir.join("d"), "1", &["periods=300", "seed=2"]);
    assert_ne!(std::fs::read(dir.join("a/trace.csv")).unwrap(), std::fs::read(dir.join("d/trace.csv")).unwrap());
}

/// A warm-start experiment trains CATOA on rayon (the SVGP bound is summed over row chunks
/// in parallel): at 1, 2 and 3 threads every file it writes is byte-identical.
#[test]
fn experiment_outputs_are_identical_at_one_two_and_three_threads() {
    let dir = scratch_dir("determinism-experiment");
    for threads in ["1", "2", "3"] {
        let run = catoa()
            .arg("run")
            .arg(scenario_path("scenarios/paper/warm-start.toml"))
            .args(["--set", "periods=60", "--out"])
            .arg(dir.join(threads))
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    }
    let mut names: Vec<_> = std::fs::read_dir(dir.join("1")).unwrap().map(|e| e.unwrap().file_name()).collect();
    names.sort();
    assert!(names.iter().any(|n| n == "model.json"), "the trained model is among the outputs: {names:?}");
    for other in ["2", "3"] {
        let mut theirs: Vec<_> = std::fs::read_dir(dir.join(other)).unwrap().map(|e| e.unwrap().file_name()).collect();
        theirs.sort();
        assert_eq!(names, theirs);
        for name in &names {
            let (a, b) =
                (std::fs::read(dir.join("1").join(name)).unwrap(), std::fs::read(dir.join(other).join(name)).unwrap());
            assert!(a == b, "{name:?} differs between 1 and {other} threads");
        }
    }
}

#[test]
fn rerunning_into_an_existing_output_replaces_it() {
    let dir = scratch_dir("rerun");
    run_cli(&dir.join("a"), "1", &["periods=20"]);
    run_cli(&dir.join("a"), "1", &["periods=30", "output.trace=false"]);
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("a/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["periods"], 30);
    assert!(!dir.join("a/trace.csv").exists(), "the old trace must not survive");
    // A directory that is not ours is never replaced.
    std::fs::create_dir_all(dir.join("mine")).unwrap();
    std::fs::write(dir.join("mine/notes.txt"), "keep").unwrap();
    let run = catoa()
        .arg("run")
        .arg(scenario_path("scenarios/ideal-smnr.toml"))
        .arg("--out")
        .arg(dir.join("mine"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(dir.join("mine/notes.txt").exists());
}

/// Adding a node leaves every other node's clock and placement as it was.
#[test]
fn adding_a_node_does_not_shift_other_streams() {
    let a = crate::common::load("scenarios/ideal-smnr.toml", &["output.trace=false", "periods=2"]);
    let b = crate::common::load("scenarios/ideal-smnr.toml", &["output.trace=false", "periods=2", "nodes.count=9"]);
    let ra = scenarios::run_scenario(&a, scenarios::RunOptions::default()).unwrap();
    let rb = scenarios::run_scenario(&b, scenarios::RunOptions::default()).unwrap();
    for k in 0..8 {
        assert_eq!(ra.hardware[k], rb.hardware[k], "node {k} hardware");
        let t = sim_core::SimTime::ZERO;
        assert_eq!(ra.world.reference_in_world(k, t), rb.world.reference_in_world(k, t), "node {k} position");
    }
}

/// A swarm large enough that each emission's receptions run on rayon (24 nodes × 4 antennas:
/// 92 receptions per frame): the trace and summary are the same bytes at 1, 2 and 3 threads,
/// 1 being the one-at-a-time path.
#[test]
fn a_swarm_s_parallel_receptions_give_the_same_bytes_at_1_2_and_3_threads() {
    let dir = scratch_dir("determinism-swarm");
    let run = |out: &Path, threads: &str| {
        let r = catoa()
            .arg("run")
            .arg(scenario_path("scenarios/dw1000-smnr.toml"))
            .args(["--set", "nodes.count=24", "--set", "periods=6", "--set", "radio.cir=\"window\""])
            .args(["--set", "nodes.placement={kind=\"random_box\", min_m=[0.0,0.0,0.5], max_m=[40.0,30.0,2.0]}"])
            .arg("--out")
            .arg(out)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    };
    for t in ["1", "2", "3"] {
        run(&dir.join(t), t);
    }
    for name in ["summary.json", "trace.csv"] {
        let one = std::fs::read(dir.join("1").join(name)).unwrap();
        for t in ["2", "3"] {
            assert!(one == std::fs::read(dir.join(t).join(name)).unwrap(), "{name} differs between 1 and {t} threads");
        }
    }
}

/// A cold start of 32 nodes: eq. (9)'s standard errors come from an eigendecomposition of a
/// 96 × 96 matrix and the localization from SVDs, all at a fixed split (never faer's global
/// parallelism, which follows the pool): at 1, 2 and 3 threads every file is byte-identical.
#[test]
fn a_large_cold_start_is_identical_at_one_two_and_three_threads() {
    let dir = scratch_dir("determinism-cold");
    for threads in ["1", "2", "3"] {
        let run = catoa()
            .arg("run")
            .arg(scenario_path("scenarios/cold-start-swarm.toml"))
            .args([
                "--set",
                "nodes.count=32",
                "--set",
                "periods=5",
                "--set",
                "experiment.warm_start_set=[\"periods=100\"]",
            ])
            .arg("--out")
            .arg(dir.join(threads))
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    }
    for name in ["summary.json", "errors.csv", "cdf.csv", "model.json"] {
        let one = std::fs::read(dir.join("1").join(name)).unwrap();
        for other in ["2", "3"] {
            assert!(one == std::fs::read(dir.join(other).join(name)).unwrap(), "{name}: 1 and {other} threads differ");
        }
    }
}

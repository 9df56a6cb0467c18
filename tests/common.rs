use scenarios::{Override, Scenario};
use std::path::{Path, PathBuf};

pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn scenario_path(rel: &str) -> PathBuf {
    repo().join(rel)
}

pub fn load(rel: &str, sets: &[&str]) -> Scenario {
    let overrides: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    scenarios::load(&scenario_path(rel), &overrides).unwrap()
}

pub fn parse_str(text: &str, sets: &[&str]) -> Result<Scenario, scenarios::ScenarioError> {
    let overrides: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    scenarios::parse(text, Path::new("inline.toml"), &overrides)
}

/// A fresh empty directory under the target dir, unique per test name.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn catoa() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_catoa"))
}

/// A command that must fail with one clear message containing `expect`, and no panic.
pub fn assert_refused(out: &std::process::Output, expect: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "succeeded; expected: {expect}");
    assert!(err.contains(expect), "{err}\nexpected: {expect}");
    assert!(!err.contains("panicked"), "{err}");
}

/// `catoa ARGS`, which must succeed: its standard output.
pub fn catoa_ok(args: &[&str]) -> String {
    let out = catoa().args(args).output().unwrap();
    assert!(out.status.success(), "catoa {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A path as a command-line argument.
pub fn arg(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `scenarios/dw1000-smnr.toml` run into `dir` for `periods` periods with the windowed CIR and
/// every link in line of sight, with `extra` arguments: eight 4-antenna robots whose trace.csv
/// is a catoa-log, nodes.csv their positions, antennas.csv their true delays.
pub fn los_robots(dir: &Path, periods: u32, extra: &[&str]) -> String {
    let periods = format!("periods={periods}");
    let scenario = scenario_path("scenarios/dw1000-smnr.toml");
    let mut args = vec!["run", arg(&scenario), "--set", &periods, "--set", "radio.cir=\"window\""];
    args.extend(["--set", "radio.channel.nlos_probability=0.0", "--out", arg(dir)]);
    args.extend(extra);
    catoa_ok(&args)
}

/// `catoa apply MODEL --offsets OFFSETS` on the log of a [`los_robots`] run, against its
/// positions, ranges to `out`, with `extra` arguments: the raw and the calibrated RMSE it
/// prints, m.
pub fn applied_rmse_m(model: &Path, offsets: &Path, run: &Path, out: &Path, extra: &[&str]) -> (f64, f64) {
    let (trace, positions) = (run.join("trace.csv"), run.join("nodes.csv"));
    let mut args = vec!["apply", arg(model), "--offsets", arg(offsets), "--log", arg(&trace)];
    args.extend(["--positions", arg(&positions), "--out", arg(out)]);
    args.extend(extra);
    let printed = catoa_ok(&args);
    let line = printed.lines().find(|l| l.starts_with("against the positions")).unwrap();
    let nums: Vec<f64> =
        line.split(|c: char| !(c.is_ascii_digit() || c == '.')).filter_map(|w| w.parse().ok()).collect();
    (nums[0], nums[2])
}

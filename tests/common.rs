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

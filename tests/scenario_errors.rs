//! Bad input: one clear message naming the file and key (line and column where TOML gives
//! them), a non-zero exit, and no output directory.

use crate::common::{catoa, parse_str, scratch_dir};

const GOOD: &str = r#"name = "t"
periods = 3

[nodes]
count = 3
placement = { kind = "random_box", min_m = [0.0, 0.0, 0.0], max_m = [5.0, 5.0, 1.0] }
"#;

fn message(text: &str, sets: &[&str]) -> String {
    parse_str(text, sets).expect_err("should be rejected").to_string()
}

#[test]
fn the_minimal_scenario_is_accepted_with_defaults() {
    let s = parse_str(GOOD, &[]).unwrap();
    assert_eq!(s.seed, 0);
    assert!(s.output.trace);
    assert_eq!(s.protocol, scenarios::scenario::schema::ProtocolSpec::default());
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let text = GOOD.replace("count = 3", "count = 3\nnodez = 4");
    let m = message(&text, &[]);
    assert!(m.starts_with("inline.toml:6:1"), "{m}");
    assert!(m.contains("nodes.nodez") && m.contains("unknown field"), "{m}");
}

#[test]
fn wrong_type_is_named_with_its_line_and_column() {
    let m = message(&GOOD.replace("periods = 3", "periods = \"three\""), &[]);
    assert!(m.starts_with("inline.toml:2:1") && m.contains("`periods`"), "{m}");
    assert!(m.contains("invalid type"), "{m}");
}

#[test]
fn unknown_and_misplaced_methods_are_named_with_their_line() {
    let text = format!(
        "{GOOD}[radio]\nkind = \"dw1000\"\n[experiment]\nkind = \"warm_start\"\nmethods = [\"raw\", \"catao\"]\n"
    );
    let m = message(&text, &[]);
    assert!(m.starts_with("inline.toml:11:"), "{m}");
    assert!(m.contains("experiment.methods[1]") && m.contains("catao") && m.contains("`catoa`"), "{m}");
}

#[test]
fn negative_node_count_is_rejected() {
    let m = message(&GOOD.replace("count = 3", "count = -3"), &[]);
    assert!(m.starts_with("inline.toml:5:1") && m.contains("`nodes.count`") && m.contains("-3"), "{m}");
    let m = message(&GOOD.replace("count = 3", "count = 1"), &[]);
    assert!(m.contains("`nodes.count`") && m.contains("between 2 and"), "{m}");
}

#[test]
fn overrides_are_blamed_by_argument() {
    let m = message(GOOD, &["nodes.count=-1"]);
    assert!(m.starts_with("--set nodes.count=-1") && m.contains("`nodes.count`"), "{m}");
    let m = message(GOOD, &["protocol.skew_compensaton=false"]);
    assert!(m.contains("--set protocol.skew_compensaton=false") && m.contains("unknown field"), "{m}");
    assert!(scenarios::Override::parse("periods").is_err());
    assert!(scenarios::Override::parse("name=unquoted words").is_err());
}

#[test]
fn semantic_errors_point_at_the_key() {
    let text = GOOD.replace("max_m = [5.0, 5.0, 1.0]", "max_m = [5.0, -5.0, 1.0]");
    let m = message(&text, &[]);
    assert!(m.contains("`nodes.placement.max_m`") && m.contains("inline.toml:6:"), "{m}");
    let m = message(GOOD, &["protocol.slot_s=0.05"]);
    assert!(m.contains("`protocol`") && m.contains("period"), "{m}");
}

#[test]
fn syntax_errors_give_line_and_column() {
    let m = message("name = \"t\"\nperiods = = 3\n", &[]);
    assert!(m.starts_with("inline.toml:2:"), "{m}");
}

#[test]
fn cli_rejects_bad_input_without_writing_output() {
    let dir = scratch_dir("cli_bad_input");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, GOOD.replace("count = 3", "count = -3")).unwrap();
    let out = dir.join("out");
    for (file, sets) in [
        (bad.clone(), vec![]),
        (dir.join("missing.toml"), vec![]),
        (bad.clone(), vec!["--set", "nodes.count=4", "--set", "periods=x"]),
    ] {
        let run = catoa().arg("run").arg(&file).arg("--out").arg(&out).args(&sets).output().unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{file:?} {sets:?} succeeded");
        assert_eq!(stderr.lines().count(), 1, "one message: {stderr}");
        assert!(stderr.starts_with("error: "), "{stderr}");
        assert!(!out.exists(), "output written for {file:?}");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().contains("partial"))
            .collect();
        assert!(leftovers.is_empty(), "staging left behind");
    }
    let run = catoa().arg("run").arg(&bad).arg("--out").arg(&out).output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("bad.toml:5:1") && stderr.contains("nodes.count"), "{stderr}");
    let run = catoa().arg("run").arg(dir.join("missing.toml")).output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("missing.toml") && stderr.contains("cannot read"), "{stderr}");
}

/// The fidelity keys: each bad value is refused naming its key and line.
#[test]
fn fidelity_keys_are_checked_and_located() {
    let dw = format!("{GOOD}[radio]\nkind = \"dw1000\"\n");
    // A material below vacuum's permittivity.
    let text = format!(
        "{dw}surfaces = {{ kind = \"ground\", material = {{ relative_permittivity = 0.5, conductivity_s_per_m = 0.01 }} }}\n"
    );
    let m = message(&text, &[]);
    assert!(
        m.starts_with("inline.toml:9:") && m.contains("radio.surfaces") && m.contains("relative_permittivity"),
        "{m}"
    );
    // A channel the DW1000 does not have.
    let m = message(&format!("{dw}uwb_channel = 6\n"), &[]);
    assert!(m.starts_with("inline.toml:9:") && m.contains("uwb_channel") && m.contains("1, 2, 3, 4, 5 or 7"), "{m}");
    // A gain curve steeper than the diagonal.
    let m = message(&format!("{dw}agc = {{ knee_dbm = -85.0, slope = 1.5 }}\n"), &[]);
    assert!(m.starts_with("inline.toml:9:") && m.contains("radio.agc") && m.contains("slope"), "{m}");
    // One heading short.
    let m = message(&GOOD.replace("count = 3", "count = 3\nheadings_deg = [0.0, 90.0]"), &[]);
    assert!(
        m.starts_with("inline.toml:6:") && m.contains("nodes.headings_deg") && m.contains("2 headings for 3"),
        "{m}"
    );
    // The outdoor layout on a protocol it does not log.
    let m = message(&format!("{dw}[output]\ndataset = \"outdoor_static\"\n"), &[]);
    assert!(m.contains("output.dataset") && m.contains("ss_twr"), "{m}");
    // Temperature on the ideal radio.
    let m = message(&format!("{GOOD}[temperature]\nambient_c = 30.0\n"), &[]);
    assert!(m.contains("temperature") && m.contains("dw1000"), "{m}");
    // The receiver's sampling, jitter and read-out noise (docs/physics.md §3d), and the
    // pulse's falling side.
    for (line, key, says) in [
        ("sampling_phase_taps = 1.0", "radio.sampling_phase_taps", "[0, 1)"),
        ("stamp_jitter_s = -1e-12", "radio.stamp_jitter_s", "between 0 and 1 ns"),
        ("fp_ampl_noise_db = 25.0", "radio.fp_ampl_noise_db", "between 0 and 20 dB"),
        ("cir_pwr_noise_db = -1.0", "radio.cir_pwr_noise_db", "between 0 and 20 dB"),
        ("pulse = { kind = \"gaussian\", sigma_s = 0.5e-9, fall_sigma_s = 30e-9 }", "radio.pulse", "fall_sigma_s"),
    ] {
        let m = message(&format!("{dw}{line}\n"), &[]);
        assert!(m.starts_with("inline.toml:9:") && m.contains(key) && m.contains(says), "{m}");
    }
    // A waypoint path's acceleration must be positive.
    let motion = "motion = [{ kind = \"waypoints\", node = 1, points_m = [[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]], speed_mps = 0.5, accel_mps2 = -0.5 }]";
    let m = message(&GOOD.replace("count = 3", &format!("count = 3\n{motion}")), &[]);
    assert!(
        m.starts_with("inline.toml:6:") && m.contains("nodes.motion[0].accel_mps2") && m.contains("positive"),
        "{m}"
    );
    // A turn in place where the node does not stop.
    let turning = motion.replace("accel_mps2 = -0.5", "turn_rate_dps = 90.0");
    let m = message(&GOOD.replace("count = 3", &format!("count = 3\n{turning}")), &[]);
    assert!(m.contains("nodes.motion[0].turn_rate_dps") && m.contains("needs accel_mps2"), "{m}");
    // On the ideal radio they are DW1000 keys.
    let m = message(&format!("{GOOD}[radio]\nkind = \"ideal\"\nstamp_jitter_s = 1e-10\n"), &[]);
    assert!(m.contains("stamp_jitter_s"), "{m}");
}

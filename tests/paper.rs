//! RMSE regression tests on the shipped paper scenarios, at reduced sizes.

use crate::common::load;
use scenarios::experiment::run_experiment;

/// Warm start (scenarios/paper/warm-start.toml) at 150 instead of 1200 periods per rectangle,
/// the default seed and three others. Bounds:
/// - raw 0.20–0.60 m: the paper's raw is 0.38 m; here it is set by 4 nodes' antenna-delay
///   draws (1.2 ns spread per delay), 0.26–0.42 m over these seeds at full size;
/// - catoa < 0.35 × raw and catoa < shalaby2023: the paper has 8.2 vs 38 and 11.8 cm;
/// - catoa ≤ 1.5 × oracle (the goal is 1.15; full size gives 0.98–1.01).
#[test]
#[ignore = "long reproduction: the reproduction suite runs it (README, \"Tests\")"]
fn warm_start_orderings_hold_for_four_seeds() {
    for seed in [2u64, 3, 4, 5] {
        let s = load("scenarios/paper/warm-start.toml", &[&format!("seed={seed}"), "periods=150"]);
        let res = run_experiment(&s, &crate::common::scenario_path("scenarios/paper"), |_| {}).unwrap();
        let rmse = |n: &str| res.methods.iter().find(|m| m.name == n).map(|m| m.stats.rmse).unwrap();
        let (raw, shalaby, catoa, oracle) = (rmse("raw"), rmse("shalaby2023"), rmse("catoa"), rmse("oracle"));
        println!(
            "seed {seed}: raw {raw:.4} shalaby2023 {shalaby:.4} per-pair {:.4} catoa {catoa:.4} oracle {oracle:.4} (catoa/oracle {:.3})",
            rmse("per-pair"),
            catoa / oracle
        );
        assert!((0.20..=0.60).contains(&raw), "seed {seed}: raw {raw}");
        assert!(catoa < 0.35 * raw, "seed {seed}: catoa {catoa} vs raw {raw}");
        assert!(catoa < shalaby, "seed {seed}: catoa {catoa} vs shalaby2023 {shalaby}");
        assert!(catoa <= 1.5 * oracle, "seed {seed}: catoa {catoa} vs oracle {oracle}");
    }
}

#[test]
fn experiment_keys_are_checked() {
    let bad = crate::common::parse_str(
        &std::fs::read_to_string(crate::common::scenario_path("scenarios/paper/warm-start.toml")).unwrap(),
        &["experiment.methods=[\"raw\", \"catoaa\"]"],
    )
    .unwrap_err()
    .to_string();
    assert!(bad.contains("experiment.methods") && bad.contains("catoaa"), "{bad}");
    let text = std::fs::read_to_string(crate::common::scenario_path("scenarios/paper/warm-start.toml"))
        .unwrap()
        .replace("train_fraction = 0.7", "train_fraction = 70");
    let bad = crate::common::parse_str(&text, &[]).unwrap_err().to_string();
    assert!(bad.contains("experiment.train_fraction") && bad.contains("inline.toml:"), "{bad}");
}

/// Cold start (scenarios/paper/cold-start.toml) at reduced size: the warm start at 150
/// periods per rectangle, 200 test periods per topology, the default seed and three others.
/// Bounds: the paper's orderings, ranging and localization catoa < shalaby2023 < raw (11.3 <
/// 16.7 < 24.7 cm ranging, 9.6 < 11.5 < 16.8 cm localization); in ranging the all-antenna
/// cold start below shalaby2023 as well; catoa's 95 % coverage at least 0.85. catoa/oracle is
/// a result, not a property of the code (1.8–2.2 here: the hull-corner nodes' weakly
/// determined o, results/README.md), so it is printed, not asserted. The cold start over all
/// four topologies at once (catoa-layouts) must meet the bound, catoa/oracle ≤ 1.5,
/// and the orderings.
#[test]
#[ignore = "long reproduction: the reproduction suite runs it (README, \"Tests\")"]
fn cold_start_orderings_hold_for_four_seeds() {
    for seed in [101u64, 102, 103, 104] {
        let s = load(
            "scenarios/paper/cold-start.toml",
            &[&format!("seed={seed}"), "periods=200", "experiment.warm_start_set=[\"periods=150\"]"],
        );
        let res = run_experiment(&s, &crate::common::scenario_path("scenarios/paper"), |_| {}).unwrap();
        let rmse = |n: &str| res.methods.iter().find(|m| m.name == n).map(|m| m.stats.rmse).unwrap();
        let loc = |n: &str| res.localization.iter().find(|m| m.0 == n).map(|m| m.1).unwrap();
        let (raw, shalaby, catoa, oracle) = (rmse("raw"), rmse("shalaby2023"), rmse("catoa"), rmse("oracle"));
        let (antennas, layouts) = (rmse("catoa-antennas"), rmse("catoa-layouts"));
        println!(
            "seed {seed}: ranging raw {raw:.4} shalaby2023 {shalaby:.4} catoa {catoa:.4} catoa-eq9 {:.4} catoa-online {:.4} catoa-antennas {antennas:.4} oracle {oracle:.4} (catoa/oracle {:.2}); localization raw {:.4} shalaby2023 {:.4} catoa {:.4}",
            rmse("catoa-eq9"),
            rmse("catoa-online"),
            catoa / oracle,
            loc("raw"),
            loc("shalaby2023"),
            loc("catoa")
        );
        assert!(catoa < shalaby && shalaby < raw, "seed {seed}: ranging {catoa} / {shalaby} / {raw}");
        assert!(antennas < shalaby, "seed {seed}: catoa-antennas {antennas} vs shalaby2023 {shalaby}");
        println!(
            "seed {seed}: catoa-layouts {layouts:.4} (/oracle {:.3}), localization {:.4}",
            layouts / oracle,
            loc("catoa-layouts")
        );
        assert!(layouts <= 1.5 * oracle, "seed {seed}: catoa-layouts {layouts} against 1.5 × oracle {oracle}");
        assert!(loc("catoa-layouts") < loc("shalaby2023"), "seed {seed}: catoa-layouts localization");
        // catoa's σ carries its o's standard errors: at least 85 % of its errors inside
        // ±1.96σ (ζ's variance alone covered 0.66–0.69 at full size).
        let coverage = res.methods.iter().find(|m| m.name == "catoa").and_then(|m| m.uncertainty.as_ref()).unwrap();
        println!("seed {seed}: catoa 95 % coverage {:.3}", coverage.coverage_95);
        assert!(coverage.coverage_95 >= 0.85, "seed {seed}: catoa 95 % coverage {}", coverage.coverage_95);
        assert!(loc("catoa") < loc("shalaby2023") && loc("shalaby2023") < loc("raw"), "seed {seed}: localization");
    }
}

/// Training periods (scenarios/paper/training-periods.toml) at reduced size. What must hold:
/// estimating o helps (20 periods beat 0 by a factor 3: without o the ranges keep the new
/// nodes' antenna delays). How flat catoa's curve is by 10 periods is a result (6 % above the
/// 20-period value at full size, results/README.md), printed, not asserted. The cold start over
/// all four topologies at once must meet the bound: at 10 periods ≤ 1.05 × its value
/// at 20.
#[test]
#[ignore = "long reproduction: the reproduction suite runs it (README, \"Tests\")"]
fn training_periods_curve_falls() {
    let s = load(
        "scenarios/paper/training-periods.toml",
        &[
            "periods=200",
            "experiment.warm_start_set=[\"periods=150\"]",
            "experiment.training_periods_curve=[0, 5, 10, 20]",
        ],
    );
    let res = run_experiment(&s, &crate::common::scenario_path("scenarios/paper"), |_| {}).unwrap();
    let curve = res.curve.expect("a curve");
    let catoa = &curve.ranging_rmse_m["catoa"];
    println!(
        "training periods {:?}: catoa {catoa:?}, 10 vs 20 periods {:.3}",
        curve.training_periods,
        catoa[2] / catoa[3]
    );
    assert!(catoa[3] < catoa[0] / 3.0, "{catoa:?}");
    let layouts = &curve.ranging_rmse_m["catoa-layouts"];
    println!("catoa-layouts {layouts:?}, 10 vs 20 periods {:.3}", layouts[2] / layouts[3]);
    assert!(layouts[2] <= 1.05 * layouts[3], "{layouts:?}");
}

/// `experiment.cold_start` takes the estimator's settings, each checked and named.
#[test]
fn cold_start_settings_are_validated_by_name() {
    let err = |file: &str, sets: &[&str]| {
        let text = std::fs::read_to_string(crate::common::scenario_path(file)).unwrap();
        crate::common::parse_str(&text, sets).unwrap_err().to_string()
    };
    let cold = "scenarios/paper/cold-start.toml";
    let m = err(cold, &["experiment.cold_start.loss_scale=-1.0"]);
    assert!(m.contains("experiment.cold_start.loss_scale") && m.contains("positive"), "{m}");
    let m = err(cold, &["experiment.cold_start.offset_prior_scale=-0.5"]);
    assert!(m.contains("experiment.cold_start.offset_prior_scale"), "{m}");
    let m = err(cold, &["experiment.cold_start.los=\"cauchy\""]);
    assert!(m.contains("experiment.cold_start") && m.contains("unknown field"), "{m}");
    let m = err("scenarios/paper/warm-start.toml", &["experiment.cold_start.link_sigma_m=0.0"]);
    assert!(m.contains("experiment.cold_start") && m.contains("cold-start experiments only"), "{m}");
    let m = err("scenarios/paper/warm-start.toml", &["experiment.methods=[\"catoa-online\"]"]);
    assert!(m.contains("experiment.methods[0]") && m.contains("cold-start experiments only"), "{m}");
    let m = err("scenarios/paper/warm-start.toml", &["experiment.methods=[\"raw\", \"catoa-antennas\"]"]);
    let m2 = err("scenarios/cold-start-swarm.toml", &["experiment.methods=[\"raw\", \"catoa-layouts\"]"]);
    assert!(m2.contains("experiment.methods[1]") && m2.contains("2 or more topologies"), "{m2}");
    assert!(m.contains("experiment.methods[1]") && m.contains("cold-start experiments only"), "{m}");
    let m = err(cold, &["nodes.antennas_m=[[0.0, 0.0, 0.0]]"]);
    assert!(m.contains("experiment.methods[5]") && m.contains("2 or more antennas"), "{m}");
    let m = err(cold, &["experiment.cold_start.dim=\"auto\""]);
    assert!(m.contains("experiment.cold_start.dim") && m.contains("2-D"), "{m}");
    // Each key left out keeps its default.
    let text = std::fs::read_to_string(crate::common::scenario_path(cold)).unwrap();
    let s = crate::common::parse_str(&text, &["experiment.cold_start.offset_prior_scale=0.0"]).unwrap();
    let c = s.experiment.unwrap().cold_start.unwrap();
    assert_eq!(c.offset_prior_scale, Some(0.0));
    assert_eq!(c.loss, calib::cold_start::ColdStartConfig::default().loss);
}

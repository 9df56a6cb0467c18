//! The tracking experiment (scenarios/beyond/moving-swarm.toml): robots that move, tracked by
//! each method's ranges through the swarm EKF, scored against the simulator's truth.

use crate::common::{load, scenario_path};

/// At reduced size (warm start at 150 periods per rectangle, 150 test periods), against the
/// simulator's truth: position RMSE catoa < shalaby2023 < raw, and the oracle below catoa;
/// every period tracked and scored. Consistency against χ²'s own numbers: a consistent
/// filter has 95 % of its periods' NEES inside the χ²(16) band; catoa's (ζ's σ, its o error
/// as bias states) must have at least 85 %, raw's (σ = 10 cm against ~50 cm of bias) at most
/// 5 %. catoa's mean NIS is below the other two methods' (its σ the most honest).
#[test]
fn a_moving_swarm_is_tracked_best_and_most_honestly_with_catoa() {
    let s = load("scenarios/beyond/moving-swarm.toml", &["periods=150", "experiment.warm_start_set=[\"periods=150\"]"]);
    let res = scenarios::experiment::run_experiment(&s, &scenario_path("scenarios/beyond"), |_| {}).unwrap();
    let track = |n: &str| res.tracks.iter().find(|t| t.summary.name == n).map(|t| &t.summary).unwrap();
    for t in &res.tracks {
        let c = &t.summary.consistency;
        println!(
            "{}: position RMSE {:.4} m, mean NEES {:.1} (dof {}, band of the mean {:.1}–{:.1}), periods in band {:.3}, mean NIS {:.2}, downweighted {}",
            t.summary.name,
            t.summary.position_rmse_m,
            c.mean_nees,
            c.nees_dof,
            c.mean_nees_band_95[0],
            c.mean_nees_band_95[1],
            c.nees_in_band,
            c.mean_nis,
            c.downweighted
        );
        assert_eq!(c.periods, 150, "{}", t.summary.name);
        assert_eq!(c.nees_dof, 16, "8 robots in 2-D");
        assert_eq!(t.points.len(), 150 * 8);
    }
    let rmse = |n: &str| track(n).position_rmse_m;
    assert!(rmse("oracle") < rmse("catoa") && rmse("catoa") < rmse("shalaby2023") && rmse("shalaby2023") < rmse("raw"));
    let in_band = |n: &str| track(n).consistency.nees_in_band;
    assert!(in_band("catoa") >= 0.85 && in_band("raw") <= 0.05, "{} {}", in_band("catoa"), in_band("raw"));
    let nis = |n: &str| track(n).consistency.mean_nis;
    assert!(
        nis("catoa") < nis("shalaby2023") && nis("catoa") < nis("raw"),
        "NIS {} {} {}",
        nis("catoa"),
        nis("shalaby2023"),
        nis("raw")
    );
}

/// What a tracking experiment refuses, each by its key.
#[test]
fn tracking_settings_are_checked() {
    let path = scenario_path("scenarios/beyond/moving-swarm.toml");
    let err = |sets: &[&str]| {
        let o: Vec<_> = sets.iter().map(|x| scenarios::Override::parse(x).unwrap()).collect();
        scenarios::load(&path, &o).unwrap_err().to_string()
    };
    let m = err(&["experiment.anchors=[0, 1]"]);
    assert!(m.contains("experiment.anchors") && m.contains("at least 3"), "{m}");
    let m = err(&["experiment.anchors=[0, 1, 4]"]);
    assert!(m.contains("experiment.anchors[2]") && m.contains("moves"), "{m}");
    let m = err(&["experiment.anchors=[0, 1, 1]"]);
    assert!(m.contains("experiment.anchors[2]") && m.contains("repeated"), "{m}");
    let m = err(&["experiment.tracker.accel_std_mps2=0.0"]);
    assert!(m.contains("experiment.tracker.accel_std_mps2"), "{m}");
    let m = err(&["experiment.methods=[\"catoa-online\"]"]);
    assert!(m.contains("experiment.methods[0]"), "{m}");
    let m = err(&["experiment.training_periods=0"]);
    assert!(m.contains("experiment.training_periods"), "{m}");
    let m = err(&["experiment.tracker.accel=1.0"]);
    assert!(m.contains("experiment.tracker") && m.contains("unknown field"), "{m}");
    let warm = scenario_path("scenarios/paper/warm-start.toml");
    let o = vec![scenarios::Override::parse("experiment.anchors=[0, 1, 2]").unwrap()];
    let m = scenarios::load(&warm, &o).unwrap_err().to_string();
    assert!(m.contains("experiment.anchors") && m.contains("tracking experiments only"), "{m}");
}

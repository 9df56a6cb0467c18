//! The tracking experiment (scenarios/beyond/moving-swarm.toml): robots that move, tracked by
//! each method's ranges through the swarm EKF, scored against the simulator's truth.

use crate::common::{load, scenario_path};

/// At reduced size (warm start at 150 periods per rectangle, 150 test periods): calibrated
/// ranges track the robots at least three times better than raw ones; the oracle's ranges
/// better still; catoa's σ is the most honest of the methods that have one (its mean NIS is
/// the lowest of raw, shalaby2023 and catoa); every period is tracked and scored. NEES
/// inside its χ² band is not asserted: no method but the oracle reaches it
/// (results/README.md, "Tracking").
#[test]
fn a_moving_swarm_is_tracked_far_better_with_calibrated_ranges() {
    let s = load("scenarios/beyond/moving-swarm.toml", &["periods=150", "experiment.warm_start_set=[\"periods=150\"]"]);
    let res = scenarios::experiment::run_experiment(&s, &scenario_path("scenarios/beyond"), |_| {}).unwrap();
    let track = |n: &str| res.tracks.iter().find(|t| t.summary.name == n).map(|t| &t.summary).unwrap();
    for t in &res.tracks {
        println!(
            "{}: position RMSE {:.4} m, mean NEES {:.1} (dof {}), mean NIS {:.2}",
            t.summary.name,
            t.summary.position_rmse_m,
            t.summary.consistency.mean_nees,
            t.summary.consistency.nees_dof,
            t.summary.consistency.mean_nis
        );
        assert_eq!(t.summary.consistency.periods, 150, "{}", t.summary.name);
        assert_eq!(t.summary.consistency.nees_dof, 16, "8 robots in 2-D");
        assert_eq!(t.points.len(), 150 * 8);
    }
    let rmse = |n: &str| track(n).position_rmse_m;
    assert!(rmse("catoa") < rmse("raw") / 3.0 && rmse("shalaby2023") < rmse("raw") / 3.0);
    assert!(rmse("oracle") < rmse("catoa"));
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

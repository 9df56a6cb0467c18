//! Feature sets beyond the paper's P_R and P_F as a model setting: a warm start trains on the
//! set its scenario names, the model records it, and every path that forms that model's inputs
//! (a cold start, `calibrate` and `apply` on a log, the nodes' own calibrators) forms them
//! under it.

use crate::common::{applied_rmse_m, arg, assert_refused, catoa, catoa_ok, load, los_robots, parse_str, scenario_path};
use calib::features::FeatureSet;

/// A model trained on `all` (six features per antenna) calibrates a log's nodes: the log's
/// features are formed under the model's set (24 per ToA, not the paper's 8), and the applied
/// offsets beat the raw ranges against the simulator's positions by the margin the paper's set
/// does in `logs::a_cold_start_on_a_log_finds_the_offsets_the_experiment_finds`.
#[test]
fn a_model_on_a_richer_set_calibrates_a_log_under_its_set() {
    let dir = crate::common::scratch_dir("feature-sets-log");
    let model = dir.join("model.json");
    let warm = scenario_path("scenarios/paper/warm-start.toml");
    let set = "experiment.model.features=\"all\"";
    let printed = catoa_ok(&["train", arg(&warm), "--set", "periods=100", "--set", set, "--out", arg(&model)]);
    assert!(printed.contains("features `all`: 24 per ToA"), "{printed}");
    let m = calib::model::TrainedModel::load(&model).unwrap();
    assert_eq!((m.feature_set(), m.dim()), (FeatureSet::All, 24));
    let names = &m.data.as_ref().unwrap().features;
    assert_eq!(names[4..8], ["rx_minus_fp_level_db[0]", "max_over_std_noise_db[0]", "P_R[1]", "P_F[1]"]);

    let run = dir.join("run");
    los_robots(&run, 40, &[]);
    let (trace, offsets) = (run.join("trace.csv"), dir.join("offsets.json"));
    catoa_ok(&["calibrate", arg(&model), "--log", arg(&trace), "--out", arg(&offsets)]);
    let (raw, cal) = applied_rmse_m(&model, &offsets, &run, &dir.join("ranges.csv"), &[]);
    assert!(cal < 0.6 * raw, "raw {raw} m, calibrated {cal} m");

    // The all-antenna cold start reads ζ for every antenna's stamp under the same set.
    let every = dir.join("offsets-antennas.json");
    let layout = "0.1,0.1 -0.1,0.1 -0.1,-0.1 0.1,-0.1";
    let printed =
        catoa_ok(&["calibrate", arg(&model), "--log", arg(&trace), "--out", arg(&every), "--antennas-m", layout]);
    assert!(printed.contains("every antenna: 168 difference rows"), "{printed}");

    // The nodes' own calibrators (the paper's Fig. 4) form their features under it too.
    let on_nodes = dir.join("on-nodes");
    los_robots(&on_nodes, 20, &["--model", arg(&model), "--offsets", arg(&offsets)]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(on_nodes.join("summary.json")).unwrap()).unwrap();
    let rmse = |m: &str| summary["ranging_rmse_m"][m].as_f64().unwrap();
    assert!(rmse("catoa") < 0.6 * rmse("raw"), "on the nodes: catoa {} vs raw {}", rmse("catoa"), rmse("raw"));
}

/// A cold start inherits its warm start's set (here through `warm_start_set`), and refuses a
/// set of its own, which it could not use.
#[test]
fn a_cold_start_forms_its_features_under_its_warm_starts_set() {
    let s = load(
        "scenarios/paper/cold-start.toml",
        &[
            "periods=100",
            "experiment.warm_start_set=[\"periods=100\", \"experiment.model.features=\\\"level-gap\\\"\"]",
            "experiment.methods=[\"raw\", \"shalaby2023\", \"catoa\", \"oracle\"]",
            "experiment.localization=false",
        ],
    );
    let res = scenarios::experiment::run_experiment(&s, &scenario_path("scenarios/paper"), |_| {}).unwrap();
    let rmse = |n: &str| res.methods.iter().find(|m| m.name == n).map(|m| m.stats.rmse).unwrap();
    let (raw, shalaby, cal) = (rmse("raw"), rmse("shalaby2023"), rmse("catoa"));
    println!("level-gap cold start: raw {raw:.4} shalaby2023 {shalaby:.4} catoa {cal:.4} oracle {:.4}", rmse("oracle"));
    assert!(cal < shalaby && shalaby < raw, "{cal} / {shalaby} / {raw}");

    let text = std::fs::read_to_string(scenario_path("scenarios/paper/cold-start.toml")).unwrap();
    let err = parse_str(&text, &["experiment.model.features=\"all\""]).unwrap_err().to_string();
    assert!(err.contains("experiment.model.features") && err.contains("warm start"), "{err}");
    // A name that is no set's is refused with the names.
    let text = std::fs::read_to_string(scenario_path("scenarios/paper/warm-start.toml")).unwrap();
    let err = parse_str(&text, &["experiment.model.features=\"everything\""]).unwrap_err().to_string();
    assert!(err.contains("everything") && err.contains("level-gap"), "{err}");
    let out = catoa().args(["train", "--log", "x.csv", "--positions", "y.csv", "--features", "best"]).output().unwrap();
    assert_refused(&out, "best");
}

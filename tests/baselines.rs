//! Calibration methods on simulated DW1000 data: the paper's warm-start geometry, 70/30 split.

use crate::common::load;
use calib::baselines::catoa::Catoa;
use calib::baselines::oracle::Oracle;
use calib::baselines::per_pair::PerPair;
use calib::baselines::raw::Raw;
use calib::baselines::shalaby2023::Shalaby2023;
use calib::baselines::{Calibration, PairMeasurement};
use calib::model::{ModelConfig, train_pairwise};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use scenarios::run_scenario;
use scenarios::simulate::oracle::TestMeanTruth;

/// Four rectangle sizes of the warm-start geometry, the same four nodes.
fn warm_start_measurements() -> Vec<PairMeasurement> {
    let mut all = Vec::new();
    for k in [2usize, 5, 8, 11] {
        let w = 1.1 * k as f64;
        let sets = [
            format!("nodes.placement.width_m={w}"),
            format!("nodes.placement.height_m={}", 0.75 * w),
            "periods=150".to_string(),
        ];
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let s = load("tests/scenarios/warm-start-raw.toml", &sets);
        let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
        all.extend(out.samples.iter().filter_map(|s| s.measurement()));
    }
    all
}

fn rmse(method: &dyn Calibration, test: &[PairMeasurement]) -> f64 {
    let errs: Vec<f64> =
        test.iter().filter_map(|m| method.correct(m).ok().map(|c| c.range_m - m.true_range_m)).collect();
    assert_eq!(errs.len(), test.len(), "{} skipped test pairs", method.name());
    calib::metrics::error_stats(&errs).rmse
}

/// The oracle removes each link's mean error over the test periods, leaving only the noise:
/// nothing that must learn from training data can beat it on average.
#[test]
fn oracle_beats_raw_per_pair_and_shalaby2023() {
    let mut data = warm_start_measurements();
    assert!(data.len() > 3000, "{} measurements", data.len());
    data.shuffle(&mut rand_chacha::ChaCha12Rng::seed_from_u64(70));
    let cut = data.len() * 7 / 10;
    let (train, test) = data.split_at(cut);

    let raw = Raw;
    let shalaby = Shalaby2023::fit(4, train).unwrap();
    let per_pair = PerPair::fit(train).unwrap();
    let oracle = Oracle { truth: TestMeanTruth::from_test(test) };
    let set = scenarios::experiment::pair_set(train, 4);
    let mut cfg = ModelConfig::default();
    (cfg.inducing_b, cfg.inducing_g) = (16, 8);
    (cfg.adam.max_iterations, cfg.adam.learning_rate) = (800, 0.02);
    let model = train_pairwise(&cfg, &set, |_| {}).unwrap();
    let catoa = Catoa { offsets_s: model.node_offsets_s.clone(), offsets_std_s: None, model };

    let r: Vec<(&str, f64)> = [&raw as &dyn Calibration, &shalaby, &per_pair, &catoa, &oracle]
        .iter()
        .map(|m| (m.name(), rmse(*m, test)))
        .collect();
    println!("warm start, {} train / {} test pairs: {r:?}", train.len(), test.len());
    let get = |name: &str| r.iter().find(|(n, _)| *n == name).map(|p| p.1).unwrap();
    let floor = get("oracle");
    for other in ["raw", "per-pair", "shalaby2023"] {
        assert!(floor < get(other), "oracle {floor} vs {other} {}", get(other));
    }
    // Calibration must help at all.
    assert!(get("shalaby2023") < get("raw") && get("catoa") < get("raw"));
}

/// Per-pair models need 2 parameters and training data for every one of the N(N−1)/2 pairs;
/// CATOA one offset per node beside a shared ζ whose size does not depend on N. CATOA's count
/// is the length of the parameter vector Adam updates (calib's
/// `baselines::catoa::tests::parameters_are_the_optimisers_vector`).
#[test]
fn per_pair_grows_as_n_squared_catoa_as_n() {
    let mut cfg = ModelConfig::default();
    (cfg.inducing_b, cfg.inducing_g) = (8, 4);
    cfg.adam.max_iterations = 5;
    let mut rows = Vec::new();
    for n in [4usize, 8, 16, 32] {
        // Two levels per pair: the least data a per-pair line can be fitted on.
        let mut train = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                for level in [-85.0, -75.0] {
                    train.push(PairMeasurement {
                        i,
                        j,
                        raw_range_m: 5.1 + 0.01 * ((i * 7 + j) % 5) as f64,
                        features_a: vec![level + (i % 3) as f64, 30.0],
                        features_c: vec![level + (j % 3) as f64, 30.0],
                        fp_power_a_dbm: level,
                        fp_power_c_dbm: level,
                        rx_level_a_dbm: level,
                        rx_level_c_dbm: level,
                        true_range_m: 5.0,
                    });
                }
            }
        }
        let per_pair = PerPair::fit(&train).unwrap();
        let model = train_pairwise(&cfg, &scenarios::experiment::pair_set(&train, n), |_| {}).unwrap();
        // calib's own tests check this count against the optimiser's vector.
        let catoa = Catoa { offsets_s: model.node_offsets_s.clone(), offsets_std_s: None, model };
        let fitted = catoa.parameters();
        rows.push((n, per_pair.parameters(), train.len(), fitted));
        assert_eq!(per_pair.parameters(), n * (n - 1));
        // A new node: per-pair has nothing for it, CATOA only needs its o.
        let new = PairMeasurement { i: 0, j: n, ..train[0].clone() };
        assert_eq!(per_pair.correct(&new), Err(calib::baselines::Skip::UnseenPair(0, n)));
    }
    println!("N, per-pair parameters, per-pair training pairs (minimum), CATOA parameters: {rows:?}");
    let catoa_growth: Vec<usize> = rows.windows(2).map(|w| w[1].3 - w[0].3).collect();
    assert_eq!(catoa_growth, [4, 8, 16], "CATOA grows by one parameter per node");
}

/// For moving links the oracle uses each frame's systematic truth; on static links it must
/// agree closely with the per-link test mean (the noise-free detection bias still varies
/// with the sub-tap phase, which the mean averages).
#[test]
fn per_frame_systematic_oracle_is_at_least_as_good_on_static_links() {
    let s = load(
        "tests/scenarios/warm-start-raw.toml",
        &["periods=100", "nodes.placement.width_m=6.6", "nodes.placement.height_m=4.95"],
    );
    let out = run_scenario(&s, scenarios::RunOptions::default()).unwrap();
    let test: Vec<PairMeasurement> = out.samples.iter().filter_map(|s| s.measurement()).collect();
    let per_frame = Oracle {
        truth: scenarios::simulate::oracle::SystematicTruth::from_run(&out.samples, &out.hardware, &out.world),
    };
    let mean = Oracle { truth: TestMeanTruth::from_test(&test) };
    let (a, b) = (rmse(&per_frame, &test), rmse(&mean, &test));
    println!("oracle per frame {a:.4} m, per-link mean {b:.4} m, raw {:.4} m", rmse(&Raw, &test));
    assert!(a <= b * 1.05, "{a} vs {b}");
    assert!(a < 0.5 * rmse(&Raw, &test));
}

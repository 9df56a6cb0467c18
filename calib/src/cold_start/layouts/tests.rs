use super::*;
use crate::cold_start::tests::true_zeta;
use crate::cold_start::{ColdStartResult, cold_start};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// The paper's first two layouts: the ring of the standard-error test (corners and edge
/// midpoints of a 12 m square) and its scattered second topology.
const RING: [[f64; 2]; 8] =
    [[0.0, 0.0], [6.0, 0.0], [12.0, 0.0], [12.0, 6.0], [12.0, 12.0], [6.0, 12.0], [0.0, 12.0], [0.0, 6.0]];
const SCATTERED: [[f64; 2]; 8] =
    [[1.0, 2.0], [9.0, 1.0], [16.0, 3.0], [4.0, 7.0], [11.0, 8.0], [2.0, 13.0], [9.0, 14.0], [15.0, 11.0]];

/// `periods` periods of every pair of a layout, ζ exact (`model`): the node at place k is
/// `nodes[k]`, with offset `o_true[nodes[k]]`; per pair a static bias N(0, `bias_m`) and
/// frame noise N(0, `noise_m`).
fn layout_data(
    model: &TrainedModel,
    places: &[[f64; 2]],
    nodes: &[usize],
    o_true: &[f64],
    (periods, bias_m, noise_m): (usize, f64, f64),
    rng: &mut rand_chacha::ChaCha12Rng,
) -> Vec<ColdMeasurement> {
    let n = places.len();
    let normal = |rng: &mut rand_chacha::ChaCha12Rng| Distribution::<f64>::sample(&StandardNormal, rng);
    let bias: Vec<f64> = (0..n * n).map(|_| bias_m * normal(rng)).collect();
    let mut data = Vec::new();
    for _ in 0..periods {
        for i in 0..n {
            for j in i + 1..n {
                let d = ((places[i][0] - places[j][0]).powi(2) + (places[i][1] - places[j][1]).powi(2)).sqrt();
                let f = vec![-60.0 - 20.0 * d.log10(), 35.0];
                let z = model.predict(std::slice::from_ref(&f)).unwrap()[0];
                let range = d + bias[i * n + j] + noise_m * normal(rng);
                data.push(ColdMeasurement {
                    i,
                    j,
                    tof_s: range / SPEED + z.mean_s + 0.5 * (o_true[nodes[i]] + o_true[nodes[j]]),
                    features_a: f.clone(),
                    features_c: f,
                    level_gap_db: Some(1.0),
                    second_c: None,
                });
            }
        }
    }
    data
}

const SPEED: f64 = crate::SPEED_OF_LIGHT_MPS;

fn o_true() -> Vec<f64> {
    (0..8).map(|k| (k as f64 - 3.5) * 0.3e-9).collect()
}

/// The second layout's places hold the nodes in another order.
const SHUFFLED: [usize; 8] = [5, 2, 7, 0, 3, 6, 1, 4];

/// Noiseless ranges in two layouts, the second with the nodes shuffled: every o comes back
/// exactly, and every place's position up to its layout's rigid motion.
#[test]
fn layouts_recover_exact_offsets_and_positions_from_noiseless_data() {
    let model = true_zeta();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(1);
    let o = o_true();
    let identity: Vec<usize> = (0..8).collect();
    let a = layout_data(&model, &RING, &identity, &o, (2, 0.0, 0.0), &mut rng);
    let b = layout_data(&model, &SCATTERED, &SHUFFLED, &o, (2, 0.0, 0.0), &mut rng);
    let layouts =
        [LayoutMeasurements { nodes: &identity, data: &a }, LayoutMeasurements { nodes: &SHUFFLED, data: &b }];
    let res = cold_start_layouts(&model, 8, &layouts, &ColdStartConfig::eq9()).unwrap();
    for (k, (e, t)) in res.offsets_s.iter().zip(&o).enumerate() {
        assert!(((e - t) * SPEED).abs() < 1e-6, "node {k}: {e:e} against {t:e}");
    }
    for (l, places) in [RING, SCATTERED].iter().enumerate() {
        for i in 0..8 {
            for j in i + 1..8 {
                let d = |p: &[f64], q: &[f64]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
                let fitted = d(&res.positions_m[l][i], &res.positions_m[l][j]);
                assert!((fitted - d(&places[i], &places[j])).abs() < 1e-6, "layout {l}, {i}–{j}");
            }
        }
        assert_eq!(res.links[l].len(), 28);
    }
    assert!(res.converged);
}

/// Monte Carlo, 150 draws of per-link static biases N(0, 3 cm) and 1 mm of frame noise, 5
/// periods per layout: the ring's corner nodes, weak alone (offset_standard_errors_match…),
/// are pinned by the second layout, where they stand elsewhere. The joint o errors are below
/// both layouts' own, node by node, and the joint standard errors match their spread.
#[test]
fn two_layouts_pin_the_offsets_better_than_either_alone() {
    let model = true_zeta();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(9);
    let o = o_true();
    let identity: Vec<usize> = (0..8).collect();
    let draws = 150;
    let cfg = ColdStartConfig::default();
    let (mut joint2, mut ring2, mut scattered2, mut predicted) =
        (vec![0.0; 8], vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]);
    for _ in 0..draws {
        let a = layout_data(&model, &RING, &identity, &o, (5, 0.03, 0.001), &mut rng);
        let b = layout_data(&model, &SCATTERED, &SHUFFLED, &o, (5, 0.03, 0.001), &mut rng);
        let layouts =
            [LayoutMeasurements { nodes: &identity, data: &a }, LayoutMeasurements { nodes: &SHUFFLED, data: &b }];
        let res = cold_start_layouts(&model, 8, &layouts, &cfg).unwrap();
        let alone_a: ColdStartResult = cold_start(&model, 8, &a, &cfg).unwrap();
        let alone_b = cold_start(&model, 8, &b, &cfg).unwrap();
        let std = res.offsets_std_s.unwrap();
        for n in 0..8 {
            joint2[n] += (res.offsets_s[n] - o[n]).powi(2);
            ring2[n] += (alone_a.offsets_s[n] - o[n]).powi(2);
            // Layout b's place k holds node SHUFFLED[k].
            let k = SHUFFLED.iter().position(|&m| m == n).unwrap();
            scattered2[n] += (alone_b.offsets_s[k] - o[n]).powi(2);
            predicted[n] += std[n] / draws as f64;
        }
    }
    let rms = |v: &[f64]| v.iter().map(|e| (e / draws as f64).sqrt() * 1e9).collect::<Vec<_>>();
    let (joint, ring, scattered) = (rms(&joint2), rms(&ring2), rms(&scattered2));
    println!("o error rms (ns): joint {joint:.3?}\n ring alone {ring:.3?}\n scattered alone {scattered:.3?}");
    println!("joint predicted (ns): {:.3?}", predicted.iter().map(|p| p * 1e9).collect::<Vec<_>>());
    for n in 0..8 {
        assert!(joint[n] < ring[n] && joint[n] < scattered[n], "node {n}: {} {} {}", joint[n], ring[n], scattered[n]);
        let ratio = joint[n] / (predicted[n] * 1e9);
        assert!((0.75..1.33).contains(&ratio), "node {n}: empirical / predicted {ratio}");
    }
}

#[test]
fn layouts_that_cannot_be_fitted_are_refused_by_name() {
    let model = true_zeta();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(2);
    let o = o_true();
    let identity: Vec<usize> = (0..8).collect();
    let a = layout_data(&model, &RING, &identity, &o, (1, 0.0, 0.001), &mut rng);
    let cfg = ColdStartConfig::default();
    let fit = |layouts: &[LayoutMeasurements]| cold_start_layouts(&model, 8, layouts, &cfg).map(|_| ());
    assert_eq!(fit(&[]), Err(ColdStartError::NoLayouts));
    let twice = [0, 1, 2, 3, 4, 5, 6, 6];
    let m = fit(&[LayoutMeasurements { nodes: &twice, data: &a }]).unwrap_err().to_string();
    assert!(m.contains("layout 0") && m.contains("node 6 twice"), "{m}");
    let beyond = [0, 1, 2, 3, 4, 5, 6, 8];
    let m = fit(&[LayoutMeasurements { nodes: &beyond, data: &a }]).unwrap_err().to_string();
    assert!(m.contains("layout 0") && m.contains("node 8 is not below 8"), "{m}");
    // Six places of the ring: 15 pairs for 15 unknowns, refused as a cold start alone is.
    let six: Vec<ColdMeasurement> = a.iter().filter(|d| d.i < 6 && d.j < 6).cloned().collect();
    let first = [0, 1, 2, 3, 4, 5];
    let err =
        fit(&[LayoutMeasurements { nodes: &identity, data: &a }, LayoutMeasurements { nodes: &first, data: &six }])
            .unwrap_err();
    assert!(
        matches!(&err, ColdStartError::Layout { layout: 1, source } if matches!(**source, ColdStartError::Underdetermined { .. })),
        "{err}"
    );
    // Nodes 6 and 7 stand in no layout.
    assert_eq!(fit(&[LayoutMeasurements { nodes: &first, data: &six }]), Err(ColdStartError::Unobserved(6)));
    // A measurement beyond its layout's places names the layout.
    let m = fit(&[LayoutMeasurements { nodes: &identity, data: &a }, LayoutMeasurements { nodes: &first, data: &a }])
        .unwrap_err()
        .to_string();
    assert!(m.starts_with("layout 1: measurement"), "{m}");
}

use super::fit::{PairTable, Prior, Sites, residuals};
use super::*;
use faer::Mat;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

fn prepared(nodes: usize, seed: u64) -> (PairTable, Vec<f64>, Vec<f64>) {
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(seed);
    let mut t = PairTable {
        i: Vec::new(),
        j: Vec::new(),
        count: Vec::new(),
        target_m: Vec::new(),
        raw_m: Vec::new(),
        sigma_m: Vec::new(),
        se_sigma_m: Vec::new(),
        zeta_var_m2: Vec::new(),
        gap_db: Vec::new(),
        flagged: Vec::new(),
    };
    for i in 0..nodes {
        for j in i + 1..nodes {
            t.i.push(i);
            t.j.push(j);
            t.count.push(1);
            let target = rng.random_range(2.0..9.0);
            t.target_m.push(target);
            t.raw_m.push(target);
            t.sigma_m.push(rng.random_range(0.02..0.1));
            t.se_sigma_m.push(t.sigma_m[t.sigma_m.len() - 1]);
            t.zeta_var_m2.push(t.sigma_m[t.sigma_m.len() - 1].powi(2));
            t.gap_db.push(None);
            t.flagged.push(false);
        }
    }
    let weights = (0..t.len()).map(|_| rng.random_range(0.1..1.0)).collect();
    let x: Vec<f64> = (0..nodes * 4).map(|_| rng.random_range(-4.0..4.0)).collect();
    (t, weights, x)
}

/// Also over two layouts of the same five nodes (ten sites, the second layout's nodes in
/// another order), where each o column gathers the pairs of both.
#[test]
fn jacobian_and_gradient_match_finite_differences() {
    for (dim, layouts) in [(2usize, 1usize), (3, 1), (2, 2)] {
        let nodes = 5;
        let (mut p, w, mut x) = prepared(nodes, dim as u64);
        let sites = if layouts == 1 {
            Sites::single(nodes)
        } else {
            let again = p.i.len();
            let (i, j) = (p.i.clone(), p.j.clone());
            p.i.extend(i.iter().map(|i| i + nodes));
            p.j.extend(j.iter().map(|j| j + nodes));
            for v in [&mut p.target_m, &mut p.raw_m, &mut p.sigma_m] {
                let first = v.clone();
                v.extend(first.iter().map(|t| 1.1 * t));
            }
            p.count.extend(vec![1; again]);
            p.gap_db.extend(vec![None; again]);
            p.flagged.extend(vec![false; again]);
            Sites { node: vec![0, 1, 2, 3, 4, 3, 0, 4, 1, 2], nodes, layouts: 2 }
        };
        let w: Vec<f64> = w.iter().cycle().take(p.len()).copied().collect();
        x.truncate(sites.len() * dim);
        x.extend((0..nodes).map(|n| 0.1 * n as f64 - 0.2));
        let prior = Some(Prior { mean_m: 0.3, sigma_m: 0.7 });
        let mut jac = Mat::<f64>::zeros(p.len() + nodes, x.len());
        let r = residuals(&p, &w, prior, &x, &sites, dim, Some(&mut jac));
        let f = |x: &[f64]| 0.5 * residuals(&p, &w, prior, x, &sites, dim, None).iter().map(|v| v * v).sum::<f64>();
        for c in 0..x.len() {
            let h = 1e-6;
            let (mut up, mut dn) = (x.clone(), x.clone());
            up[c] += h;
            dn[c] -= h;
            let (ru, rd) =
                (residuals(&p, &w, prior, &up, &sites, dim, None), residuals(&p, &w, prior, &dn, &sites, dim, None));
            for k in 0..r.len() {
                let fd = (ru[k] - rd[k]) / (2.0 * h);
                assert!(
                    (jac[(k, c)] - fd).abs() < 1e-5 * fd.abs().max(1.0),
                    "dim {dim} J[{k},{c}] {} vs {fd}",
                    jac[(k, c)]
                );
            }
            let grad: f64 = (0..r.len()).map(|k| jac[(k, c)] * r[k]).sum();
            let fd = (f(&up) - f(&dn)) / (2.0 * h);
            assert!((grad - fd).abs() < 1e-5 * fd.abs().max(1.0), "dim {dim} ∂F/∂x[{c}] {grad} vs {fd}");
        }
    }
}

#[test]
fn mds_reproduces_the_distances_of_a_known_layout() {
    let pts = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0], [2.0, 5.0]];
    let d = |a: &[f64], b: &[f64]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    let pairs: Vec<(usize, usize, f64)> =
        (0..5).flat_map(|i| (i + 1..5).map(move |j| (i, j))).map(|(i, j)| (i, j, d(&pts[i], &pts[j]))).collect();
    let x = classical_mds(5, &pairs, 2);
    for &(i, j, dij) in &pairs {
        assert!((d(&x[i], &x[j]) - dij).abs() < 1e-9, "{i}-{j}");
    }
}

/// A converged ζ with a bias of ±6 cm over the levels and 3 mm of ToA noise.
pub(super) fn true_zeta() -> TrainedModel {
    use crate::model::{AdamConfig, ModelConfig, ToaSet, train_toa};
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(4);
    let features: Vec<Vec<f64>> =
        (0..600).map(|_| vec![rng.random_range(-95.0..-60.0), rng.random_range(25.0..45.0)]).collect();
    let error_s = features
        .iter()
        .map(|x| (0.2 * (x[0] / 5.0).sin() + 0.01 * Distribution::<f64>::sample(&StandardNormal, &mut rng)) * 1e-9)
        .collect();
    let cfg = ModelConfig {
        inducing_b: 12,
        inducing_g: 6,
        adam: AdamConfig { max_iterations: 1500, learning_rate: 0.02, ..AdamConfig::default() },
        ..ModelConfig::default()
    };
    train_toa(&cfg, &ToaSet { features, error_s, node: vec![0; 600], nodes: 1 }, |_| {}).unwrap()
}

/// 8 new nodes in a 12 m square, ζ known (the model that generates the data), 10 periods
/// of SM-NR ToFs: the offsets come back to within 1 cm (c · o). The o's trade against the
/// geometry (a node at the edge can move outwards instead of growing its o): for this
/// layout the worst error is ≈ 2.4 × the ToA noise at 10 periods, so the 1 cm holds for a
/// ζ whose remaining noise is ≤ 4 mm (here 3 mm; 1 cm of noise gives 2.4 cm).
#[test]
fn cold_start_recovers_offsets_of_eight_nodes_from_ten_periods() {
    let model = true_zeta();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(21);
    let nodes = 8;
    let side = 12.0;
    let pos: Vec<[f64; 2]> = (0..nodes).map(|_| [rng.random_range(0.0..side), rng.random_range(0.0..side)]).collect();
    let o_true: Vec<f64> =
        (0..nodes).map(|_| 0.5e-9 * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
    let mut data = Vec::new();
    for _period in 0..10 {
        for i in 0..nodes {
            for j in i + 1..nodes {
                let d = ((pos[i][0] - pos[j][0]).powi(2) + (pos[i][1] - pos[j][1]).powi(2)).sqrt();
                let feat = |rng: &mut rand_chacha::ChaCha12Rng| {
                    vec![-60.0 - 20.0 * d.log10() + rng.random_range(-1.0..1.0), 35.0 + rng.random_range(-2.0..2.0)]
                };
                let (fa, fc) = (feat(&mut rng), feat(&mut rng));
                let z = model.predict(&[fa.clone(), fc.clone()]).unwrap();
                let draw = |p: &crate::model::ZetaPrediction, rng: &mut rand_chacha::ChaCha12Rng| {
                    let n: f64 = StandardNormal.sample(rng);
                    p.mean_s + n * p.var_s2.sqrt()
                };
                let wa = draw(&z[0], &mut rng) + o_true[i];
                let wc = draw(&z[1], &mut rng) + o_true[j];
                data.push(ColdMeasurement {
                    i,
                    j,
                    tof_s: d / SPEED_OF_LIGHT_MPS + 0.5 * (wa + wc),
                    features_a: fa,
                    features_c: fc,
                    level_gap_db: None,
                    second_c: None,
                });
            }
        }
    }
    let res = cold_start(&model, nodes, &data, &ColdStartConfig::default()).unwrap();
    let worst =
        res.offsets_s.iter().zip(&o_true).map(|(e, t)| ((e - t) * SPEED_OF_LIGHT_MPS).abs()).fold(0.0, f64::max);
    let z = model.predict(&[data[0].features_a.clone()]).unwrap();
    println!("ζ noise sd at a typical input: {:.4} m", z[0].var_s2.sqrt() * SPEED_OF_LIGHT_MPS);
    println!(
        "cold start: worst offset error {:.4} m after {} LM iterations (converged {})",
        worst, res.iterations, res.converged
    );
    assert!(worst <= 0.01, "worst c·o error {worst} m");
    assert!(res.converged);
}

/// The o standard errors against Monte Carlo: a ring of 8 nodes on a 12 m square (corners
/// and edge midpoints), each link with its own static bias N(0, 3 cm) and 1 mm of frame
/// noise, 300 draws. The empirical spread of each o about its truth matches the predicted
/// standard error, and the corners' o is several times less certain than the midpoints'
/// (a corner sees every other node within 90°: moving it outwards mimics a larger o).
#[test]
fn offset_standard_errors_match_monte_carlo_and_show_the_corner_weakness() {
    standard_errors_against_monte_carlo(&ColdStartConfig::default(), 0.03);
}

/// Weighed by ζ's σ alone, the link term still in the standard errors (the sandwich) and the
/// robust loss's scale: the same check holds.
#[test]
fn standard_errors_hold_with_the_link_term_out_of_the_weights() {
    standard_errors_against_monte_carlo(
        &ColdStartConfig { link_in_weights: false, ..ColdStartConfig::default() },
        0.03,
    );
}

/// The link term estimated from the residuals: links whose own biases have σ = 8 cm (more
/// than the fixed 3 cm) and none at all. Its mean square over the draws is the true σ²
/// (within the spread of a 7-degree-of-freedom estimate, 300 draws: ±10 %), and the
/// standard errors that carry it still match the Monte Carlo.
#[test]
fn the_link_term_estimated_from_residuals_recovers_the_links_own_bias() {
    let cfg = ColdStartConfig { estimate_link_sigma: true, ..ColdStartConfig::default() };
    let l2 = standard_errors_against_monte_carlo(&cfg, 0.08);
    println!("link σ estimated {:.4} m (true 0.08)", l2.sqrt());
    assert!((0.9..1.1).contains(&(l2.sqrt() / 0.08)), "estimated link σ {:.4} m against 0.08", l2.sqrt());
    let l2 = standard_errors_against_monte_carlo(&cfg, 0.0);
    println!("link σ estimated {:.4} m (true 0)", l2.sqrt());
    assert!(l2.sqrt() < 0.01, "estimated link σ {:.4} m against none", l2.sqrt());
}

/// Monte Carlo of the offsets' errors against their standard errors, links biased by
/// N(0, bias_sigma_m²); returns the mean square of the fitted link term, m².
fn standard_errors_against_monte_carlo(cfg: &ColdStartConfig, bias_sigma_m: f64) -> f64 {
    let model = true_zeta();
    let nodes = 8;
    let pos: [[f64; 2]; 8] =
        [[0.0, 0.0], [6.0, 0.0], [12.0, 0.0], [12.0, 6.0], [12.0, 12.0], [6.0, 12.0], [0.0, 12.0], [0.0, 6.0]];
    let o_true: Vec<f64> = (0..nodes).map(|k| (k as f64 - 3.5) * 0.3e-9).collect();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(5);
    let draws = 300;
    let (mut err2, mut predicted) = (vec![0.0; nodes], vec![0.0; nodes]);
    let mut link2 = 0.0;
    for _ in 0..draws {
        let mut data = Vec::new();
        let bias: Vec<f64> =
            (0..nodes * nodes).map(|_| bias_sigma_m * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
        for _period in 0..5 {
            for i in 0..nodes {
                for j in i + 1..nodes {
                    let d: f64 = ((pos[i][0] - pos[j][0]).powi(2) + (pos[i][1] - pos[j][1]).powi(2)).sqrt();
                    let f = vec![-60.0 - 20.0 * d.log10(), 35.0];
                    let z = model.predict(std::slice::from_ref(&f)).unwrap()[0];
                    let noise: f64 = 0.001 * Distribution::<f64>::sample(&StandardNormal, &mut rng);
                    let range = d + bias[i * nodes + j] + noise;
                    data.push(ColdMeasurement {
                        i,
                        j,
                        tof_s: range / SPEED_OF_LIGHT_MPS + z.mean_s + 0.5 * (o_true[i] + o_true[j]),
                        features_a: f.clone(),
                        features_c: f,
                        level_gap_db: None,
                        second_c: None,
                    });
                }
            }
        }
        let res = cold_start(&model, nodes, &data, cfg).unwrap();
        link2 += res.link_sigma_m.powi(2) / draws as f64;
        let std = res.offsets_std_s.unwrap();
        for k in 0..nodes {
            err2[k] += (res.offsets_s[k] - o_true[k]).powi(2);
            predicted[k] += std[k];
        }
    }
    let empirical: Vec<f64> = err2.iter().map(|e| (e / draws as f64).sqrt()).collect();
    let predicted: Vec<f64> = predicted.iter().map(|p| p / draws as f64).collect();
    println!("o error sd (ns): empirical {:?}", empirical.iter().map(|v| v * 1e9).collect::<Vec<_>>());
    println!("o error sd (ns): predicted {:?}", predicted.iter().map(|v| v * 1e9).collect::<Vec<_>>());
    for k in 0..nodes {
        let ratio = empirical[k] / predicted[k];
        // 300 draws: the sd of an sd estimate is ~4 %; the s² of 7 degrees of freedom is
        // unbiased but its square root is ~4 % low on average.
        assert!((0.8..1.25).contains(&ratio), "node {k}: empirical/predicted {ratio}");
    }
    let corners = (empirical[0] + empirical[2] + empirical[4] + empirical[6]) / 4.0;
    let edges = (empirical[1] + empirical[3] + empirical[5] + empirical[7]) / 4.0;
    assert!(corners > 2.5 * edges, "corners {corners:e} vs edges {edges:e}");
    link2
}

#[test]
fn bad_inputs_are_refused() {
    let model = crate::calibrator::tests::small_model();
    let m = ColdMeasurement {
        i: 0,
        j: 1,
        tof_s: 1e-8,
        features_a: vec![-70.0, 30.0],
        features_c: vec![-70.0, 30.0],
        level_gap_db: None,
        second_c: None,
    };
    assert_eq!(
        cold_start(&model, 3, std::slice::from_ref(&m), &ColdStartConfig::default()).unwrap_err(),
        ColdStartError::Nodes(3)
    );
    assert_eq!(
        cold_start(&model, 4, std::slice::from_ref(&m), &ColdStartConfig::default()).unwrap_err(),
        ColdStartError::Unobserved(2)
    );
    let bad = ColdMeasurement { j: 0, ..m };
    assert!(matches!(
        cold_start(&model, 4, &[bad], &ColdStartConfig::default()),
        Err(ColdStartError::Measurement { index: 0, .. })
    ));
}

/// Regression: 6 nodes in 2-D gave −38 ns offsets with a 3 cm fit (15 pairs, 15 unknowns).
#[test]
fn too_few_pairs_for_positions_and_offsets_are_refused() {
    let model = crate::calibrator::tests::small_model();
    let all = |n: usize| -> Vec<ColdMeasurement> {
        (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
            .map(|(i, j)| ColdMeasurement {
                i,
                j,
                tof_s: 1e-8 * (1 + i + j) as f64,
                features_a: vec![-70.0, 30.0],
                features_c: vec![-70.0, 30.0],
                level_gap_db: None,
                second_c: None,
            })
            .collect()
    };
    // 2-D: 3n − 3 unknowns against n(n − 1)/2 pairs; 3-D: 4n − 6.
    for (nodes, dim, unknowns) in [(6, 2, 15), (7, 3, 22)] {
        let cfg = ColdStartConfig { dim: Dimension::fixed(dim).unwrap(), ..ColdStartConfig::default() };
        assert_eq!(
            cold_start(&model, nodes, &all(nodes), &cfg).unwrap_err(),
            ColdStartError::Underdetermined { pairs: nodes * (nodes - 1) / 2, unknowns, nodes, dim }
        );
    }
    for (nodes, dim) in [(7, 2), (8, 3)] {
        let cfg = ColdStartConfig { dim: Dimension::fixed(dim).unwrap(), ..ColdStartConfig::default() };
        assert!(!matches!(cold_start(&model, nodes, &all(nodes), &cfg), Err(ColdStartError::Underdetermined { .. })));
    }
}

/// Periods of SM-NR ToFs of 8 nodes on the ring of the standard-error test, ζ exact: per
/// pair a static bias N(0, `bias_m`) and frame noise N(0, `noise_m`); `o_true` in s.
fn ring_periods(periods: usize, bias_m: f64, noise_m: f64, seed: u64) -> (Vec<Vec<ColdMeasurement>>, Vec<f64>) {
    let model = true_zeta();
    let nodes = 8;
    let pos: [[f64; 2]; 8] =
        [[0.0, 0.0], [6.0, 0.0], [12.0, 0.0], [12.0, 6.0], [12.0, 12.0], [6.0, 12.0], [0.0, 12.0], [0.0, 6.0]];
    let o_true: Vec<f64> = (0..nodes).map(|k| (k as f64 - 3.5) * 0.3e-9).collect();
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(seed);
    let bias: Vec<f64> =
        (0..nodes * nodes).map(|_| bias_m * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect();
    let mut out = Vec::new();
    for _ in 0..periods {
        let mut period = Vec::new();
        for i in 0..nodes {
            for j in i + 1..nodes {
                let d: f64 = ((pos[i][0] - pos[j][0]).powi(2) + (pos[i][1] - pos[j][1]).powi(2)).sqrt();
                let f = vec![-60.0 - 20.0 * d.log10(), 35.0];
                let z = model.predict(std::slice::from_ref(&f)).unwrap()[0];
                let noise: f64 = noise_m * Distribution::<f64>::sample(&StandardNormal, &mut rng);
                period.push(ColdMeasurement {
                    i,
                    j,
                    tof_s: (d + bias[i * nodes + j] + noise) / SPEED_OF_LIGHT_MPS
                        + z.mean_s
                        + 0.5 * (o_true[i] + o_true[j]),
                    features_a: f.clone(),
                    features_c: f,
                    level_gap_db: Some(1.0),
                    second_c: None,
                });
            }
        }
        out.push(period);
    }
    (out, o_true)
}

/// The recursive o against the batch o on the same periods: after each period the online
/// estimate is the batch cold start of every period so far (the first bit for bit: the same
/// table from the same start; the later ones from the previous solution, to the solver's
/// tolerance), standard errors included.
#[test]
fn online_refinement_equals_the_batch_fit_of_the_same_periods() {
    let model = true_zeta();
    let (periods, _) = ring_periods(12, 0.03, 0.01, 8);
    let cfg = ColdStartConfig::default();
    let mut online = OnlineColdStart::new(&model, 8, cfg.clone()).unwrap();
    let mut so_far = Vec::new();
    for (k, period) in periods.iter().enumerate() {
        online.update(period).unwrap();
        so_far.extend(period.iter().cloned());
        let (o, b) = (online.estimate().unwrap(), cold_start(&model, 8, &so_far, &cfg).unwrap());
        assert_eq!((online.periods(), online.measurements()), (k + 1, so_far.len()));
        if k == 0 {
            assert_eq!(o.offsets_s, b.offsets_s, "the first estimate is the batch fit");
        }
        for n in 0..8 {
            let (so, sb) = (o.offsets_std_s.as_ref().unwrap()[n], b.offsets_std_s.as_ref().unwrap()[n]);
            assert!(
                (o.offsets_s[n] - b.offsets_s[n]).abs() < 1e-15,
                "period {k} node {n}: {:e}",
                o.offsets_s[n] - b.offsets_s[n]
            );
            assert!((so - sb).abs() < 1e-6 * sb, "period {k} node {n}: σ {so:e} vs {sb:e}");
        }
        assert_eq!(o.links.len(), b.links.len());
        assert!(o.residuals.is_empty() && !b.residuals.is_empty());
    }
}

/// Without noise or link biases, eq. (9) as printed recovers every o exactly from the online
/// sums, however many periods they pool.
#[test]
fn online_refinement_recovers_exact_offsets_from_noiseless_data() {
    let model = true_zeta();
    let (periods, o_true) = ring_periods(5, 0.0, 0.0, 9);
    let mut online = OnlineColdStart::new(&model, 8, ColdStartConfig::eq9()).unwrap();
    for period in &periods {
        online.update(period).unwrap();
        let fit = online.estimate().unwrap();
        for (e, t) in fit.offsets_s.iter().zip(&o_true) {
            assert!(((e - t) * SPEED_OF_LIGHT_MPS).abs() < 1e-6, "c·o error {} m", (e - t) * SPEED_OF_LIGHT_MPS);
        }
    }
}

#[test]
fn online_refinement_refuses_what_the_batch_fit_refuses() {
    let model = true_zeta();
    assert_eq!(OnlineColdStart::new(&model, 3, ColdStartConfig::default()).err(), Some(ColdStartError::Nodes(3)));
    let mut online = OnlineColdStart::new(&model, 8, ColdStartConfig::default()).unwrap();
    let (periods, _) = ring_periods(1, 0.0, 0.0, 1);
    // Node 7 not yet heard from.
    let partial: Vec<ColdMeasurement> = periods[0].iter().filter(|m| m.j != 7).cloned().collect();
    online.update(&partial).unwrap();
    assert_eq!(online.estimate().unwrap_err(), ColdStartError::Unobserved(7));
    let bad = ColdMeasurement { tof_s: f64::NAN, ..periods[0][0].clone() };
    assert!(matches!(online.update(&[bad]), Err(ColdStartError::Measurement { index: 0, .. })));
    assert_eq!(online.periods(), 1, "a refused period adds nothing");
}

/// Each ablation takes away its one part and keeps the rest; all four are eq. 9 as printed.
#[test]
fn each_ablation_removes_one_part_and_all_four_are_eq9() {
    let robust = ColdStartConfig { dim: Dimension::Three, ..ColdStartConfig::default() };
    let changed = |c: &ColdStartConfig| {
        let mut f = Vec::new();
        if c.offset_prior_scale != robust.offset_prior_scale {
            f.push("prior");
        }
        if c.nlos_gap_db != robust.nlos_gap_db {
            f.push("screen");
        }
        if c.loss != robust.loss {
            f.push("loss");
        }
        if c.link_sigma_m != robust.link_sigma_m {
            f.push("link");
        }
        f
    };
    let each: Vec<Vec<&str>> = Ablation::ALL.iter().map(|a| changed(&a.apply(&robust))).collect();
    assert_eq!(each, [vec!["prior"], vec!["screen"], vec!["loss"], vec!["link"]]);
    let all = Ablation::ALL.iter().fold(ColdStartConfig::default(), |c, a| a.apply(&c));
    assert_eq!(all, ColdStartConfig::eq9());
    assert_eq!(Ablation::NoLinkTerm.apply(&robust).dim, Dimension::Three, "the rest is kept");
}

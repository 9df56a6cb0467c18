use super::*;
use crate::cold_start::tests::true_zeta;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// The paper's four antennas on a 20 cm square, antenna 0 the reference.
fn square() -> AntennaLayout {
    AntennaLayout { antennas_m: vec![[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]], reference: 0 }
}

/// A scene's truth: reference-antenna positions, headings, every antenna's o (s).
struct Truth {
    pos: Vec<[f64; 2]>,
    heading: Vec<f64>,
    o: Vec<Vec<f64>>,
}

fn truth(seed: u64) -> Truth {
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(seed);
    let pos =
        vec![[0.0, 0.0], [6.0, 0.0], [12.0, 0.0], [12.0, 6.0], [12.0, 12.0], [6.0, 12.0], [0.0, 12.0], [0.0, 6.0]];
    let n = pos.len();
    let heading = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
    let o = (0..n)
        .map(|_| (0..4).map(|_| 1.2e-9 * Distribution::<f64>::sample(&StandardNormal, &mut rng)).collect())
        .collect();
    Truth { pos, heading, o }
}

/// The world position of node n's antenna a.
fn antenna_at(t: &Truth, layout: &AntennaLayout, n: usize, a: usize) -> [f64; 2] {
    let u = layout_offsets(layout)[a];
    let (s, c) = t.heading[n].sin_cos();
    [t.pos[n][0] + c * u[0] - s * u[1], t.pos[n][1] + s * u[0] + c * u[1]]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// `periods` of SM-NR pair ToFs and antenna differences from `t`, ζ the model that generated
/// them, with `noise_m` of noise on every reference-antenna stamp and `other_noise_m` on the
/// others (0: noiseless).
fn scene(
    model: &TrainedModel,
    t: &Truth,
    periods: usize,
    noise_m: f64,
    other_noise_m: f64,
    seed: u64,
) -> (Vec<ColdMeasurement>, Vec<AntennaDifference>) {
    let layout = square();
    let n = t.pos.len();
    let c = SPEED_OF_LIGHT_MPS;
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(seed);
    // One stamp of node rx's antenna a, of the frame node tx sent: its features and error, s.
    let stamp = |rx: usize, tx: usize, a: usize, rng: &mut rand_chacha::ChaCha12Rng| {
        let d = dist(antenna_at(t, &layout, rx, a), t.pos[tx]);
        let f = vec![-60.0 - 20.0 * d.log10() + rng.random_range(-1.0..1.0), 35.0 + rng.random_range(-2.0..2.0)];
        let z = model.predict(std::slice::from_ref(&f)).unwrap()[0];
        let sd = if a == layout.reference { noise_m } else { other_noise_m };
        let noise: f64 = sd * Distribution::<f64>::sample(&StandardNormal, rng);
        (f, d / c + z.mean_s + t.o[rx][a] + noise / c)
    };
    let (mut pairs, mut diffs) = (Vec::new(), Vec::new());
    for _ in 0..periods {
        // Node rx's arrival time of tx's frame on every antenna (one clock: the reference
        // antenna's stamp and the others' differ by geometry, ζ and Δ alone).
        let mut heard = vec![vec![Vec::new(); n]; n];
        for rx in 0..n {
            for tx in (0..n).filter(|&tx| tx != rx) {
                heard[rx][tx] = (0..4).map(|a| stamp(rx, tx, a, &mut rng)).collect();
            }
        }
        for i in 0..n {
            for j in i + 1..n {
                let (a, cc) = (&heard[i][j][0], &heard[j][i][0]);
                pairs.push(ColdMeasurement {
                    i,
                    j,
                    tof_s: 0.5 * (a.1 + cc.1),
                    features_a: a.0.clone(),
                    features_c: cc.0.clone(),
                    level_gap_db: None,
                    second_c: None,
                });
            }
        }
        for rx in 0..n {
            for tx in (0..n).filter(|&tx| tx != rx) {
                for a in 1..4 {
                    let (r, s) = (&heard[rx][tx][0], &heard[rx][tx][a]);
                    diffs.push(AntennaDifference {
                        rx,
                        tx,
                        antenna: a,
                        stamp_difference_s: s.1 - r.1,
                        features_antenna: s.0.clone(),
                        features_reference: r.0.clone(),
                    });
                }
            }
        }
    }
    (pairs, diffs)
}

/// ML, no link term: what noiseless data should give back exactly.
fn exact_cfg() -> ColdStartConfig {
    ColdStartConfig { link_sigma_m: 0.0, offset_prior_scale: None, ..ColdStartConfig::default() }
}

/// Noiseless data, ζ exact: every antenna's o, the headings (up to the common rotation of the
/// frame) and the shape come back to 10 µm, and the mirror image is resolved: the fitted
/// frame is the truth's turned, not reflected.
#[test]
fn noiseless_differences_give_back_every_antenna_and_heading() {
    let model = true_zeta();
    let t = truth(3);
    let (pairs, diffs) = scene(&model, &t, 2, 0.0, 0.0, 5);
    let r = cold_start_antennas(&model, 8, &pairs, &diffs, &square(), &exact_cfg()).unwrap();
    let c = SPEED_OF_LIGHT_MPS;
    for n in 0..8 {
        for a in 0..4 {
            let e = (r.antenna_offsets_s[n][a] - t.o[n][a]) * c;
            assert!(e.abs() < 1e-5, "node {n} antenna {a}: c·o error {e} m");
        }
    }
    let p = &r.fit.positions_m;
    // The frame's rotation from the first link's direction; every heading and every position
    // must agree with it.
    let bearing = |a: &[f64], b: &[f64]| (b[1] - a[1]).atan2(b[0] - a[0]);
    let turn = bearing(&p[0], &p[1]) - bearing(&t.pos[0], &t.pos[1]);
    for n in 0..8 {
        let e = wrap(r.headings_rad[n] - t.heading[n] - turn);
        assert!(e.abs() < 1e-5, "node {n}: heading error {e} rad");
        let e = wrap(bearing(&p[0], &p[n.max(1)]) - bearing(&t.pos[0], &t.pos[n.max(1)]) - turn);
        assert!(e.abs() < 1e-6, "node {n}: bearing from node 0 off by {e} rad (a mirror image?)");
        for m in 0..8 {
            let e = dist([p[n][0], p[n][1]], [p[m][0], p[m][1]]) - dist(t.pos[n], t.pos[m]);
            assert!(e.abs() < 1e-5, "{n}-{m}: distance error {e} m");
        }
    }
    assert!(r.fit.converged);
}

/// The Jacobian of the joint residuals against central differences.
#[test]
fn joint_jacobian_matches_finite_differences() {
    let model = true_zeta();
    let t = truth(7);
    let (pairs, diffs) = scene(&model, &t, 1, 0.02, 0.02, 9);
    let cfg = ColdStartConfig::default();
    let per = fit::prepare(&model, 8, &pairs).unwrap();
    let table = PairTable::new(&per, &pairs, &cfg);
    let d = pool(&model, &diffs, &cfg).unwrap();
    let offsets_m = layout_offsets(&square());
    let at = Layout { nodes: 8, antennas: 4, reference: 0 };
    let p = Problem {
        pairs: &table,
        diffs: &d,
        offsets_m: &offsets_m,
        prior: Some(Prior { mean_m: 0.1, sigma_m: 0.5 }),
        at,
    };
    let mut rng = rand_chacha::ChaCha12Rng::seed_from_u64(11);
    let x: Vec<f64> = (0..at.len()).map(|_| rng.random_range(-5.0..5.0)).collect();
    let pw: Vec<f64> = (0..table.len()).map(|_| rng.random_range(0.1..1.0)).collect();
    let dw: Vec<f64> = (0..d.rx.len()).map(|_| rng.random_range(0.1..1.0)).collect();
    let mut jac = Mat::<f64>::zeros(p.rows(), at.len());
    let r = p.residuals(&x, &pw, &dw, Some(&mut jac));
    for col in 0..x.len() {
        let h = 1e-6;
        let (mut up, mut dn) = (x.clone(), x.clone());
        up[col] += h;
        dn[col] -= h;
        let (ru, rd) = (p.residuals(&up, &pw, &dw, None), p.residuals(&dn, &pw, &dw, None));
        for k in 0..r.len() {
            let fd = (ru[k] - rd[k]) / (2.0 * h);
            assert!((jac[(k, col)] - fd).abs() < 1e-5 * fd.abs().max(1.0), "J[{k},{col}] {} vs {fd}", jac[(k, col)]);
        }
    }
}

/// Frame noise on every stamp: the joint fit's o errors stay within 4 of its own standard
/// errors, and the headings within 4 of theirs.
#[test]
fn noisy_errors_are_within_their_standard_errors() {
    let model = true_zeta();
    let t = truth(13);
    let (pairs, diffs) = scene(&model, &t, 10, 0.02, 0.02, 17);
    let r = cold_start_antennas(&model, 8, &pairs, &diffs, &square(), &exact_cfg()).unwrap();
    let std = r.antenna_offsets_std_s.as_ref().unwrap();
    let c = SPEED_OF_LIGHT_MPS;
    for n in 0..8 {
        for a in 0..4 {
            let e = (r.antenna_offsets_s[n][a] - t.o[n][a]) / std[n][a];
            assert!(e.abs() < 4.0, "node {n} antenna {a}: error {} m is {e} standard errors", e * std[n][a] * c);
        }
    }
}

/// The other antennas' stamps 10 cm noisier than ζ and the link term say, the reference
/// antennas' as said: the difference rows' weights fall by their own robust scale squared,
/// the pairs' keep theirs.
#[test]
fn each_kind_of_row_is_weighted_by_its_own_residuals() {
    let model = true_zeta();
    let t = truth(19);
    let (pairs, diffs) = scene(&model, &t, 1, 0.0, 0.1, 23);
    let cfg = ColdStartConfig { offset_prior_scale: None, ..ColdStartConfig::default() };
    let per = fit::prepare(&model, 8, &pairs).unwrap();
    let table = PairTable::new(&per, &pairs, &cfg);
    let d = pool(&model, &diffs, &cfg).unwrap();
    let offsets_m = layout_offsets(&square());
    let at = Layout { nodes: 8, antennas: 4, reference: 0 };
    let p = Problem { pairs: &table, diffs: &d, offsets_m: &offsets_m, prior: None, at };
    let pair_fit = fit::fit(&table, None, &fit::Sites::single(8), 2, &cfg, None);
    let (pair_base, diff_base) = (vec![1.0; table.len()], vec![1.0; d.rx.len()]);
    let x0 = start(&pair_fit.x, &d, &diff_base, &offsets_m, at);
    let solved = solve(&p, x0, &pair_base, &diff_base, &cfg);
    let mean = |w: &[f64]| w.iter().sum::<f64>() / w.len() as f64;
    let (pw, dw) = (mean(&solved.pair_weights), mean(&solved.diff_weights));
    // σ of a row here is ≈ 3 cm (the link term), its error ≈ 10 cm: a scale of ≈ 3.
    assert!(dw < 0.2, "difference rows' mean weight {dw}");
    assert!(pw > 0.7, "pair rows' mean weight {pw}");
}

#[test]
fn bad_antenna_inputs_are_refused() {
    let model = true_zeta();
    let t = truth(3);
    let (pairs, diffs) = scene(&model, &t, 1, 0.0, 0.0, 5);
    let run = |d: &[AntennaDifference], layout: &AntennaLayout, cfg: &ColdStartConfig| {
        cold_start_antennas(&model, 8, &pairs, d, layout, cfg).unwrap_err()
    };
    let cfg = exact_cfg();
    let three = ColdStartConfig { dim: Dimension::Three, ..cfg.clone() };
    assert_eq!(run(&diffs, &square(), &three), ColdStartError::AntennasPlanar(Dimension::Three));
    let one = AntennaLayout { antennas_m: vec![[0.0, 0.0]], reference: 0 };
    assert!(matches!(run(&diffs, &one, &cfg), ColdStartError::AntennaLayout(_)));
    let mut on_reference = diffs.clone();
    on_reference[4].antenna = 0;
    assert!(matches!(run(&on_reference, &square(), &cfg), ColdStartError::AntennaDifference { index: 4, .. }));
    let mut nan = diffs.clone();
    nan[2].stamp_difference_s = f64::NAN;
    assert!(matches!(run(&nan, &square(), &cfg), ColdStartError::AntennaDifference { index: 2, .. }));
    // Node 3's antenna 2 hears node 0 alone.
    let lonely: Vec<AntennaDifference> =
        diffs.iter().filter(|d| !(d.rx == 3 && d.antenna == 2 && d.tx != 0)).cloned().collect();
    assert_eq!(run(&lonely, &square(), &cfg), ColdStartError::AntennaUnobserved { node: 3, antenna: 2, senders: 1 });
}

#[test]
fn stamping_antenna_first_rotates_whole_antennas() {
    use crate::features::stamping_antenna_first;
    let f = [0.0, 1.0, 10.0, 11.0, 20.0, 21.0, 30.0, 31.0];
    assert_eq!(stamping_antenna_first(&f, 2, 1, 0).unwrap(), [10.0, 11.0, 20.0, 21.0, 30.0, 31.0, 0.0, 1.0]);
    // Antenna 3's features where reference antenna 2's were.
    let r = stamping_antenna_first(&f, 2, 3, 2).unwrap();
    assert_eq!(&r[4..6], &[30.0, 31.0]);
    assert_eq!(stamping_antenna_first(&f, 3, 1, 0), None);
    assert_eq!(stamping_antenna_first(&f, 2, 4, 0), None);
}

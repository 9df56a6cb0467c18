//! The SVGP bounds, every gradient entry and the predictive moments against the numpy +
//! autograd oracle (`tests/goldens/svgp_golden.py`). Goldens: every JSON in `tests/goldens/`
//! (shipped), plus every JSON in each directory of `$CATOA_GOLDENS` (a path list, as `PATH`).

use calib::gp::hetero::{HeteroSvgp, PairData, ToaData};
use calib::gp::kernel::ArdRbf;
use calib::gp::svgp::{Svgp, SvgpGrad};
use faer::Mat;
use serde_json::Value;
use std::path::PathBuf;

/// The shipped goldens' directory first, then those `$CATOA_GOLDENS` adds.
fn dirs() -> Vec<PathBuf> {
    let mut dirs = vec![PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/goldens")];
    if let Some(extra) = std::env::var_os("CATOA_GOLDENS") {
        dirs.extend(std::env::split_paths(&extra).filter(|p| !p.as_os_str().is_empty()));
    }
    dirs
}

fn json_files(dir: &std::path::Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no golden JSON in {}", dir.display());
    files
}

fn vec(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn mat(v: &Value) -> Mat<f64> {
    let rows: Vec<Vec<f64>> = v.as_array().expect("rows").iter().map(vec).collect();
    Mat::from_fn(rows.len(), rows.first().map_or(0, Vec::len), |i, j| rows[i][j])
}

fn idx(v: &Value) -> Vec<usize> {
    v.as_array().expect("array").iter().map(|x| x.as_u64().expect("index") as usize).collect()
}

fn gp(p: &Value, mean0: f64) -> Svgp {
    Svgp {
        kernel: ArdRbf { variance: p["var"].as_f64().unwrap(), lengthscales: vec(&p["ls"]) },
        z: mat(&p["Z"]),
        m: vec(&p["m"]),
        s: mat(&p["S"]),
        mean0,
    }
}

struct Checker {
    file: String,
    failures: Vec<String>,
    checked: usize,
}

impl Checker {
    fn value(&mut self, what: &str, got: f64, want: f64) {
        self.checked += 1;
        // Written so that a NaN fails.
        let ok = (got - want).abs() <= 1e-8 * want.abs().max(1e-300);
        if !ok {
            self.failures.push(format!("{}: {what}: {got:e} vs {want:e}", self.file));
        }
    }
    fn gradient(&mut self, what: &str, got: f64, want: f64) {
        self.checked += 1;
        let ok = (got - want).abs() <= 1e-9 || (got - want).abs() <= 1e-6 * want.abs();
        if !ok {
            self.failures.push(format!("{}: {what}: {got:e} vs {want:e}", self.file));
        }
    }
    fn svgp_grad(&mut self, tag: &str, got: &SvgpGrad, want: &Value, with_mean0: bool) {
        self.gradient(&format!("{tag}.var"), got.kernel.variance, want["var"].as_f64().unwrap());
        for (d, w) in vec(&want["ls"]).iter().enumerate() {
            self.gradient(&format!("{tag}.ls[{d}]"), got.kernel.lengthscales[d], *w);
        }
        let z = mat(&want["Z"]);
        for i in 0..z.nrows() {
            for d in 0..z.ncols() {
                self.gradient(&format!("{tag}.Z[{i},{d}]"), got.z[(i, d)], z[(i, d)]);
            }
        }
        for (i, w) in vec(&want["m"]).iter().enumerate() {
            self.gradient(&format!("{tag}.m[{i}]"), got.m[i], *w);
        }
        let s = mat(&want["S"]);
        for i in 0..s.nrows() {
            for j in 0..=i {
                self.gradient(&format!("{tag}.S[{i},{j}]"), got.s[(i, j)], s[(i, j)]);
            }
        }
        if with_mean0 {
            self.gradient(&format!("{tag}.mu0"), got.mean0, want["mu0"].as_f64().unwrap());
        }
    }
}

#[test]
fn svgp_bounds_gradients_and_predictive_match_the_oracle() {
    let files: Vec<PathBuf> = dirs().iter().flat_map(|d| json_files(d)).collect();
    let mut failures = Vec::new();
    let mut checked = 0;
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let g: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let p = &g["params"];
        let model = HeteroSvgp { b: gp(&p["b"], 0.0), g: gp(&p["g"], p["g"]["mu0"].as_f64().unwrap()) };
        let o = vec(&p["o"]);
        let mut c = Checker {
            file: path.file_name().unwrap().to_string_lossy().into_owned(),
            failures: Vec::new(),
            checked: 0,
        };

        let t = &g["toa"];
        let x = mat(&t["x"]);
        let (w, node) = (vec(&t["w"]), idx(&t["node"]));
        let (value, grad) = model.toa_bound(&o, &ToaData { x: x.as_ref(), w: &w, node: &node }, 1.0).unwrap();
        c.value("toa value", value, t["value"].as_f64().unwrap());
        c.svgp_grad("toa.b", &grad.b, &t["grad"]["b"], false);
        c.svgp_grad("toa.g", &grad.g, &t["grad"]["g"], true);
        for (k, want) in vec(&t["grad"]["o"]).iter().enumerate() {
            c.gradient(&format!("toa.o[{k}]"), grad.o[k], *want);
        }

        let q = &g["pair"];
        let (xa, xc) = (mat(&q["xa"]), mat(&q["xc"]));
        let (eps, i, j) = (vec(&q["eps"]), idx(&q["i"]), idx(&q["j"]));
        let data = PairData { xa: xa.as_ref(), xc: xc.as_ref(), eps: &eps, i: &i, j: &j, weights: None, xd: None };
        let (value, grad) = model.pair_bound(&o, &data, 1.0).unwrap();
        c.value("pair value", value, q["value"].as_f64().unwrap());
        c.svgp_grad("pair.b", &grad.b, &q["grad"]["b"], false);
        c.svgp_grad("pair.g", &grad.g, &q["grad"]["g"], true);
        for (k, want) in vec(&q["grad"]["o"]).iter().enumerate() {
            c.gradient(&format!("pair.o[{k}]"), grad.o[k], *want);
        }

        let q = &g["weighted"];
        let (xa, xc, xd) = (mat(&q["xa"]), mat(&q["xc"]), mat(&q["xd"]));
        let (eps, i, j) = (vec(&q["eps"]), idx(&q["i"]), idx(&q["j"]));
        let weights: Vec<[f64; 3]> = q["weights"]
            .as_array()
            .expect("rows")
            .iter()
            .map(|w| {
                let w = vec(w);
                [w[0], w[1], w[2]]
            })
            .collect();
        let data = PairData {
            xa: xa.as_ref(),
            xc: xc.as_ref(),
            eps: &eps,
            i: &i,
            j: &j,
            weights: Some(&weights),
            xd: Some(xd.as_ref()),
        };
        let (value, grad) = model.pair_bound(&o, &data, 1.0).unwrap();
        c.value("weighted value", value, q["value"].as_f64().unwrap());
        c.svgp_grad("weighted.b", &grad.b, &q["grad"]["b"], false);
        c.svgp_grad("weighted.g", &grad.g, &q["grad"]["g"], true);
        for (k, want) in vec(&q["grad"]["o"]).iter().enumerate() {
            c.gradient(&format!("weighted.o[{k}]"), grad.o[k], *want);
        }

        let pr = &g["predictive"];
        let pred = model.predictive(mat(&pr["x"]).as_ref()).unwrap();
        for (name, got) in [
            ("mean_b", &pred.mean_b),
            ("var_b", &pred.var_b),
            ("mean_g", &pred.mean_g),
            ("var_g", &pred.var_g),
            ("var_zeta", &pred.var_zeta),
        ] {
            for (k, want) in vec(&pr[name]).iter().enumerate() {
                c.value(&format!("predictive.{name}[{k}]"), got[k], *want);
            }
        }
        checked += c.checked;
        failures.extend(c.failures);
    }
    println!("{} golden files, {checked} values checked", files.len());
    assert!(failures.is_empty(), "{} of {checked} entries off:\n{}", failures.len(), failures.join("\n"));
}

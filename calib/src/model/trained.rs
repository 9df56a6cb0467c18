//! A trained model: the GP pair in standardised feature space, the standardisation, the
//! per-node offsets of the training nodes, and a training summary. Serialised as JSON with a
//! format version.

use super::KernelKind;
use super::adam::OptimisationSummary;
use crate::features::{FeatureSet, Standardizer};
use crate::gp::GpError;
use crate::gp::hetero::HeteroSvgp;
use faer::Mat;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The `format` of a model file.
pub const MODEL_FORMAT: &str = "catoa-toa-error-model";
/// The `format_version` this build reads and writes.
pub const MODEL_FORMAT_VERSION: u32 = 1;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// How a model was trained.
pub struct TrainingSummary {
    /// "toa" (eq. 12) or "pairwise" (eq. 8).
    pub objective: String,
    /// Samples (ToAs or pairs).
    pub samples: usize,
    /// Nodes whose offsets were fitted.
    pub nodes: usize,
    /// The optimiser's report.
    pub optimisation: OptimisationSummary,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// A trained ζ with its standardisation and the training nodes' offsets (the model file).
///
/// ```
/// use calib::features::Prf;
/// use calib::model::TrainedModel;
/// // The paper's simulated warm start: 4 nodes with 4 antennas, PRF 64 MHz.
/// let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../results/warm-start/model.json");
/// let model = TrainedModel::load(std::path::Path::new(path)).unwrap();
/// assert_eq!((model.dim(), model.node_offsets_s.len()), (8, 4));
/// assert!(model.check_data(Prf::Mhz64, 4).is_ok());
/// assert!(model.check_data(Prf::Mhz16, 4).is_err()); // another PRF: refused
/// // ζ at one ToA's features [P_R, P_F] × 4 antennas (eq. 10): a bias of a few ns at most.
/// let z = model.predict(&[vec![-80.0, 35.0, -80.0, 35.0, -81.0, 34.0, -82.0, 33.0]]).unwrap();
/// assert!(z[0].mean_s.abs() < 5e-9 && z[0].var_s2 > 0.0);
/// ```
pub struct TrainedModel {
    /// `MODEL_FORMAT`.
    pub format: String,
    /// `MODEL_FORMAT_VERSION`.
    pub format_version: u32,
    /// Kernel family.
    pub kernel: KernelKind,
    /// Feature standardisation.
    pub standardizer: Standardizer,
    /// The model's internal time unit, s (targets are divided by it before training).
    pub unit_s: f64,
    /// b and g over standardised features, in `unit_s`.
    pub gp: HeteroSvgp,
    /// Offsets o of the training nodes, s.
    pub node_offsets_s: Vec<f64>,
    /// How it was trained.
    pub summary: TrainingSummary,
    /// What data it takes: the PRF, the antennas and the features in order. Absent in files
    /// written before it existed; such a model is checked by its feature count alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<DataDescription>,
}

/// The data a model was trained on and takes (recorded in the model file).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataDescription {
    /// The receivers' PRF (sets the constant A of P_R, eq. 4).
    pub prf: crate::features::Prf,
    /// Antennas per node, in the order their features are concatenated (0, 1, …).
    pub antennas: usize,
    /// The features per antenna. Absent in files written before sets existed, and for the
    /// paper's set, which it defaults to.
    #[serde(default, skip_serializing_if = "FeatureSet::is_paper")]
    pub feature_set: FeatureSet,
    /// The feature definitions in order: antenna k's, `P_R[k]` (eq. 4) and `P_F[k]` (eq. 5),
    /// then the set's others (`FeatureSet::columns`), before antenna k + 1's.
    pub features: Vec<String>,
    /// The protocols whose ranges trained it, in order. Absent in files written before
    /// two-way logs trained models (all SM-NR), and for SM-NR alone, which it defaults to.
    #[serde(default = "smnr_only", skip_serializing_if = "is_smnr_only")]
    pub protocols: Vec<crate::ranging::Protocol>,
}

fn smnr_only() -> Vec<crate::ranging::Protocol> {
    vec![crate::ranging::Protocol::Smnr]
}

fn is_smnr_only(p: &[crate::ranging::Protocol]) -> bool {
    p == [crate::ranging::Protocol::Smnr]
}

impl DataDescription {
    /// The description of catoa's features under `set` over `antennas` antennas at `prf`.
    pub fn dw1000(prf: crate::features::Prf, antennas: usize, set: FeatureSet) -> Self {
        let name = |c: &str, k: usize| match c {
            "p_r_db" => format!("P_R[{k}]"),
            "p_f_db" => format!("P_F[{k}]"),
            other => format!("{other}[{k}]"),
        };
        DataDescription {
            prf,
            antennas,
            feature_set: set,
            features: (0..antennas).flat_map(|k| set.columns().iter().map(move |c| name(c, k))).collect(),
            protocols: smnr_only(),
        }
    }

    /// The same description, trained on `protocols` (sorted, each once).
    pub fn trained_on(mut self, mut protocols: Vec<crate::ranging::Protocol>) -> Self {
        protocols.sort();
        protocols.dedup();
        self.protocols = protocols;
        self
    }
}

/// ζ's predictive moments at one input (eq. 10), seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZetaPrediction {
    /// μ_b.
    pub mean_s: f64,
    /// σ²_b + exp(μ_g + σ²_g/2).
    pub var_s2: f64,
    /// σ²_b alone (the model's uncertainty about the bias).
    pub bias_var_s2: f64,
}

#[derive(Debug, thiserror::Error)]
/// Why a model cannot be read, written or used.
pub enum ModelError {
    #[error("{path}")]
    /// The file could not be read or written.
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    #[error("not a catoa model")]
    /// The file is not a model's JSON.
    Json(#[from] serde_json::Error),
    #[error("model format \"{found}\" is not \"{MODEL_FORMAT}\"")]
    /// Another format.
    Format {
        /// What the file says.
        found: String,
    },
    #[error("model format version {found} is not supported (this build reads version {MODEL_FORMAT_VERSION})")]
    /// Another format version.
    Version {
        /// What the file says.
        found: u32,
    },
    #[error("inconsistent model: {0}")]
    /// The model's parts do not fit together.
    Inconsistent(String),
    #[error(transparent)]
    /// The GP could not be evaluated.
    Gp(#[from] GpError),
    #[error("the model was trained on {model}, the data is {data}; refusing to apply it")]
    /// Data other than the model's (PRF, antennas or features).
    Mismatch {
        /// What the model takes.
        model: String,
        /// What the data is.
        data: String,
    },
}

impl TrainedModel {
    /// Number of raw features (the set's per antenna × antennas).
    pub fn dim(&self) -> usize {
        self.standardizer.dim()
    }

    /// The features it takes per antenna: its description's, or the paper's for a model
    /// without one.
    pub fn feature_set(&self) -> FeatureSet {
        self.data.as_ref().map_or(FeatureSet::Paper, |d| d.feature_set)
    }

    /// Check that data of `prf` with `antennas` antennas per node is what the model takes
    /// (its features formed under [`TrainedModel::feature_set`]).
    ///
    /// Returns an error if the PRF, the antenna count or the feature definitions differ; a
    /// model without a description is checked by its feature count (2 per antenna).
    pub fn check_data(&self, prf: crate::features::Prf, antennas: usize) -> Result<(), ModelError> {
        let data = DataDescription::dw1000(prf, antennas, self.feature_set());
        let show =
            |d: &DataDescription| format!("{:?} with {} antenna(s) ({})", d.prf, d.antennas, d.features.join(", "));
        match &self.data {
            // ζ is per reception: the protocols it was trained on do not restrict it.
            Some(m) if *m != data.clone().trained_on(m.protocols.clone()) => {
                Err(ModelError::Mismatch { model: show(m), data: show(&data) })
            }
            None if self.dim() != 2 * antennas => Err(ModelError::Mismatch {
                model: format!("{} features", self.dim()),
                data: format!("{antennas} antenna(s), {} features", 2 * antennas),
            }),
            _ => Ok(()),
        }
    }

    /// Standardised copies of raw feature rows, as a matrix.
    ///
    /// Returns an error if a row is not [`TrainedModel::dim`] long or holds a value that is
    /// not a finite number.
    pub fn standardise(&self, rows: &[Vec<f64>]) -> Result<Mat<f64>, GpError> {
        for (row, r) in rows.iter().enumerate() {
            if r.len() != self.dim() {
                return Err(GpError::Dimension { expected: self.dim(), got: r.len() });
            }
            if let Some(feature) = r.iter().position(|v| !v.is_finite()) {
                return Err(GpError::NonFinite { row, feature, value: r[feature] });
            }
        }
        Ok(Mat::from_fn(rows.len(), self.dim(), |i, d| self.standardizer.standardise(d, rows[i][d])))
    }

    /// ζ's moments at raw feature rows (eq. 10): ζ alone, without any node's o. A node's
    /// whole ToA error is ζ + o (the pipeline's apply and the calibrators add it).
    ///
    /// Returns an error if a row is not [`TrainedModel::dim`] long or holds a value that is
    /// not a finite number.
    pub fn predict(&self, rows: &[Vec<f64>]) -> Result<Vec<ZetaPrediction>, GpError> {
        let x = self.standardise(rows)?;
        let p = self.gp.predictive(x.as_ref())?;
        let u = self.unit_s;
        Ok((0..rows.len())
            .map(|k| ZetaPrediction {
                mean_s: p.mean_b[k] * u,
                var_s2: p.var_zeta[k] * u * u,
                bias_var_s2: p.var_b[k] * u * u,
            })
            .collect())
    }

    /// The model as JSON (floats round-trip exactly).
    pub fn to_json(&self) -> String {
        // Plain data with string keys: serde_json cannot fail on it (non-finite floats are
        // written as null, which `from_json` then refuses).
        serde_json::to_string_pretty(self).expect("a model serialises")
    }

    /// Parse and check a model: format, version, and that every part has the dimensions the
    /// standardisation says.
    pub fn from_json(text: &str) -> Result<Self, ModelError> {
        let head: serde_json::Value = serde_json::from_str(text)?;
        let found = head.get("format").and_then(|v| v.as_str()).unwrap_or("").to_string();
        if found != MODEL_FORMAT {
            return Err(ModelError::Format { found });
        }
        let version = head.get("format_version").and_then(|v| v.as_u64()).unwrap_or(0) as u32;
        if version != MODEL_FORMAT_VERSION {
            return Err(ModelError::Version { found: version });
        }
        let model: TrainedModel = serde_json::from_value(head)?;
        let d = model.standardizer.dim();
        let bad = |what: &str| Err(ModelError::Inconsistent(what.to_string()));
        if model.standardizer.std.len() != d || model.standardizer.std.iter().any(|s| !(*s > 0.0)) {
            return bad("standardisation mean and std differ in length or a std is not positive");
        }
        for (name, gp) in [("b", &model.gp.b), ("g", &model.gp.g)] {
            let m = gp.z.nrows();
            if gp.z.ncols() != d || gp.kernel.lengthscales.len() != d {
                return Err(ModelError::Inconsistent(format!(
                    "{name}: inducing inputs or lengthscales are not {d}-dimensional"
                )));
            }
            if gp.m.len() != m || gp.s.nrows() != m || gp.s.ncols() != m {
                return Err(ModelError::Inconsistent(format!("{name}: q(v) does not match {m} inducing points")));
            }
        }
        if !(model.unit_s > 0.0) {
            return bad("unit_s must be positive");
        }
        if let Some(data) = &model.data
            && (data.features.len() != d
                || *data
                    != DataDescription::dw1000(data.prf, data.antennas, data.feature_set)
                        .trained_on(data.protocols.clone()))
        {
            return Err(ModelError::Inconsistent(format!(
                "the data description's features ({}) are not the `{}` set's of {} antenna(s) for {d} inputs",
                data.features.join(", "),
                data.feature_set,
                data.antennas
            )));
        }
        Ok(model)
    }

    /// Write the model file.
    ///
    /// Returns an error if the file cannot be written; it is written whole or not at all.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        crate::files::write_atomically(path, self.to_json().as_bytes())
            .map_err(|(p, source)| ModelError::Io { path: p.display().to_string(), source })
    }

    /// Read a model file.
    ///
    /// Returns an error if it cannot be read, is not a model, has another format or version, or
    /// its parts do not fit together.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ModelError::Io { path: path.display().to_string(), source })?;
        Self::from_json(&text)
    }
}

#[cfg(all(test, feature = "train"))]
mod tests {
    use super::*;
    use crate::model::{AdamConfig, ModelConfig, ToaSet, train_toa};

    fn model() -> TrainedModel {
        let features: Vec<Vec<f64>> =
            (0..200).map(|k| vec![(k as f64 * 0.37).sin(), (k as f64 * 0.11).cos()]).collect();
        let error_s = features.iter().map(|x| 0.1e-9 * x[0]).collect();
        let cfg = ModelConfig {
            inducing_b: 8,
            inducing_g: 4,
            adam: AdamConfig { max_iterations: 60, ..AdamConfig::default() },
            ..ModelConfig::default()
        };
        train_toa(&cfg, &ToaSet { features, error_s, node: vec![0; 200], nodes: 1 }, |_| {}).unwrap()
    }

    #[test]
    fn save_load_gives_bit_identical_predictions() {
        let m = model();
        let back = TrainedModel::from_json(&m.to_json()).unwrap();
        let rows: Vec<Vec<f64>> = (0..15).map(|k| vec![0.1 * k as f64 - 0.7, 0.05 * k as f64]).collect();
        let (a, b) = (m.predict(&rows).unwrap(), back.predict(&rows).unwrap());
        for (p, q) in a.iter().zip(&b) {
            assert_eq!(p.mean_s.to_bits(), q.mean_s.to_bits());
            assert_eq!(p.var_s2.to_bits(), q.var_s2.to_bits());
        }
        assert_eq!(back, m);
    }

    #[test]
    fn other_versions_formats_and_dimensions_are_refused() {
        let m = model();
        let mut v: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
        v["format_version"] = serde_json::json!(2);
        assert!(matches!(TrainedModel::from_json(&v.to_string()), Err(ModelError::Version { found: 2 })));
        let mut v: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
        v["format"] = serde_json::json!("something-else");
        assert!(matches!(TrainedModel::from_json(&v.to_string()), Err(ModelError::Format { .. })));
        let mut v: serde_json::Value = serde_json::from_str(&m.to_json()).unwrap();
        v["standardizer"]["mean"] = serde_json::json!([0.0, 0.0, 0.0]);
        v["standardizer"]["std"] = serde_json::json!([1.0, 1.0, 1.0]);
        let err = TrainedModel::from_json(&v.to_string()).unwrap_err().to_string();
        assert!(err.contains("3-dimensional"), "{err}");
        assert!(matches!(TrainedModel::from_json("{not json"), Err(ModelError::Json(_))));
        // A wrong feature count at prediction time is an error, not a panic.
        assert!(m.predict(&[vec![1.0, 2.0, 3.0]]).is_err());
    }

    /// A model records its feature set: the paper's is written as before (no key: files from
    /// before sets existed read as the paper's), another by name with its columns, and a
    /// description whose names are not its set's is refused.
    #[test]
    fn the_feature_set_is_recorded_and_checked() {
        let mut m = model();
        m.data = Some(DataDescription::dw1000(crate::features::Prf::Mhz64, 1, FeatureSet::Paper));
        let paper = m.to_json();
        assert!(!paper.contains("feature_set"), "{paper}");
        assert_eq!(TrainedModel::from_json(&paper).unwrap().feature_set(), FeatureSet::Paper);
        assert_eq!(m.data.as_ref().unwrap().features, ["P_R[0]", "P_F[0]"]);

        // The same two inputs described as another set's: its columns do not fit 2 inputs.
        let mut v: serde_json::Value = serde_json::from_str(&paper).unwrap();
        v["data"]["feature_set"] = serde_json::json!("level-gap");
        let err = TrainedModel::from_json(&v.to_string()).unwrap_err().to_string();
        assert!(err.contains("`level-gap` set's"), "{err}");

        // Half an antenna of the level-gap set per feature: a 3-input model on one antenna.
        let d = DataDescription::dw1000(crate::features::Prf::Mhz64, 1, FeatureSet::LevelGap);
        assert_eq!(d.features, ["P_R[0]", "P_F[0]", "rx_minus_fp_level_db[0]"]);
        let d4 = DataDescription::dw1000(crate::features::Prf::Mhz64, 2, FeatureSet::All);
        assert_eq!((d4.features.len(), d4.features[6].as_str()), (12, "P_R[1]"));
        v["standardizer"]["mean"] = serde_json::json!([0.0, 0.0, 0.0]);
        v["standardizer"]["std"] = serde_json::json!([1.0, 1.0, 1.0]);
        v["data"]["features"] = serde_json::json!(d.features);
        let mut text = v.to_string();
        for gp in ["b", "g"] {
            // Give each GP a third lengthscale and inducing column (values do not matter here).
            let mut w: serde_json::Value = serde_json::from_str(&text).unwrap();
            for row in w["gp"][gp]["z"].as_array_mut().unwrap() {
                row.as_array_mut().unwrap().push(serde_json::json!(0.0));
            }
            w["gp"][gp]["kernel"]["lengthscales"].as_array_mut().unwrap().push(serde_json::json!(1.0));
            text = w.to_string();
        }
        let three = TrainedModel::from_json(&text).unwrap();
        assert_eq!((three.feature_set(), three.dim()), (FeatureSet::LevelGap, 3));
        assert!(three.to_json().contains("\"feature_set\": \"level-gap\""));
        assert!(three.check_data(crate::features::Prf::Mhz64, 1).is_ok());
        assert!(three.check_data(crate::features::Prf::Mhz64, 2).is_err());
    }
}

//! `catoa train` and `catoa calibrate`: the warm-start model to a file, and a cold start of
//! new nodes with a saved model to an offsets file.

use crate::experiment::{ExperimentError, run_experiment};
use crate::load::{Override, ScenarioError, load};
use crate::run::{RunError, RunOptions, run_scenario};
use calib::cold_start::{
    ColdMeasurement, ColdStartConfig, ColdStartError, Concern, LinkFit, ReviewConfig, cold_start, review,
};
use calib::model::{ModelError, TrainedModel};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
/// Why `catoa train` or `catoa calibrate` cannot run.
pub enum ToolError {
    #[error(transparent)]
    /// The scenario does not load.
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    /// The warm-start experiment failed.
    Experiment(#[from] ExperimentError),
    #[error(transparent)]
    /// The run failed.
    Run(#[from] RunError),
    #[error(transparent)]
    /// The model cannot be read or written.
    Model(#[from] ModelError),
    #[error(transparent)]
    /// The cold start failed.
    ColdStart(#[from] ColdStartError),
    #[error(transparent)]
    /// A log or positions file cannot be used.
    Log(#[from] calib::log::LogError),
    #[error(transparent)]
    /// A log cannot train a model.
    WarmStart(#[from] calib::log::WarmStartError),
    #[error("{0}")]
    /// A scenario or file the command cannot take.
    Usage(String),
    #[error("{path}")]
    /// A file could not be written.
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    #[error(
        "--strict: the cold start raises {} concern(s), nothing written:\n  {}",
        .0.len(),
        .0.iter().map(|c| c.to_string()).collect::<Vec<_>>().join("\n  ")
    )]
    /// `--strict` and the quality gate raised concerns.
    Concerns(Vec<Concern>),
}

/// A cold start's result as written by `catoa calibrate` and read by `catoa run --offsets`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OffsetsFile {
    /// `OFFSETS_FORMAT`.
    pub format: String,
    /// 1.
    pub format_version: u32,
    /// o per node, s.
    pub offsets_s: Vec<f64>,
    /// Standard error of each o, s (see calib's `ColdStartResult::offsets_std_s`); absent
    /// when the fit leaves no degree of freedom.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offsets_std_s: Option<Vec<f64>>,
    /// Estimated positions (arbitrary frame), m.
    pub positions_m: Vec<Vec<f64>>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// Whether the fit converged.
    pub converged: bool,
    /// RMS of the range residuals of the fit, m.
    pub residual_rms_m: f64,
    /// The dimension of the positions fitted.
    #[serde(default)]
    pub dim: usize,
    /// Each pair's residual, σ, weight and NLOS flag.
    #[serde(default)]
    pub links: Vec<LinkFit>,
    /// Pairs left out by the NLOS screen.
    #[serde(default)]
    pub nlos_pairs: usize,
    /// What the quality gate found (`catoa calibrate --strict` refuses when any).
    #[serde(default)]
    pub concerns: Vec<Concern>,
}

/// How `calibrate` fits and judges.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CalibrateOptions {
    /// The estimator's settings (robust by default).
    pub cold_start: ColdStartConfig,
    /// The quality gate's thresholds.
    pub review: ReviewConfig,
    /// Refuse, writing nothing, when the quality gate raises a concern.
    pub strict: bool,
}

/// The `format` of an offsets file.
pub const OFFSETS_FORMAT: &str = "catoa-offsets";

impl OffsetsFile {
    /// Read an offsets file.
    ///
    /// Returns an error if it cannot be read, is not an offsets file or has another version.
    pub fn load(path: &Path) -> Result<Self, ToolError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ToolError::Io { path: path.to_path_buf(), source })?;
        let o: OffsetsFile = serde_json::from_str(&text)
            .map_err(|e| ToolError::Usage(format!("{}: not an offsets file: {e}", path.display())))?;
        if o.format != OFFSETS_FORMAT || o.format_version != 1 {
            return Err(ToolError::Usage(format!(
                "{}: format {} v{} is not {OFFSETS_FORMAT} v1",
                path.display(),
                o.format,
                o.format_version
            )));
        }
        Ok(o)
    }
}

/// Run a warm-start experiment scenario and write its CATOA model to `out`.
/// `progress` is told each step.
pub fn train(
    scenario_file: &Path,
    overrides: &[Override],
    out: &Path,
    progress: impl FnMut(&str),
) -> Result<TrainedModel, ToolError> {
    let s = load(scenario_file, overrides)?;
    let is_warm = s.experiment.as_ref().is_some_and(|e| {
        e.kind == crate::schema::ExperimentKind::WarmStart && e.methods.contains(&crate::schema::Method::Catoa)
    });
    if !is_warm {
        return Err(ToolError::Usage(format!(
            "{}: `train` needs a warm-start experiment whose methods include \"catoa\"",
            scenario_file.display()
        )));
    }
    let base = scenario_file.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let res = run_experiment(&s, base, progress)?;
    let model = res.model.ok_or_else(|| ToolError::Usage("no model was trained".into()))?;
    model.save(out)?;
    Ok(model)
}

/// Simulate the scenario's (new) nodes and estimate their o and positions with a saved model.
pub fn calibrate(
    model_file: &Path,
    scenario_file: &Path,
    overrides: &[Override],
    out: &Path,
    options: &CalibrateOptions,
) -> Result<OffsetsFile, ToolError> {
    let model = TrainedModel::load(model_file)?;
    let s = load(scenario_file, overrides)?;
    if s.experiment.is_some() {
        return Err(ToolError::Usage(format!(
            "{}: `calibrate` takes a plain scenario (no [experiment])",
            scenario_file.display()
        )));
    }
    if s.radio.kind != crate::schema::RadioKind::Dw1000 || s.protocol.kind != crate::schema::ProtocolKind::Smnr {
        return Err(ToolError::Usage(format!(
            "{}: `calibrate` needs the \"dw1000\" radio (its diagnostics are the model's features) and SM-NR",
            scenario_file.display()
        )));
    }
    if let Some(m) = s.nodes.motion.first() {
        return Err(ToolError::Usage(format!(
            "{}: node {} moves; the cold start (eq. 9) estimates fixed positions, so calibrate on the nodes standing still (e.g. `--set nodes.motion=[]`: same seed, same hardware) and run the moving scenario with the offsets",
            scenario_file.display(),
            m.node()
        )));
    }
    let run = run_scenario(&s, RunOptions::default())?;
    let data: Vec<ColdMeasurement> =
        run.samples.iter().filter_map(|smp| smp.measurement()).map(|m| ColdMeasurement::from(&m)).collect();
    if data.first().is_some_and(|d| d.features_a.len() != model.dim()) {
        return Err(ToolError::Usage(format!(
            "the model takes {} features, the scenario's nodes give {}",
            model.dim(),
            data[0].features_a.len()
        )));
    }
    let file = offsets_file(&model, s.nodes.count as usize, &data, options)?;
    write_offsets(&file, out)?;
    Ok(file)
}

/// The cold start (eq. 9) of `nodes` nodes from their pairs, judged by the quality gate.
///
/// Returns an error if the cold start fails, or `options.strict` and the gate raises
/// concerns.
pub fn offsets_file(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
    options: &CalibrateOptions,
) -> Result<OffsetsFile, ToolError> {
    let r = cold_start(model, nodes, data, &options.cold_start)?;
    let concerns = review(&r, model, &options.review);
    if options.strict && !concerns.is_empty() {
        return Err(ToolError::Concerns(concerns));
    }
    let rms = (r.residuals_m.iter().map(|x| x * x).sum::<f64>() / r.residuals_m.len().max(1) as f64).sqrt();
    Ok(OffsetsFile {
        format: OFFSETS_FORMAT.into(),
        format_version: 1,
        offsets_s: r.offsets_s,
        offsets_std_s: r.offsets_std_s,
        positions_m: r.positions_m,
        iterations: r.iterations,
        converged: r.converged,
        residual_rms_m: rms,
        dim: r.dim,
        links: r.links,
        nlos_pairs: r.nlos_pairs,
        concerns,
    })
}

/// Write an offsets file (to a sibling temporary, renamed into place).
///
/// Returns an error if it cannot be written.
pub fn write_offsets(file: &OffsetsFile, out: &Path) -> Result<(), ToolError> {
    let json = serde_json::to_string_pretty(file).unwrap_or_default();
    write_atomically(out, json.as_bytes())
}

/// Write `bytes` to `path` through a temporary beside it, so a failure leaves nothing
/// half-written.
///
/// Returns an error if the temporary cannot be written or renamed.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), ToolError> {
    crate::staged::write_file(path, bytes).map_err(|(path, source)| ToolError::Io { path, source })
}

/// What `catoa calibrate` prints: each o with its standard error, then each link's residual.
pub fn calibrate_report(o: &OffsetsFile) -> String {
    let mut out = format!(
        "cold start in {}-D: fit residual {:.3} m RMS, {} iterations{}; {} of {} pairs left out as NLOS\n",
        o.dim,
        o.residual_rms_m,
        o.iterations,
        if o.converged { "" } else { " (not converged)" },
        o.nlos_pairs,
        o.links.len()
    );
    out.push_str("node  o (ns)   ± se (ns)\n");
    for (k, v) in o.offsets_s.iter().enumerate() {
        let se =
            o.offsets_std_s.as_ref().and_then(|s| s.get(k)).map_or("–".to_string(), |s| format!("{:.3}", s * 1e9));
        out.push_str(&format!("{k:>4}  {:>7.3}  {se:>9}\n", v * 1e9));
    }
    out.push_str("link   count  residual (m)  σ (m)   weight  level gap (dB)\n");
    for l in &o.links {
        let gap = l.level_gap_db.map_or("–".to_string(), |g| format!("{g:.1}"));
        out.push_str(&format!(
            "{:>2}–{:<2}  {:>5}  {:>+12.3}  {:>5.3}  {:>6.3}  {gap:>6}{}\n",
            l.i,
            l.j,
            l.count,
            l.residual_m,
            l.sigma_m,
            l.weight,
            if l.nlos { "  NLOS, left out" } else { "" }
        ));
    }
    out
}

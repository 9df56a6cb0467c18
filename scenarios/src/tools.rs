//! `catoa train` and `catoa calibrate`: the warm-start model to a file, and a cold start of
//! new nodes with a saved model to an offsets file.

use crate::experiment::{ExperimentError, run_experiment};
use crate::load::{Override, ScenarioError, load};
use crate::run::RunError;
use calib::cold_start::{
    AntennaDifference, AntennaLayout, ColdMeasurement, ColdStartConfig, ColdStartError, Concern, LinkFit, ReviewConfig,
    cold_start, cold_start_antennas, review,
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
    /// The all-antenna cold start's headings and per-antenna o (`catoa calibrate
    /// --antennas-m`); `offsets_s` is then the reference antennas' o from the same fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub antennas: Option<AntennaOffsets>,
    /// With several logs (`catoa calibrate --log A --log B …`, the same nodes in several
    /// layouts: docs/cold-start.md, "Several layouts"), each log's positions and links;
    /// `positions_m` and `links` above are then the first log's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub layouts: Vec<LayoutFit>,
}

/// One log's part in a cold start over several logs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayoutFit {
    /// The log, as given.
    pub log: String,
    /// Its nodes' positions (its own frame), m.
    pub positions_m: Vec<Vec<f64>>,
    /// Its pairs' residuals, σ, weights and NLOS flags.
    pub links: Vec<LinkFit>,
}

/// What the all-antenna cold start adds to an offsets file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AntennaOffsets {
    /// The body-frame antenna positions the fit used, m.
    pub antennas_m: Vec<[f64; 2]>,
    /// The antenna whose stamps range.
    pub reference_antenna: usize,
    /// Each node's heading in the positions' frame, rad.
    pub headings_rad: Vec<f64>,
    /// Their standard errors, rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub headings_std_rad: Option<Vec<f64>>,
    /// Each node's o of each antenna, s.
    pub offsets_s: Vec<Vec<f64>>,
    /// Their standard errors, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offsets_std_s: Option<Vec<Vec<f64>>>,
    /// (receiver, sender, antenna) rows fitted.
    pub difference_rows: usize,
    /// Rows left out with their NLOS link.
    pub difference_rows_screened: usize,
    /// Non-reference antenna receptions that gave no difference.
    pub receptions_missing: usize,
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
    /// Every antenna's body-frame x and y, m, in antenna order: the all-antenna cold start
    /// (`calib::cold_start::cold_start_antennas`) instead of the reference antennas' alone.
    pub antennas_m: Option<Vec<[f64; 2]>>,
}

/// The all-antenna cold start's input beside the pairs: the differences, how many
/// receptions gave none, and the layout.
pub struct AntennaData<'a> {
    /// The differences.
    pub differences: &'a [AntennaDifference],
    /// Non-reference antenna receptions that gave none.
    pub missing: usize,
    /// The antennas on every node's body.
    pub layout: AntennaLayout,
}

/// The layout of `--antennas-m` for nodes of `antennas` antennas whose reference is
/// `reference`.
///
/// Returns an error if the counts differ.
pub fn antenna_layout(antennas_m: &[[f64; 2]], antennas: usize, reference: usize) -> Result<AntennaLayout, ToolError> {
    if antennas_m.len() != antennas {
        return Err(ToolError::Usage(format!(
            "--antennas-m gives {} antennas, the nodes have {antennas}",
            antennas_m.len()
        )));
    }
    Ok(AntennaLayout { antennas_m: antennas_m.to_vec(), reference })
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
    let (run, collector) = crate::run::run_collecting(&s, model.feature_set(), options.antennas_m.is_some())?;
    let data: Vec<ColdMeasurement> =
        run.samples.iter().filter_map(|smp| smp.measurement()).map(|m| ColdMeasurement::from(&m)).collect();
    if data.first().is_some_and(|d| d.features_a.len() != model.dim()) {
        return Err(ToolError::Usage(format!(
            "the model takes {} features, the scenario's nodes give {}",
            model.dim(),
            data[0].features_a.len()
        )));
    }
    let differences: Vec<AntennaDifference> =
        collector.as_ref().map(|c| c.differences.iter().map(|(_, d)| d.clone()).collect()).unwrap_or_default();
    let antennas = match (&options.antennas_m, &collector) {
        (Some(m), Some(c)) => Some(AntennaData {
            differences: &differences,
            missing: c.missing as usize,
            layout: antenna_layout(m, s.nodes.antennas_m.len(), s.nodes.reference_antenna)?,
        }),
        _ => None,
    };
    let file = offsets_file(&model, s.nodes.count as usize, &data, antennas, options)?;
    write_offsets(&file, out)?;
    Ok(file)
}

/// The cold start (eq. 9) of `nodes` nodes from their pairs, with `antennas` the all-antenna
/// one, judged by the quality gate.
///
/// Returns an error if the cold start fails, or `options.strict` and the gate raises
/// concerns.
pub fn offsets_file(
    model: &TrainedModel,
    nodes: usize,
    data: &[ColdMeasurement],
    antennas: Option<AntennaData>,
    options: &CalibrateOptions,
) -> Result<OffsetsFile, ToolError> {
    let (r, antennas) = match antennas {
        None => (cold_start(model, nodes, data, &options.cold_start)?, None),
        Some(a) => {
            let f = cold_start_antennas(model, nodes, data, a.differences, &a.layout, &options.cold_start)?;
            let extra = AntennaOffsets {
                antennas_m: a.layout.antennas_m.clone(),
                reference_antenna: a.layout.reference,
                headings_rad: f.headings_rad,
                headings_std_rad: f.headings_std_rad,
                offsets_s: f.antenna_offsets_s,
                offsets_std_s: f.antenna_offsets_std_s,
                difference_rows: f.difference_rows,
                difference_rows_screened: f.difference_rows_screened,
                receptions_missing: a.missing,
            };
            (f.fit, Some(extra))
        }
    };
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
        antennas,
        layouts: Vec::new(),
    })
}

/// The offsets of one cold start over several layouts (`calib::cold_start::cold_start_layouts`):
/// `layouts` pairs each layout's name (its log) with its measurements, whose node k is node k
/// of the fit. The quality gate reviews the offsets once and every layout's links
/// (`calib::cold_start::review_layouts`).
///
/// Returns an error if the cold start fails, or `options.strict` and the quality gate raises
/// concerns.
pub fn layouts_offsets_file(
    model: &TrainedModel,
    layouts: &[(String, usize, Vec<ColdMeasurement>)],
    options: &CalibrateOptions,
) -> Result<OffsetsFile, ToolError> {
    let nodes = layouts.iter().map(|(_, n, _)| *n).max().unwrap_or(0);
    let places: Vec<Vec<usize>> = layouts.iter().map(|(_, n, _)| (0..*n).collect()).collect();
    let each: Vec<calib::cold_start::LayoutMeasurements> = layouts
        .iter()
        .zip(&places)
        .map(|((_, _, data), nodes)| calib::cold_start::LayoutMeasurements { nodes, data })
        .collect();
    let f = calib::cold_start::cold_start_layouts(model, nodes, &each, &options.cold_start).map_err(|e| match e {
        // Name the layout as the user gave it.
        ColdStartError::Layout { layout, source } => {
            ToolError::Usage(format!("{}: {source}", layouts.get(layout).map_or("?", |l| l.0.as_str())))
        }
        other => ToolError::ColdStart(other),
    })?;
    let concerns = calib::cold_start::review_layouts(&f, model, &options.review);
    if options.strict && !concerns.is_empty() {
        return Err(ToolError::Concerns(concerns));
    }
    let all: Vec<&LinkFit> = f.links.iter().flatten().collect();
    let rms = (all.iter().map(|l| l.residual_m * l.residual_m).sum::<f64>() / all.len().max(1) as f64).sqrt();
    Ok(OffsetsFile {
        format: OFFSETS_FORMAT.into(),
        format_version: 1,
        offsets_s: f.offsets_s,
        offsets_std_s: f.offsets_std_s,
        positions_m: f.positions_m[0].clone(),
        iterations: f.iterations,
        converged: f.converged,
        residual_rms_m: rms,
        dim: f.dim,
        links: f.links[0].clone(),
        nlos_pairs: f.nlos_pairs,
        concerns,
        antennas: None,
        layouts: layouts
            .iter()
            .zip(f.positions_m)
            .zip(f.links)
            .map(|(((name, _, _), positions_m), links)| LayoutFit { log: name.clone(), positions_m, links })
            .collect(),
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
        if o.layouts.is_empty() { o.links.len() } else { o.layouts.iter().map(|l| l.links.len()).sum() }
    );
    out.push_str("node  o (ns)   ± se (ns)\n");
    for (k, v) in o.offsets_s.iter().enumerate() {
        let se =
            o.offsets_std_s.as_ref().and_then(|s| s.get(k)).map_or("–".to_string(), |s| format!("{:.3}", s * 1e9));
        out.push_str(&format!("{k:>4}  {:>7.3}  {se:>9}\n", v * 1e9));
    }
    if let Some(a) = &o.antennas {
        out.push_str(&format!(
            "every antenna: {} difference rows ({} left out with their NLOS link, {} receptions without one)\n",
            a.difference_rows, a.difference_rows_screened, a.receptions_missing
        ));
        out.push_str("node  heading (deg)  o per antenna (ns)\n");
        for (k, (h, os)) in a.headings_rad.iter().zip(&a.offsets_s).enumerate() {
            let per: Vec<String> = os.iter().map(|v| format!("{:.3}", v * 1e9)).collect();
            out.push_str(&format!("{k:>4}  {:>13.1}  {}\n", h.to_degrees(), per.join("  ")));
        }
    }
    // Several logs: each one's links under its name.
    let groups: Vec<(Option<&str>, &[LinkFit])> = match o.layouts.is_empty() {
        true => vec![(None, &o.links)],
        false => o.layouts.iter().map(|l| (Some(l.log.as_str()), l.links.as_slice())).collect(),
    };
    for (name, links) in groups {
        if let Some(name) = name {
            out.push_str(&format!("{name}:\n"));
        }
        link_lines(&mut out, links);
    }
    out
}

/// The link table of [`calibrate_report`].
fn link_lines(out: &mut String, links: &[LinkFit]) {
    out.push_str("link   count  residual (m)  σ (m)   weight  level gap (dB)\n");
    for l in links {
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
}

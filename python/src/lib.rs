//! `catoa._catoa`: the Python face of calib. Every computation is calib's; this file moves
//! numpy arrays in and out and turns calib's typed errors into Python exceptions
//! (`ValueError` for bad data, `OSError` for files).
#![forbid(unsafe_code)]

use calib::features::{AntennaRegisters, FeatureSet, Prf, antenna_features as calib_antenna_features};
use calib::log::{Log, LogError, PairOptions, read_log as calib_read_log, read_positions, train_warm};
use calib::model::{KernelKind, ModelError, ToaSet, TrainSettings, TrainedModel, train_toa as calib_train_toa};
use calib::pipeline::{ApplyOptions, CalibrateOptions, OffsetsFile, PipelineError};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// Two 1-D float arrays (means and variances).
type ArrayPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An error and its causes, each once: "what: why: why's cause".
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(&format!(": {c}"));
        cause = c.source();
    }
    text
}

fn log_error(e: LogError) -> PyErr {
    match e {
        LogError::Io { .. } => PyOSError::new_err(chain(&e)),
        other => value_error(other),
    }
}

fn model_error(e: ModelError) -> PyErr {
    match e {
        ModelError::Io { .. } => PyOSError::new_err(chain(&e)),
        other => value_error(other),
    }
}

fn pipeline_error(e: PipelineError) -> PyErr {
    match e {
        PipelineError::Log(LogError::Io { .. }) | PipelineError::Offsets(calib::pipeline::OffsetsError::Io { .. }) => {
            PyOSError::new_err(chain(&e))
        }
        other => value_error(other),
    }
}

fn prf_of(mhz: u32) -> PyResult<Prf> {
    match mhz {
        16 => Ok(Prf::Mhz16),
        64 => Ok(Prf::Mhz64),
        other => Err(PyValueError::new_err(format!("prf_mhz = {other}: the DW1000 has 16 or 64"))),
    }
}

/// Rows of a 2-D float array, checked to have `dim` columns when given and finite values.
fn rows_of(a: &PyReadonlyArray2<'_, f64>, name: &str, dim: Option<usize>) -> PyResult<Vec<Vec<f64>>> {
    let v = a.as_array();
    if let Some(d) = dim
        && v.ncols() != d
    {
        return Err(PyValueError::new_err(format!("{name} has {} columns, the model takes {d}", v.ncols())));
    }
    for ((r, c), x) in v.indexed_iter() {
        if !x.is_finite() {
            return Err(PyValueError::new_err(format!("{name}[{r}][{c}] = {x}: features must be finite numbers")));
        }
    }
    Ok(v.rows().into_iter().map(|r| r.to_vec()).collect())
}

/// A trained CATOA model of ToA error: ζ(P) = b(P) + v(P), v ~ N(0, exp g(P)) (eqs. 6–7),
/// with the training nodes' offsets o.
#[pyclass(name = "Model", module = "catoa", frozen)]
struct Model {
    inner: TrainedModel,
}

#[pymethods]
impl Model {
    /// Read a model file (JSON) written by `catoa train`, `train_toa`, `train_log` or `save`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        TrainedModel::load(&path).map(|inner| Model { inner }).map_err(model_error)
    }

    /// Write the model file; the bytes are those `catoa train` writes for the same model.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(model_error)
    }

    /// The model as JSON text.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Features per ToA (2 per antenna: P_R, P_F).
    #[getter]
    fn n_features(&self) -> usize {
        self.inner.dim()
    }

    /// o of each training node, s.
    #[getter]
    fn node_offsets_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.node_offsets_s.clone().into_pyarray(py)
    }

    /// The PRF (MHz), antenna count, feature set and feature names the model takes, and the
    /// protocols it was trained on, if it records them.
    #[getter]
    fn data<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(d) = &self.inner.data else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("prf_mhz", if d.prf == Prf::Mhz16 { 16 } else { 64 })?;
        out.set_item("antennas", d.antennas)?;
        out.set_item("feature_set", d.feature_set.name())?;
        out.set_item("features", d.features.clone())?;
        out.set_item("protocols", d.protocols.iter().map(|p| p.to_string()).collect::<Vec<_>>())?;
        Ok(Some(out))
    }

    /// ζ's predictive mean (s) and variance (s²) at each row of `features` (eq. 10): ζ
    /// alone, WITHOUT any node's offset o. A reception's ToA error is ζ + o of its receiver:
    /// use `toa_error(features, node)` for the whole correction.
    fn predict<'py>(&self, py: Python<'py>, features: PyReadonlyArray2<'py, f64>) -> PyResult<ArrayPair<'py>> {
        let rows = rows_of(&features, "features", Some(self.inner.dim()))?;
        let z = py.detach(|| self.inner.predict(&rows)).map_err(value_error)?;
        let mean: Vec<f64> = z.iter().map(|p| p.mean_s).collect();
        let var: Vec<f64> = z.iter().map(|p| p.var_s2).collect();
        Ok((mean.into_pyarray(py), var.into_pyarray(py)))
    }

    /// The whole ToA error of receptions by node `node`: ζ + o_node, s, and its variance,
    /// s² (eq. 10). o is the model's own (a training node's) or, with `offsets`, a cold
    /// start's, whose standard error then adds to the variance.
    #[pyo3(signature = (features, node, offsets = None))]
    fn toa_error<'py>(
        &self,
        py: Python<'py>,
        features: PyReadonlyArray2<'py, f64>,
        node: usize,
        offsets: Option<&Offsets>,
    ) -> PyResult<ArrayPair<'py>> {
        let (all, std) = match offsets {
            Some(o) => (&o.inner.offsets_s, o.inner.offsets_std_s.as_deref()),
            None => (&self.inner.node_offsets_s, None),
        };
        let Some(&o) = all.get(node) else {
            let whose = if offsets.is_some() { "the offsets" } else { "the model (its training nodes)" };
            return Err(PyValueError::new_err(format!(
                "node = {node}: {whose} know nodes 0 to {}",
                all.len() as i64 - 1
            )));
        };
        let o_var = std.and_then(|s| s.get(node)).map_or(0.0, |s| s * s);
        let rows = rows_of(&features, "features", Some(self.inner.dim()))?;
        let z = py.detach(|| self.inner.predict(&rows)).map_err(value_error)?;
        let mean: Vec<f64> = z.iter().map(|p| p.mean_s + o).collect();
        let var: Vec<f64> = z.iter().map(|p| p.var_s2 + o_var).collect();
        Ok((mean.into_pyarray(py), var.into_pyarray(py)))
    }

    fn __repr__(&self) -> String {
        let s = &self.inner.summary;
        format!(
            "catoa.Model({} features, {} + {} inducing points, {} nodes, trained on {} {} samples)",
            self.inner.dim(),
            self.inner.gp.b.inducing(),
            self.inner.gp.g.inducing(),
            self.inner.node_offsets_s.len(),
            s.samples,
            s.objective
        )
    }
}

/// One node's calibrator (eq. 10): corrects the node's RX timestamps with the model and its o.
#[pyclass(name = "OnNodeCalibrator", module = "catoa", frozen)]
struct OnNodeCalibrator {
    inner: calib::calibrator::OnNodeCalibrator,
    offset_s: f64,
}

impl OnNodeCalibrator {
    /// The feature rows, one per timestamp; a ValueError for another column count than the
    /// model's or another row count.
    fn rows(&self, timestamps: usize, features: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec<f64>>> {
        let rows = rows_of(features, "features", Some(self.inner.dim()))?;
        if rows.len() != timestamps {
            return Err(PyValueError::new_err(format!("{timestamps} timestamps but {} feature rows", rows.len())));
        }
        Ok(rows)
    }
}

#[pymethods]
impl OnNodeCalibrator {
    #[new]
    fn new(model: &Model, offset_s: f64) -> PyResult<Self> {
        let inner = calib::calibrator::OnNodeCalibrator::new(&model.inner, offset_s).map_err(model_error)?;
        Ok(OnNodeCalibrator { inner, offset_s })
    }

    /// Calibrated timestamps t̂ − (μ_b + o), s, and their variances, s², for RX timestamps
    /// (s, node's clock) with one feature row each.
    fn calibrate<'py>(
        &self,
        py: Python<'py>,
        rx_timestamp_s: PyReadonlyArray1<'py, f64>,
        features: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<ArrayPair<'py>> {
        let t = rx_timestamp_s.as_array();
        let rows = self.rows(t.len(), &features)?;
        let mut out = Vec::with_capacity(t.len());
        let mut var = Vec::with_capacity(t.len());
        for (k, row) in rows.iter().enumerate() {
            let z = self.inner.zeta(row).map_err(value_error)?;
            out.push(t[k] - (z.mean_s + self.offset_s));
            var.push(z.var_s2);
        }
        Ok((out.into_pyarray(py), var.into_pyarray(py)))
    }

    /// The calibrated timestamps alone, s (the mean-only path: μ_b without either variance,
    /// about a fifth of `calibrate`'s work); `calibrate(...)[0]` to the last bit.
    fn calibrate_mean<'py>(
        &self,
        py: Python<'py>,
        rx_timestamp_s: PyReadonlyArray1<'py, f64>,
        features: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = rx_timestamp_s.as_array();
        let rows = self.rows(t.len(), &features)?;
        let mut out = Vec::with_capacity(t.len());
        for (k, row) in rows.iter().enumerate() {
            out.push(t[k] - (self.inner.zeta_mean_s(row).map_err(value_error)? + self.offset_s));
        }
        Ok(out.into_pyarray(py))
    }
}

/// The columns of a catoa-log (v1 or v2; docs/catoa-log.md) as numpy arrays.
#[pyfunction]
fn read_log<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let log = py.detach(|| calib_read_log(&path)).map_err(log_error)?;
    let out = PyDict::new(py);
    let rows = &log.rows;
    let int = |f: &dyn Fn(&calib::log::LogRow) -> i64| rows.iter().map(f).collect::<Vec<i64>>();
    let opt = |v: Option<u64>| v.map_or(-1, |x| x as i64);
    out.set_item("line", int(&|r| r.line as i64).into_pyarray(py))?;
    out.set_item("period", int(&|r| r.period as i64).into_pyarray(py))?;
    out.set_item("frame", int(&|r| r.frame as i64).into_pyarray(py))?;
    let kinds: Vec<&str> = rows
        .iter()
        .map(|r| match r.kind {
            calib::log::LogFrameKind::Smnr => "smnr",
            calib::log::LogFrameKind::Poll => "poll",
            calib::log::LogFrameKind::Response => "response",
            calib::log::LogFrameKind::Final => "final",
        })
        .collect();
    out.set_item("kind", kinds)?;
    out.set_item("slot", int(&|r| r.slot as i64).into_pyarray(py))?;
    out.set_item("tx_node", int(&|r| r.tx_node as i64).into_pyarray(py))?;
    out.set_item("tx_antenna", int(&|r| r.tx_antenna as i64).into_pyarray(py))?;
    out.set_item("tx_timestamp_ticks", int(&|r| opt(r.tx_timestamp_ticks)).into_pyarray(py))?;
    out.set_item("rx_node", int(&|r| r.rx.map_or(-1, |x| x.0 as i64)).into_pyarray(py))?;
    out.set_item("rx_antenna", int(&|r| r.rx.map_or(-1, |x| x.1 as i64)).into_pyarray(py))?;
    out.set_item("rx_timestamp_ticks", int(&|r| opt(r.rx_timestamp_ticks)).into_pyarray(py))?;
    let reg = |f: &dyn Fn(&calib::log::LogRegisters) -> f64| {
        rows.iter().map(|r| r.registers.as_ref().map_or(f64::NAN, f)).collect::<Vec<f64>>()
    };
    out.set_item("fp_index", reg(&|g| g.fp_index.unwrap_or(f64::NAN)).into_pyarray(py))?;
    out.set_item("fp_ampl1", reg(&|g| g.fp_ampl1).into_pyarray(py))?;
    out.set_item("fp_ampl2", reg(&|g| g.fp_ampl2).into_pyarray(py))?;
    out.set_item("fp_ampl3", reg(&|g| g.fp_ampl3).into_pyarray(py))?;
    out.set_item("std_noise", reg(&|g| g.std_noise).into_pyarray(py))?;
    out.set_item("max_noise", reg(&|g| g.max_noise).into_pyarray(py))?;
    out.set_item("cir_pwr", reg(&|g| g.cir_pwr).into_pyarray(py))?;
    out.set_item("rxpacc", reg(&|g| g.rxpacc).into_pyarray(py))?;
    let ppm: Vec<f64> = rows.iter().map(|r| r.clock_offset_ppm.unwrap_or(f64::NAN)).collect();
    out.set_item("clock_offset_ppm", ppm.into_pyarray(py))?;
    out.set_item("prf_mhz", if log.prf == Prf::Mhz16 { 16 } else { 64 })?;
    out.set_item("reference_antenna", log.reference_antenna)?;
    Ok(out)
}

/// [P_R, P_F] per row (eqs. 4–5) from one antenna's registers.
#[pyfunction]
#[pyo3(signature = (cir_pwr, rxpacc, fp_ampl2, std_noise, prf_mhz = 64))]
fn antenna_features<'py>(
    py: Python<'py>,
    cir_pwr: PyReadonlyArray1<'py, f64>,
    rxpacc: PyReadonlyArray1<'py, f64>,
    fp_ampl2: PyReadonlyArray1<'py, f64>,
    std_noise: PyReadonlyArray1<'py, f64>,
    prf_mhz: u32,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let prf = prf_of(prf_mhz)?;
    let (c, r, f, s) = (cir_pwr.as_array(), rxpacc.as_array(), fp_ampl2.as_array(), std_noise.as_array());
    let n = c.len();
    if r.len() != n || f.len() != n || s.len() != n {
        return Err(PyValueError::new_err(format!(
            "lengths differ: cir_pwr {n}, rxpacc {}, fp_ampl2 {}, std_noise {}",
            r.len(),
            f.len(),
            s.len()
        )));
    }
    let mut out = numpy::ndarray::Array2::<f64>::zeros((n, 2));
    for k in 0..n {
        // P_R and P_F read these four alone.
        let regs = AntennaRegisters {
            cir_pwr: c[k],
            rxpacc: r[k],
            fp_ampl2: f[k],
            std_noise: s[k],
            fp_ampl1: 0.0,
            fp_ampl3: 0.0,
            max_noise: 0.0,
        };
        let p = calib_antenna_features(&regs, prf, 0).map_err(|e| PyValueError::new_err(format!("row {k}: {e}")))?;
        out[(k, 0)] = p[0];
        out[(k, 1)] = p[1];
    }
    Ok(out.into_pyarray(py))
}

/// Training settings from the keywords, checked by calib: a ValueError naming the keyword
/// and its bound.
fn settings(
    inducing_b: usize,
    inducing_g: usize,
    iterations: usize,
    learning_rate: f64,
    batch_size: Option<usize>,
    seed: u64,
) -> PyResult<TrainSettings> {
    let mut s = TrainSettings::default();
    (s.inducing_b, s.inducing_g, s.kernel) = (inducing_b, inducing_g, KernelKind::Ard);
    (s.iterations, s.learning_rate, s.batch_size, s.seed) = (iterations, learning_rate, batch_size, seed);
    s.validate().map_err(value_error)?;
    Ok(s)
}

/// Train ζ on ToAs with known errors (eq. 12): `features` (n, D), `toa_error_s` (n,).
#[pyfunction]
#[pyo3(signature = (features, toa_error_s, *, inducing_b = TrainSettings::default().inducing_b, inducing_g = TrainSettings::default().inducing_g, iterations = TrainSettings::default().iterations, learning_rate = TrainSettings::default().learning_rate, batch_size = None, seed = TrainSettings::default().seed))]
#[allow(clippy::too_many_arguments)]
fn train_toa(
    py: Python<'_>,
    features: PyReadonlyArray2<'_, f64>,
    toa_error_s: PyReadonlyArray1<'_, f64>,
    inducing_b: usize,
    inducing_g: usize,
    iterations: usize,
    learning_rate: f64,
    batch_size: Option<usize>,
    seed: u64,
) -> PyResult<Model> {
    let rows = rows_of(&features, "features", None)?;
    let error_s = toa_error_s.as_array().to_vec();
    if rows.len() != error_s.len() {
        return Err(PyValueError::new_err(format!("{} feature rows but {} errors", rows.len(), error_s.len())));
    }
    let set = ToaSet { node: vec![0; rows.len()], features: rows, error_s, nodes: 1 };
    let cfg = settings(inducing_b, inducing_g, iterations, learning_rate, batch_size, seed)?.config();
    let inner = py.detach(|| calib_train_toa(&cfg, &set, |_| {})).map_err(value_error)?;
    Ok(Model { inner })
}

/// Warm start (eq. 8) on a catoa-log with known positions: the same model, byte for byte, as
/// `catoa train --log LOG --positions POS` with the same settings (`features` as `--features`,
/// `strict` as `--strict`: a ValueError when the links do not close).
#[pyfunction]
#[pyo3(signature = (log_path, positions_path, *, inducing_b = TrainSettings::default().inducing_b, inducing_g = TrainSettings::default().inducing_g, iterations = TrainSettings::default().iterations, learning_rate = TrainSettings::default().learning_rate, batch_size = None, seed = TrainSettings::default().seed, features = "paper", strict = false))]
#[allow(clippy::too_many_arguments)]
fn train_log(
    py: Python<'_>,
    log_path: PathBuf,
    positions_path: PathBuf,
    inducing_b: usize,
    inducing_g: usize,
    iterations: usize,
    learning_rate: f64,
    batch_size: Option<usize>,
    seed: u64,
    features: &str,
    strict: bool,
) -> PyResult<Model> {
    let s = settings(inducing_b, inducing_g, iterations, learning_rate, batch_size, seed)?;
    let features: FeatureSet = features.parse().map_err(|e| PyValueError::new_err(format!("features: {e}")))?;
    py.detach(|| -> PyResult<Model> {
        let log = calib_read_log(&log_path).map_err(log_error)?;
        let positions = read_positions(&positions_path).map_err(log_error)?;
        let mut options = PairOptions::default();
        options.features = features;
        let (inner, on) = train_warm(&log, &positions, &s, &options, |_| {}).map_err(value_error)?;
        if strict && !on.closure.closes() {
            return Err(PyValueError::new_err(format!("strict: {}", on.closure)));
        }
        Ok(Model { inner })
    })
}

/// A cold start's result, the offsets file `catoa calibrate` writes and `catoa apply` and
/// `catoa run --offsets` read: each node's o with its standard error, positions, every
/// link's part in the fit and the quality review's concerns.
#[pyclass(name = "Offsets", module = "catoa", frozen)]
struct Offsets {
    inner: OffsetsFile,
}

#[pymethods]
impl Offsets {
    /// Read an offsets file written by `catoa calibrate` or `save`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        OffsetsFile::load(&path).map(|inner| Offsets { inner }).map_err(|e| pipeline_error(e.into()))
    }

    /// Write the offsets file (whole or not at all); `catoa apply --offsets` reads it.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(|e| pipeline_error(e.into()))
    }

    /// The file's JSON text.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// o per node, s.
    #[getter]
    fn offsets_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.offsets_s.clone().into_pyarray(py)
    }

    /// Each o's standard error, s, or None when the fit left no degree of freedom.
    #[getter]
    fn offsets_std_s<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.offsets_std_s.clone().map(|v| v.into_pyarray(py))
    }

    /// Positions (n, dim), m, in an arbitrary frame (the first log's with several).
    #[getter]
    fn positions_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        positions_array(py, &self.inner.positions_m, self.inner.dim)
    }

    /// The dimension fitted (2 or 3).
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim
    }

    /// Whether the fit converged.
    #[getter]
    fn converged(&self) -> bool {
        self.inner.converged
    }

    /// The quality review's concerns, as text.
    #[getter]
    fn concerns(&self) -> Vec<String> {
        self.inner.concerns.iter().map(|c| c.to_string()).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "catoa.Offsets({} nodes, {}-D, link residual {:.3} m RMS, {} concern(s))",
            self.inner.offsets_s.len(),
            self.inner.dim,
            self.inner.link_residual_rms_m,
            self.inner.concerns.len()
        )
    }
}

/// Read the logs, each whole.
fn read_logs(paths: &[PathBuf]) -> PyResult<Vec<Log>> {
    paths.iter().map(|p| calib_read_log(p).map_err(log_error)).collect()
}

/// Cold start (eq. 9) of the nodes in one or several catoa-logs with a saved model: calib's
/// pipeline, the one `catoa calibrate --log` runs, so `save` writes the bytes it writes.
/// Several logs are the same nodes in several layouts (node k of every log the same node).
/// `antennas_m` (each antenna's body-frame [x, y], m, in antenna order, one log only): the
/// all-antenna cold start. `strict`: a ValueError when the quality gate raises a concern.
#[pyfunction]
#[pyo3(signature = (model, log_paths, *, antennas_m = None, strict = false))]
fn calibrate(
    py: Python<'_>,
    model: &Model,
    log_paths: Vec<PathBuf>,
    antennas_m: Option<Vec<[f64; 2]>>,
    strict: bool,
) -> PyResult<Offsets> {
    let mut options = CalibrateOptions::default();
    options.antennas_m = antennas_m;
    options.strict = strict;
    py.detach(|| {
        let logs = read_logs(&log_paths)?;
        let r = calib::pipeline::calibrate_logs(&model.inner, &logs, &options).map_err(pipeline_error)?;
        Ok(Offsets { inner: r.offsets })
    })
}

/// The common keys of `cold_start` and `cold_start_layouts`.
fn offsets_dict<'py>(py: Python<'py>, o: &OffsetsFile) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("offsets_s", o.offsets_s.clone().into_pyarray(py))?;
    out.set_item("offsets_std_s", o.offsets_std_s.clone().map(|v| v.into_pyarray(py)))?;
    out.set_item("dim", o.dim)?;
    out.set_item("converged", o.converged)?;
    out.set_item("iterations", o.iterations)?;
    out.set_item("measurement_residual_rms_m", o.measurement_residual_rms_m)?;
    out.set_item("link_residual_rms_m", o.link_residual_rms_m)?;
    out.set_item("nlos_pairs", o.nlos_pairs)?;
    out.set_item("concerns", o.concerns.iter().map(|c| c.to_string()).collect::<Vec<String>>())?;
    Ok(out)
}

/// Cold start (eq. 9) of the nodes in a catoa-log, as `calibrate(model, [log_path])`, as a
/// dict: `offsets_s`, `offsets_std_s`, `positions_m` (n, dim), `dim`, `converged`,
/// `iterations`, `measurement_residual_rms_m`, `link_residual_rms_m`, `nlos_pairs`,
/// `concerns`; with `antennas_m` also `headings_rad` and `antenna_offsets_s` (nodes ×
/// antennas).
#[pyfunction]
#[pyo3(signature = (model, log_path, antennas_m=None))]
fn cold_start<'py>(
    py: Python<'py>,
    model: &Model,
    log_path: PathBuf,
    antennas_m: Option<Vec<[f64; 2]>>,
) -> PyResult<Bound<'py, PyDict>> {
    let o = calibrate(py, model, vec![log_path], antennas_m, false)?.inner;
    let out = offsets_dict(py, &o)?;
    out.set_item("positions_m", positions_array(py, &o.positions_m, o.dim))?;
    if let Some(a) = &o.antennas {
        out.set_item("headings_rad", a.headings_rad.clone().into_pyarray(py))?;
        let cols = a.offsets_s.first().map_or(0, Vec::len);
        let mut m = numpy::ndarray::Array2::<f64>::zeros((a.offsets_s.len(), cols));
        for (n, row) in a.offsets_s.iter().enumerate() {
            for (k, v) in row.iter().enumerate().take(cols) {
                m[(n, k)] = *v;
            }
        }
        out.set_item("antenna_offsets_s", m.into_pyarray(py))?;
    }
    Ok(out)
}

/// Positions as an (n, dim) array.
fn positions_array<'py>(py: Python<'py>, positions_m: &[Vec<f64>], dim: usize) -> Bound<'py, PyArray2<f64>> {
    let mut pos = numpy::ndarray::Array2::<f64>::zeros((positions_m.len(), dim));
    for (k, p) in positions_m.iter().enumerate() {
        for d in 0..dim.min(p.len()) {
            pos[(k, d)] = p[d];
        }
    }
    pos.into_pyarray(py)
}

/// Cold start of the same nodes from several catoa-logs, as `calibrate(model, log_paths)`,
/// as a dict: the keys of `cold_start`, with `positions_m` one (n, dim) array per log.
#[pyfunction]
fn cold_start_layouts<'py>(py: Python<'py>, model: &Model, log_paths: Vec<PathBuf>) -> PyResult<Bound<'py, PyDict>> {
    let o = calibrate(py, model, log_paths, None, false)?.inner;
    let out = offsets_dict(py, &o)?;
    let positions: Vec<Bound<'py, PyArray2<f64>>> = match o.layouts.is_empty() {
        true => vec![positions_array(py, &o.positions_m, o.dim)],
        false => o.layouts.iter().map(|l| positions_array(py, &l.positions_m, o.dim)).collect(),
    };
    out.set_item("positions_m", positions)?;
    Ok(out)
}

/// Calibrate every pair of a catoa-log with the model and `offsets` (None: the model's own
/// training nodes'), as `catoa apply` does, to the same bits: a dict of arrays `period`, `i`,
/// `j`, `raw_range_m`, `calibrated_range_m`, `calibrated_sigma_m` (and `true_range_m` with
/// `positions_path`), `skipped` (pairs not corrected, by reason), with positions the raw and
/// calibrated `rmse_m`; with `localize`, `localized` (period, node, x_m, y_m, z_m arrays)
/// and `localization_failures` (period → why).
#[pyfunction]
#[pyo3(signature = (model, offsets, log_path, *, positions_path = None, localize = false))]
fn apply<'py>(
    py: Python<'py>,
    model: &Model,
    offsets: Option<&Offsets>,
    log_path: PathBuf,
    positions_path: Option<PathBuf>,
    localize: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let r = py.detach(|| -> PyResult<calib::pipeline::Applied> {
        let log = calib_read_log(&log_path).map_err(log_error)?;
        let positions = positions_path.as_deref().map(read_positions).transpose().map_err(log_error)?;
        let o = offsets.map(|o| &o.inner);
        calib::pipeline::apply(&model.inner, o, &log, positions.as_ref(), &ApplyOptions::localizing(localize))
            .map_err(pipeline_error)
    })?;
    let out = PyDict::new(py);
    let col = |f: &dyn Fn(&calib::pipeline::AppliedRange) -> f64| r.ranges.iter().map(f).collect::<Vec<f64>>();
    let int = |f: &dyn Fn(&calib::pipeline::AppliedRange) -> i64| r.ranges.iter().map(f).collect::<Vec<i64>>();
    out.set_item("period", int(&|x| x.period as i64).into_pyarray(py))?;
    out.set_item("i", int(&|x| x.i as i64).into_pyarray(py))?;
    out.set_item("j", int(&|x| x.j as i64).into_pyarray(py))?;
    out.set_item("raw_range_m", col(&|x| x.raw_range_m).into_pyarray(py))?;
    out.set_item("calibrated_range_m", col(&|x| x.calibrated_range_m).into_pyarray(py))?;
    out.set_item("calibrated_sigma_m", col(&|x| x.calibrated_sigma_m).into_pyarray(py))?;
    if let Some((raw, cal)) = &r.errors {
        out.set_item("true_range_m", col(&|x| x.true_range_m.unwrap_or(f64::NAN)).into_pyarray(py))?;
        let rmse = PyDict::new(py);
        rmse.set_item("raw", raw.rmse)?;
        rmse.set_item("calibrated", cal.rmse)?;
        out.set_item("rmse_m", rmse)?;
    }
    let skipped = PyDict::new(py);
    for (reason, n) in &r.skipped {
        skipped.set_item(*reason, *n)?;
    }
    out.set_item("skipped", skipped)?;
    if let Some(fixes) = &r.localized {
        let (mut period, mut node, mut xyz) = (Vec::new(), Vec::new(), [Vec::new(), Vec::new(), Vec::new()]);
        for (p, l) in &fixes.fixes {
            for (k, pos) in l.positions_m.iter().enumerate() {
                period.push(*p as i64);
                node.push(k as i64);
                for (d, axis) in xyz.iter_mut().enumerate() {
                    axis.push(pos.get(d).copied().unwrap_or(0.0));
                }
            }
        }
        let loc = PyDict::new(py);
        loc.set_item("period", period.into_pyarray(py))?;
        loc.set_item("node", node.into_pyarray(py))?;
        let [x, y, z] = xyz;
        loc.set_item("x_m", x.into_pyarray(py))?;
        loc.set_item("y_m", y.into_pyarray(py))?;
        loc.set_item("z_m", z.into_pyarray(py))?;
        out.set_item("localized", loc)?;
        let failures = PyDict::new(py);
        for (p, why) in &fixes.failures {
            failures.set_item(*p, why)?;
        }
        out.set_item("localization_failures", failures)?;
    }
    Ok(out)
}

/// The rows of a directory in the outdoor static UWB dataset's layout
/// (`height_<cm>cm/<m>m.csv`), imported by calib exactly as `catoa dataset eval` imports them:
/// geometry, the device's range, the registers and the features [P_R, P_F]; and the import
/// report (rows skipped by reason).
#[pyfunction]
fn read_outdoor_static<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    use calib::dataset::outdoor::{DatasetError, import_dir};
    let (rows, report) = py.detach(|| import_dir(&dir)).map_err(|e| match e {
        DatasetError::Io { .. } => PyOSError::new_err(e.to_string()),
        other => value_error(other),
    })?;
    let out = PyDict::new(py);
    let col = |f: &dyn Fn(&calib::dataset::outdoor::OutdoorRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    out.set_item("anchor_height_m", col(&|r| r.anchor_height_m).into_pyarray(py))?;
    out.set_item("horizontal_m", col(&|r| r.horizontal_m).into_pyarray(py))?;
    out.set_item("true_range_m", col(&|r| r.true_range_m).into_pyarray(py))?;
    out.set_item("device_range_m", col(&|r| r.device_range_m).into_pyarray(py))?;
    out.set_item("cir_pwr", col(&|r| r.registers.cir_pwr).into_pyarray(py))?;
    out.set_item("rxpacc", col(&|r| r.registers.rxpacc).into_pyarray(py))?;
    out.set_item("fp_ampl2", col(&|r| r.registers.fp_ampl2).into_pyarray(py))?;
    out.set_item("std_noise", col(&|r| r.registers.std_noise).into_pyarray(py))?;
    let mut features = numpy::ndarray::Array2::<f64>::zeros((rows.len(), 2));
    for (k, r) in rows.iter().enumerate() {
        features[(k, 0)] = r.features[0];
        features[(k, 1)] = r.features[1];
    }
    out.set_item("features", features.into_pyarray(py))?;
    out.set_item("file", rows.iter().map(|r| r.file.clone()).collect::<Vec<String>>())?;
    out.set_item("line", rows.iter().map(|r| r.line as i64).collect::<Vec<i64>>().into_pyarray(py))?;
    out.set_item("skipped", report.skipped.clone())?;
    Ok(out)
}

/// The compiled part of the `catoa` package.
#[pymodule]
fn _catoa(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_class::<OnNodeCalibrator>()?;
    m.add_class::<Offsets>()?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(apply, m)?)?;
    m.add_function(wrap_pyfunction!(read_log, m)?)?;
    m.add_function(wrap_pyfunction!(antenna_features, m)?)?;
    m.add_function(wrap_pyfunction!(train_toa, m)?)?;
    m.add_function(wrap_pyfunction!(train_log, m)?)?;
    m.add_function(wrap_pyfunction!(cold_start, m)?)?;
    m.add_function(wrap_pyfunction!(cold_start_layouts, m)?)?;
    m.add_function(wrap_pyfunction!(read_outdoor_static, m)?)?;
    m.add("SPEED_OF_LIGHT_MPS", calib::SPEED_OF_LIGHT_MPS)?;
    Ok(())
}

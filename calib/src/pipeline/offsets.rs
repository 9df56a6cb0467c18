//! The offsets file: a cold start's result as `catoa calibrate` and `catoa.Offsets.save`
//! write it and `catoa apply`, `catoa run --offsets` and `catoa.Offsets.load` read it.

use crate::cold_start::{Concern, LinkFit};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The `format` of an offsets file.
pub const OFFSETS_FORMAT: &str = "catoa-offsets";
/// The version written and read.
pub const OFFSETS_VERSION: u32 = 1;

/// Why an offsets file cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum OffsetsError {
    /// The file could not be read or written.
    #[error("{}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The text is not an offsets file.
    #[error("{file}: not an offsets file: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What the parser says (line and column).
        message: String,
    },
    /// Another format or version.
    #[error("{file}: format {format} v{version} is not {OFFSETS_FORMAT} v{OFFSETS_VERSION}")]
    Version {
        /// The file.
        file: String,
        /// Its format.
        format: String,
        /// Its version.
        version: u32,
    },
    /// The parts do not fit together.
    #[error("{file}: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// A cold start's result: each node's o with its standard error, positions, every link's
/// part in the fit and the quality review.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OffsetsFile {
    /// [`OFFSETS_FORMAT`].
    pub format: String,
    /// [`OFFSETS_VERSION`].
    pub format_version: u32,
    /// o per node, s.
    pub offsets_s: Vec<f64>,
    /// Standard error of each o, s (see [`crate::cold_start::ColdStartResult::offsets_std_s`]);
    /// absent when the fit leaves no degree of freedom.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offsets_std_s: Option<Vec<f64>>,
    /// Estimated positions (arbitrary frame), m.
    pub positions_m: Vec<Vec<f64>>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// Whether the fit converged.
    pub converged: bool,
    /// RMS over every measurement of fitted minus ζ-corrected range, m; absent for a cold
    /// start over several layouts, which pools each pair's periods before fitting.
    #[serde(default, alias = "residual_rms_m", skip_serializing_if = "Option::is_none")]
    pub measurement_residual_rms_m: Option<f64>,
    /// RMS over the links (every layout's) of each pair's pooled residual
    /// ([`LinkFit::residual_m`]), m.
    #[serde(default)]
    pub link_residual_rms_m: f64,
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
    /// With several logs (the same nodes in several layouts: docs/cold-start.md, "Several
    /// layouts"), each log's positions and links; `positions_m` and `links` above are then
    /// the first log's.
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

impl OffsetsFile {
    /// The file as JSON text (floats round-trip exactly).
    pub fn to_json(&self) -> String {
        // Plain data with string keys: serde_json cannot fail on it.
        serde_json::to_string_pretty(self).expect("an offsets file serialises")
    }

    /// Parse and check an offsets file; `file` names it in errors.
    ///
    /// Returns an error if the text is not an offsets file, has another format or version, or
    /// its parts do not fit together (a non-finite or missing o, standard errors or positions
    /// of another count).
    pub fn from_json(text: &str, file: &str) -> Result<Self, OffsetsError> {
        let o: OffsetsFile = serde_json::from_str(text)
            .map_err(|e| OffsetsError::Parse { file: file.to_string(), message: e.to_string() })?;
        if o.format != OFFSETS_FORMAT || o.format_version != OFFSETS_VERSION {
            return Err(OffsetsError::Version { file: file.into(), format: o.format, version: o.format_version });
        }
        o.check().map_err(|message| OffsetsError::Invalid { file: file.into(), message })?;
        Ok(o)
    }

    /// What is wrong with the file's parts, if anything.
    fn check(&self) -> Result<(), String> {
        let n = self.offsets_s.len();
        if n == 0 {
            return Err("no offsets".into());
        }
        if let Some(k) = self.offsets_s.iter().position(|o| !o.is_finite()) {
            return Err(format!("offsets_s[{k}] is not a finite number"));
        }
        if let Some(std) = &self.offsets_std_s {
            if std.len() != n {
                return Err(format!("{} standard errors for {n} offsets", std.len()));
            }
            if let Some(k) = std.iter().position(|s| !(s.is_finite() && *s >= 0.0)) {
                return Err(format!("offsets_std_s[{k}] is not a finite number ≥ 0"));
            }
        }
        if !self.positions_m.is_empty() && self.positions_m.len() != n {
            return Err(format!("{} positions for {n} offsets", self.positions_m.len()));
        }
        Ok(())
    }

    /// Write the file whole or not at all (a temporary beside it, renamed into place).
    ///
    /// Returns an error if it cannot be written.
    pub fn save(&self, path: &Path) -> Result<(), OffsetsError> {
        crate::files::write_atomically(path, self.to_json().as_bytes())
            .map_err(|(path, source)| OffsetsError::Io { path, source })
    }

    /// Read an offsets file.
    ///
    /// Returns an error if it cannot be read or [`OffsetsFile::from_json`] refuses it.
    pub fn load(path: &Path) -> Result<Self, OffsetsError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| OffsetsError::Io { path: path.to_path_buf(), source })?;
        Self::from_json(&text, &path.display().to_string())
    }
}

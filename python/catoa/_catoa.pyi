"""Type stubs of the compiled part of ``catoa`` (python/src/lib.rs)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "PathLike[str]"]
_F1 = npt.NDArray[np.float64]
_F2 = npt.NDArray[np.float64]

SPEED_OF_LIGHT_MPS: float

class Model:
    """A trained CATOA model of ToA error (eqs. 6-7) with its training nodes' offsets."""

    @staticmethod
    def load(path: _Path) -> "Model":
        """Read a model file written by ``catoa train``, ``train_toa``, ``train_log`` or ``save``.

        Raises OSError if it cannot be read, ValueError if it is not a valid model."""
    def save(self, path: _Path) -> None:
        """Write the model file (the same bytes ``catoa train`` writes for the same model)."""
    def to_json(self) -> str:
        """The model file's text."""
    @property
    def n_features(self) -> int:
        """Features per ToA: P_R and P_F of each antenna (eqs. 4-5)."""
    @property
    def node_offsets_s(self) -> _F1:
        """o of each training node, s."""
    @property
    def data(self) -> Optional[Dict[str, Any]]:
        """``{"prf_mhz", "antennas", "feature_set", "features"}`` the model takes, and ``"protocols"``
        it was trained on (``"smnr"``, ``"ss_twr"``, ``"ds_twr"``), when recorded."""
    def predict(self, features: _F2) -> Tuple[_F1, _F1]:
        """zeta's predictive mean (s) and variance (s^2) per row of ``features`` (n, n_features), eq. 10.

        zeta ALONE, without any node's offset o: a reception's ToA error is zeta + o of its
        receiver. Subtracting ``predict``'s mean alone leaves o in the error (on the shipped
        outdoor logs, worse than one constant); use ``toa_error(features, node)`` for the
        whole correction. Raises ValueError if the column count is not ``n_features`` or a
        feature is not finite."""
    def toa_error(self, features: _F2, node: int, offsets: Optional["Offsets"] = None) -> Tuple[_F1, _F1]:
        """The whole ToA error of receptions by ``node``: zeta + o_node (s) and its variance
        (s^2), eq. 10. o is the model's own training node's, or with ``offsets`` a cold
        start's (its standard error adds to the variance). Subtract the mean from the
        timestamps (or c times it from ranges). Raises ValueError for a node the offsets do
        not know, and as ``predict`` does."""

class OnNodeCalibrator:
    """One node's calibrator: t - (mu_b + o) and its variance (eq. 10)."""

    def __init__(self, model: Model, offset_s: float) -> None:
        """Raises ValueError if ``offset_s`` is not finite."""
    def calibrate(self, rx_timestamp_s: _F1, features: _F2) -> Tuple[_F1, _F1]:
        """Calibrated timestamps (s) and their variances (s^2), one feature row per timestamp."""
    def calibrate_mean(self, rx_timestamp_s: _F1, features: _F2) -> _F1:
        """The calibrated timestamps (s) alone, without the variances: ``calibrate(...)[0]`` to the
        last bit, about a fifth of the work. Raises ValueError as ``calibrate`` does."""

def read_log(path: _Path) -> Dict[str, Any]:
    """The columns of a catoa-log (v1 or v2) as numpy arrays.

    Integer columns are int64, with -1 where the log leaves a field empty (``tx_timestamp_ticks``,
    ``rx_node``, ``rx_antenna``, ``rx_timestamp_ticks``); registers are float64, NaN where the
    radio gave no diagnostics; ``kind`` is a list of str; ``line`` is each row's line in the file;
    ``clock_offset_ppm`` (v2) is float64, NaN where not logged; ``prf_mhz`` and
    ``reference_antenna`` are ints. Raises ValueError naming file, line and
    column for a malformed log, OSError if it cannot be read."""

def antenna_features(
    cir_pwr: _F1, rxpacc: _F1, fp_ampl2: _F1, std_noise: _F1, prf_mhz: int = 64
) -> _F2:
    """[P_R, P_F] per row (n, 2), eqs. 4-5. Raises ValueError naming the row of a register that is not positive."""

def train_toa(
    features: _F2,
    toa_error_s: _F1,
    *,
    inducing_b: int = 16,
    inducing_g: int = 8,
    iterations: int = 800,
    learning_rate: float = 0.02,
    batch_size: Optional[int] = None,
    seed: int = 0,
) -> Model:
    """Train zeta on ToAs with known errors (eq. 12). The constant part of the error is shared
    between b and the one offset ``node_offsets_s[0]``: predict the error as
    ``model.toa_error(features, 0)``. The defaults are calib's ``TrainSettings``. Raises
    ValueError naming the keyword and its bound for a setting out of bounds (inducing counts
    1-512, iterations 1-1000000, a finite learning rate above 0, a batch size of at least 1),
    and naming the entry for a feature or target that is not finite."""

def train_log(
    log_path: _Path,
    positions_path: _Path,
    *,
    inducing_b: int = 16,
    inducing_g: int = 8,
    iterations: int = 800,
    learning_rate: float = 0.02,
    batch_size: Optional[int] = None,
    seed: int = 0,
    features: str = "paper",
    strict: bool = False,
) -> Model:
    """Warm start (eq. 8) on a catoa-log with known reference-antenna positions, as
    ``catoa train --log LOG --positions POS`` (byte-identical model for the same settings).
    ``features``: the set per antenna, ``"paper"`` (P_R, P_F), ``"leading-edge"``,
    ``"level-gap"``, ``"noise"`` or ``"all"``, as ``--features``; the model records it and
    ``calibrate`` forms the log's features under it. Settings are checked as in ``train_toa``.
    ``strict``: a ValueError when the links do not close (the closure gate, docs/cold-start.md:
    per-node offsets cannot serve the network), as ``--strict``."""

class Offsets:
    """A cold start's result, the offsets file ``catoa calibrate`` writes and ``catoa apply``
    reads: each node's o with its standard error, positions, the fit and the quality review."""

    @staticmethod
    def load(path: _Path) -> "Offsets":
        """Read an offsets file. Raises OSError if it cannot be read, ValueError if it is not a
        valid offsets file."""
    def save(self, path: _Path) -> None:
        """Write the offsets file (whole or not at all): ``catoa apply --offsets`` reads it."""
    def to_json(self) -> str:
        """The file's text."""
    @property
    def offsets_s(self) -> _F1:
        """o per node, s."""
    @property
    def offsets_std_s(self) -> Optional[_F1]:
        """Each o's standard error, s; None when the fit left no degree of freedom."""
    @property
    def positions_m(self) -> _F2:
        """Positions (n, dim), m, arbitrary frame (the first log's with several)."""
    @property
    def dim(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def concerns(self) -> List[str]:
        """The quality review's concerns."""

def calibrate(
    model: Model,
    log_paths: Sequence[_Path],
    *,
    antennas_m: Optional[Sequence[Sequence[float]]] = None,
    strict: bool = False,
) -> Offsets:
    """Cold start (eq. 9) of the nodes in one or several catoa-logs (SM-NR pairs, SS-TWR and
    DS-TWR exchanges alike): the pipeline
    ``catoa calibrate --log`` runs, so ``save`` writes the bytes it writes. Several logs are
    the same nodes in several layouts (node k of every log the same node). ``antennas_m``
    (one log only): the all-antenna cold start. ``strict``: ValueError when the quality gate
    raises a concern."""

def cold_start(
    model: Model, log_path: _Path, antennas_m: Optional[Sequence[Sequence[float]]] = None
) -> Dict[str, Any]:
    """``calibrate(model, [log_path])`` as a dict: ``offsets_s``, ``offsets_std_s`` (or None),
    ``positions_m`` (n, dim), ``dim``, ``converged``, ``iterations``,
    ``measurement_residual_rms_m`` (over every measurement), ``link_residual_rms_m`` (over
    each pair's pooled residual), ``nlos_pairs``, ``concerns`` (list of str). With
    ``antennas_m`` also ``headings_rad`` (n) and ``antenna_offsets_s`` (n, antennas)."""

def cold_start_layouts(model: Model, log_paths: Sequence[_Path]) -> Dict[str, Any]:
    """``calibrate(model, log_paths)`` as a dict: the keys of ``cold_start`` with
    ``positions_m`` one (n, dim) array per log (``measurement_residual_rms_m`` is None: the
    fit pools each pair's periods)."""

def apply(
    model: Model,
    offsets: Optional[Offsets],
    log_path: _Path,
    *,
    positions_path: Optional[_Path] = None,
    localize: bool = False,
) -> Dict[str, Any]:
    """Calibrate every pair and two-way exchange of a catoa-log with the model and the offsets (None: the model's
    own training nodes'), as ``catoa apply`` does, to the same bits: arrays ``period``, ``i``,
    ``j``, ``raw_range_m``, ``calibrated_range_m``, ``calibrated_sigma_m`` (and
    ``true_range_m`` and ``rmse_m`` {"raw", "calibrated"} with ``positions_path``),
    ``skipped`` (by reason); with ``localize``, ``localized`` (arrays ``period``, ``node``,
    ``x_m``, ``y_m``, ``z_m``) and ``localization_failures`` (period -> why)."""

def read_outdoor_static(dir: _Path) -> Dict[str, Any]:
    """Rows of the outdoor static UWB dataset's layout (``height_<cm>cm/<m>m.csv``), imported as
    ``catoa dataset eval`` imports them: ``anchor_height_m``, ``horizontal_m``, ``true_range_m``,
    ``device_range_m``, the registers, ``features`` (n, 2), ``file`` and ``line`` per row, and
    ``skipped`` (rows left out, by reason)."""

"""CATOA calibration of UWB (DW1000) timestamps, from Python.

One heteroscedastic Gaussian-process model of ToA error shared by every node, plus one
offset o per node, trained warm (positions known, eq. 8) or on ToAs with known errors
(eq. 12), cold-started on new nodes (eq. 9) and applied on each node (eq. 10). Every
computation is the Rust library ``calib``'s; this package moves numpy arrays in and out.

Logs are ``catoa-log`` v1 CSV files (docs/catoa-log.md in the repository); a simulated
``trace.csv`` is one.

>>> import catoa
>>> model = catoa.train_log("trace.csv", "nodes.csv")          # doctest: +SKIP
>>> offsets = catoa.calibrate(model, ["new-robots.csv"])        # doctest: +SKIP
>>> offsets.save("offsets.json")                                # doctest: +SKIP
>>> ranges = catoa.apply(model, offsets, "new-robots.csv")      # doctest: +SKIP
>>> cal = catoa.OnNodeCalibrator(model, offsets.offsets_s[3])   # doctest: +SKIP
"""

from ._catoa import (
    SPEED_OF_LIGHT_MPS,
    Model,
    Offsets,
    OnNodeCalibrator,
    antenna_features,
    apply,
    calibrate,
    cold_start,
    cold_start_layouts,
    read_log,
    read_outdoor_static,
    train_log,
    train_toa,
)

__all__ = [
    "SPEED_OF_LIGHT_MPS",
    "Model",
    "Offsets",
    "OnNodeCalibrator",
    "antenna_features",
    "apply",
    "calibrate",
    "cold_start",
    "cold_start_layouts",
    "read_log",
    "read_outdoor_static",
    "train_log",
    "train_toa",
]

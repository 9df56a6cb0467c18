"""The Python API against the CLI and the library's own results.

Needs the `catoa` binary (CATOA_BIN, default target/release/catoa of the repository) to make
the simulated logs and the models it is compared with; `.ci/run` builds it first.
"""

import csv
import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

import catoa

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("CATOA_BIN", REPO / "target" / "release" / "catoa"))
C = catoa.SPEED_OF_LIGHT_MPS


def run(*args):
    out = subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """A short simulated run of eight 4-antenna DW1000 robots: its trace is a catoa-log."""
    d = tmp_path_factory.mktemp("sim")
    run("run", REPO / "scenarios/dw1000-smnr.toml", "--set", "periods=40", "--out", d / "run")
    return d / "run"


def test_read_log_gives_the_columns(sim):
    log = catoa.read_log(sim / "trace.csv")
    with open(sim / "trace.csv") as f:
        assert f.readline().startswith("# catoa-log v1 prf_mhz=64")
        rows = list(csv.DictReader(f))
    assert len(log["period"]) == len(rows)
    assert log["prf_mhz"] == 64 and log["reference_antenna"] == 0
    assert log["kind"][0] == rows[0]["kind"] == "smnr"
    rx = np.array([int(r["rx_timestamp_ticks"]) if r["rx_timestamp_ticks"] else -1 for r in rows])
    assert np.array_equal(log["rx_timestamp_ticks"], rx)
    cir = np.array([float(r["cir_pwr"]) if r["cir_pwr"] else np.nan for r in rows])
    assert np.array_equal(log["cir_pwr"], cir, equal_nan=True)
    assert log["line"][0] == 3


def test_antenna_features_match_the_formulas():
    # P_R = 10 log10(C 2^17 / N^2) - A (A = 121.74 at 64 MHz, 113.77 at 16), P_F = 20 log10(F2 / sigma).
    p = catoa.antenna_features(np.array([65536.0]), np.array([1024.0]), np.array([5000.0]), np.array([100.0]))
    assert p.shape == (1, 2)
    assert abs(p[0, 0] - (10 * np.log10(65536 * 2**17 / 1024**2) - 121.74)) < 1e-12
    assert abs(p[0, 1] - 20 * np.log10(50)) < 1e-12
    p16 = catoa.antenna_features(np.array([65536.0]), np.array([1024.0]), np.array([5000.0]), np.array([100.0]), prf_mhz=16)
    assert abs(p16[0, 0] - p[0, 0] - (121.74 - 113.77)) < 1e-9
    with pytest.raises(ValueError, match="row 1: antenna 0: STD_NOISE = 0"):
        catoa.antenna_features(np.ones(2) * 65536, np.ones(2) * 1024, np.ones(2) * 5000, np.array([100.0, 0.0]))


def test_a_richer_feature_set_is_the_cli_model_byte_for_byte(sim, tmp_path):
    cli = tmp_path / "cli-all.json"
    run("train", "--log", sim / "trace.csv", "--positions", sim / "nodes.csv", "--iterations", "60",
        "--features", "all", "--out", cli)
    model = catoa.train_log(sim / "trace.csv", sim / "nodes.csv", iterations=60, features="all")
    py = tmp_path / "py-all.json"
    model.save(py)
    assert py.read_bytes() == cli.read_bytes()
    assert model.n_features == 24 and model.data["feature_set"] == "all"
    assert model.data["features"][:3] == ["P_R[0]", "P_F[0]", "f1_over_f2_db[0]"]
    # The cold start forms the log's features under the model's set.
    assert len(catoa.cold_start(model, sim / "trace.csv")["offsets_s"]) == 8
    with pytest.raises(ValueError, match="the sets are paper, leading-edge"):
        catoa.train_log(sim / "trace.csv", sim / "nodes.csv", iterations=5, features="best")


def test_train_log_is_the_cli_model_byte_for_byte(sim, tmp_path):
    cli = tmp_path / "cli.json"
    run("train", "--log", sim / "trace.csv", "--positions", sim / "nodes.csv", "--iterations", "120", "--out", cli)
    model = catoa.train_log(sim / "trace.csv", sim / "nodes.csv", iterations=120)
    py = tmp_path / "py.json"
    model.save(py)
    assert py.read_bytes() == cli.read_bytes()
    assert model.n_features == 8 and model.data["antennas"] == 4 and model.data["prf_mhz"] == 64
    # Each loads the other's, and predicts the same.
    again = catoa.Model.load(cli)
    x = np.array([[-80.0, 30.0] * 4, [-90.0, 20.0] * 4])
    assert np.array_equal(again.predict(x)[0], model.predict(x)[0])
    # And the CLI applies the Python model.
    run("apply", py, "--log", sim / "trace.csv", "--out", tmp_path / "ranges.csv")
    assert (tmp_path / "ranges.csv").read_text().startswith("period,i,j,raw_range_m,calibrated_range_m")


def test_train_toa_on_four_folds_gives_the_cli_cv_rmse_on_the_fifth(tmp_path):
    # `catoa dataset eval`: heights sorted, the k-th in fold k mod 5; catoa trains per ToA
    # (batch 4096, 800 steps, 16 + 8 inducing) and corrects raw - c (mu_b + o).
    data = REPO / "data/uwb-outdoor-static"
    out = tmp_path / "cv"
    run("dataset", "eval", data, "--out", out)
    with open(out / "folds.csv") as f:
        cli = {int(r["fold"]): float(r["rmse_m"]) for r in csv.DictReader(f) if r["method"] == "catoa"}
    rows = catoa.read_outdoor_static(data)
    heights = np.unique(rows["anchor_height_m"])
    fold_of = {h: k % 5 for k, h in enumerate(heights)}
    fold = np.array([fold_of[h] for h in rows["anchor_height_m"]])
    err_s = (rows["device_range_m"] - rows["true_range_m"]) / C
    test_fold = 2
    train, test = fold != test_fold, fold == test_fold
    model = catoa.train_toa(rows["features"][train], err_s[train], batch_size=4096)
    mean_s, var_s2 = model.predict(rows["features"][test])
    o = model.node_offsets_s[0]
    calibrated = rows["device_range_m"][test] - C * (mean_s + o)
    rmse = float(np.sqrt(np.mean((calibrated - rows["true_range_m"][test]) ** 2)))
    assert abs(rmse - cli[test_fold]) < 1e-9, (rmse, cli[test_fold])
    assert np.all(var_s2 > 0)


def test_cold_start_is_the_cli_calibrate(sim, tmp_path):
    model_file = tmp_path / "m.json"
    run("train", "--log", sim / "trace.csv", "--positions", sim / "nodes.csv", "--iterations", "120", "--out", model_file)
    offsets = tmp_path / "offsets.json"
    run("calibrate", model_file, "--log", sim / "trace.csv", "--out", offsets)
    cli = json.loads(offsets.read_text())
    py = catoa.cold_start(catoa.Model.load(model_file), sim / "trace.csv")
    assert np.array_equal(py["offsets_s"], np.array(cli["offsets_s"]))
    assert py["positions_m"].shape == (8, cli["dim"])
    assert py["converged"] == cli["converged"]
    # Every antenna: the same fit as `catoa calibrate --antennas-m`.
    layout = [[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]]
    every = tmp_path / "offsets-antennas.json"
    run("calibrate", model_file, "--log", sim / "trace.csv", "--out", every, "--antennas-m", " ".join(f"{x},{y}" for x, y in layout))
    cli = json.loads(every.read_text())
    py = catoa.cold_start(catoa.Model.load(model_file), sim / "trace.csv", antennas_m=layout)
    assert np.array_equal(py["offsets_s"], np.array(cli["offsets_s"]))
    assert np.array_equal(py["headings_rad"], np.array(cli["antennas"]["headings_rad"]))
    assert np.array_equal(py["antenna_offsets_s"], np.array(cli["antennas"]["offsets_s"]))


def test_cold_start_layouts_is_the_cli_calibrate_over_two_logs(sim, tmp_path):
    # The same robots (one seed, one hardware draw) in two layouts, line of sight (so every
    # node hears the SM-NR reference): a box at one height, and a ring.
    ring = ", ".join(f"[{10 + 7 * np.cos(k * np.pi / 4):.3f}, {6 + 5 * np.sin(k * np.pi / 4):.3f}, 1.0]" for k in range(8))
    placements = [
        'nodes.placement={ kind = "random_box", min_m = [0.0, 0.0, 1.0], max_m = [20.0, 12.0, 1.0] }',
        f'nodes.placement={{ kind = "explicit", positions_m = [{ring}] }}',
    ]
    logs = []
    for k, placement in enumerate(placements):
        out = tmp_path / f"layout-{k}"
        los = ["--set", "radio.channel.nlos_probability=0.0", "--set", 'radio.cir="window"']
        run("run", REPO / "scenarios/dw1000-smnr.toml", "--set", "periods=40", "--set", placement, *los, "--out", out)
        logs.append(out / "trace.csv")
    model_file = tmp_path / "m.json"
    run("train", "--log", sim / "trace.csv", "--positions", sim / "nodes.csv", "--iterations", "120", "--out", model_file)
    offsets = tmp_path / "offsets.json"
    run("calibrate", model_file, "--log", logs[0], "--log", logs[1], "--out", offsets)
    cli = json.loads(offsets.read_text())
    py = catoa.cold_start_layouts(catoa.Model.load(model_file), logs)
    assert np.array_equal(py["offsets_s"], np.array(cli["offsets_s"]))
    assert np.array_equal(py["offsets_std_s"], np.array(cli["offsets_std_s"]))
    assert len(py["positions_m"]) == 2
    for mine, theirs in zip(py["positions_m"], cli["layouts"]):
        assert np.array_equal(mine, np.array(theirs["positions_m"]))
    assert len(py["concerns"]) == len(cli["concerns"])
    with pytest.raises(ValueError, match="at least one log"):
        catoa.cold_start_layouts(catoa.Model.load(model_file), [])


def test_on_node_calibrator_subtracts_mu_b_plus_o():
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-95, -60, 400), rng.uniform(20, 45, 400)])
    err = 1e-9 * (0.2 * np.sin(x[:, 0] / 5) + 0.01 * rng.standard_normal(400))
    model = catoa.train_toa(x, err, iterations=200)
    cal = catoa.OnNodeCalibrator(model, 3e-9)
    t = np.array([1.0, 2.0])
    ts, var = cal.calibrate(t, x[:2])
    mean, v = model.predict(x[:2])
    assert np.allclose(ts, t - (mean + 3e-9), rtol=0, atol=1e-18)
    assert np.allclose(var, v, rtol=1e-12)
    # The mean-only path: the same stamps, bit for bit.
    assert np.array_equal(cal.calibrate_mean(t, x[:2]), ts)
    with pytest.raises(ValueError, match="columns"):
        cal.calibrate(t, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="columns"):
        cal.calibrate_mean(t, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="timestamps"):
        cal.calibrate_mean(t[:1], x[:2])


def test_bad_inputs_raise_clear_errors(sim, tmp_path):
    text = (sim / "trace.csv").read_text()
    bad = tmp_path / "bad.csv"
    bad.write_text(text.replace(",cir_pwr,", ",cir_power,", 1))
    with pytest.raises(ValueError, match="line 2.*lacks the column `cir_pwr`"):
        catoa.read_log(bad)
    with pytest.raises(OSError):
        catoa.read_log(tmp_path / "missing.csv")
    few = tmp_path / "few.csv"
    few.write_text("node,x_m,y_m,z_m\n0,0,0,0\n")
    with pytest.raises(ValueError, match="node 1 .* has no position"):
        catoa.train_log(sim / "trace.csv", few, iterations=5)
    with pytest.raises(ValueError, match="feature rows but"):
        catoa.train_toa(np.zeros((3, 2)), np.zeros(2))


@pytest.fixture(scope="module")
def trained(sim, tmp_path_factory):
    """A model trained by the CLI on the simulated run (few steps: the tests compare paths)."""
    d = tmp_path_factory.mktemp("trained")
    model_file = d / "m.json"
    run("train", "--log", sim / "trace.csv", "--positions", sim / "nodes.csv", "--iterations", "120", "--out", model_file)
    return model_file


def read_csv_floats(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_python_offsets_are_read_by_catoa_apply_and_apply_is_the_cli_bit_for_bit(sim, trained, tmp_path):
    model = catoa.Model.load(trained)
    offsets = catoa.calibrate(model, [sim / "trace.csv"])
    py_file = tmp_path / "py-offsets.json"
    offsets.save(py_file)
    # The same pipeline: Python's file is the CLI's, byte for byte.
    cli_file = tmp_path / "cli-offsets.json"
    run("calibrate", trained, "--log", sim / "trace.csv", "--out", cli_file)
    assert py_file.read_bytes() == cli_file.read_bytes()
    assert np.array_equal(catoa.Offsets.load(py_file).offsets_s, offsets.offsets_s)
    # catoa apply reads Python's offsets file; catoa.apply gives its ranges bit for bit.
    out = tmp_path / "ranges.csv"
    run("apply", trained, "--offsets", py_file, "--log", sim / "trace.csv", "--positions", sim / "nodes.csv", "--out", out, "--localize")
    cli = read_csv_floats(out)
    py = catoa.apply(model, offsets, sim / "trace.csv", positions_path=sim / "nodes.csv", localize=True)
    assert len(py["period"]) == len(cli["period"]) > 0
    for k in ["period", "i", "j", "raw_range_m", "calibrated_range_m", "calibrated_sigma_m", "true_range_m"]:
        assert np.array_equal(py[k].astype(float), cli[k]), k
    positions = read_csv_floats(tmp_path / "ranges-positions.csv")
    for k in ["period", "node", "x_m", "y_m", "z_m"]:
        assert np.array_equal(py["localized"][k].astype(float), positions[k]), k
    assert py["rmse_m"]["calibrated"] < py["rmse_m"]["raw"]
    # Another model's offsets: the same file read back gives other ranges (the test can fail).
    shifted = json.loads(py_file.read_text())
    shifted["offsets_s"] = [o + 1e-9 for o in shifted["offsets_s"]]
    other = tmp_path / "shifted.json"
    other.write_text(json.dumps(shifted))
    moved = catoa.apply(model, catoa.Offsets.load(other), sim / "trace.csv")
    assert not np.array_equal(moved["calibrated_range_m"], py["calibrated_range_m"])


def test_toa_error_is_zeta_plus_the_node_offset(sim, trained):
    model = catoa.Model.load(trained)
    x = np.array([[-80.0, 30.0] * 4, [-85.0, 25.0] * 4])
    mean, var = model.predict(x)
    for node in range(len(model.node_offsets_s)):
        e, v = model.toa_error(x, node)
        assert np.array_equal(e, mean + model.node_offsets_s[node])
        assert np.array_equal(v, var)
    offsets = catoa.calibrate(model, [sim / "trace.csv"])
    e, v = model.toa_error(x, 3, offsets)
    assert np.array_equal(e, mean + offsets.offsets_s[3])
    assert np.array_equal(v, var + offsets.offsets_std_s[3] ** 2)
    with pytest.raises(ValueError, match="node = 8: the offsets know nodes 0 to 7"):
        model.toa_error(x, 8, offsets)


@pytest.mark.parametrize(
    "keywords, message",
    [
        ({"batch_size": 0}, "batch_size = 0: at least 1"),
        ({"iterations": 0}, "iterations = 0: from 1 to 1000000"),
        ({"learning_rate": -0.02}, "learning_rate = -0.02: a finite number above 0"),
        ({"learning_rate": float("nan")}, "learning_rate = NaN: a finite number above 0"),
        ({"inducing_b": 0}, "inducing_b = 0: an inducing-point count from 1 to 512"),
        ({"inducing_b": 100000}, "inducing_b = 100000: an inducing-point count from 1 to 512"),
        ({"inducing_g": 513}, "inducing_g = 513: an inducing-point count from 1 to 512"),
    ],
)
def test_training_settings_out_of_bounds_are_value_errors_naming_them(keywords, message):
    x = np.column_stack([np.linspace(-95, -60, 50), np.linspace(20, 45, 50)])
    with pytest.raises(ValueError, match=message):
        catoa.train_toa(x, np.zeros(50), **keywords)


def test_non_finite_inputs_are_value_errors_naming_the_entry(trained):
    x = np.column_stack([np.linspace(-95, -60, 50), np.linspace(20, 45, 50)])
    err = np.zeros(50)
    err[7] = np.inf
    with pytest.raises(ValueError, match=r"toa_error_s\[7\] = inf: training targets must be finite"):
        catoa.train_toa(x, err)
    x[4, 1] = np.nan
    with pytest.raises(ValueError, match=r"features\[4\]\[1\] = NaN: features must be finite"):
        catoa.train_toa(x, np.zeros(50))
    model = catoa.Model.load(trained)
    rows = np.full((2, model.n_features), -80.0)
    rows[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"features\[1\]\[0\] = NaN"):
        model.predict(rows)
    with pytest.raises(ValueError, match="offset_s = NaN"):
        catoa.OnNodeCalibrator(model, float("nan"))
    cal = catoa.OnNodeCalibrator(model, 0.0)
    with pytest.raises(ValueError, match=r"features\[1\]\[0\] = NaN: features must be finite"):
        cal.calibrate(np.array([1.0, 2.0]), rows)


@pytest.fixture(scope="module")
def ds_twr(tmp_path_factory):
    """The same eight robots ranging every pair by DS-TWR: its trace is a catoa-log v2."""
    d = tmp_path_factory.mktemp("ds")
    text = (REPO / "scenarios/dw1000-smnr.toml").read_text()
    pairs = ", ".join(f"[{i}, {j}]" for i in range(8) for j in range(i + 1, 8))
    protocol = (
        '[protocol]\nkind = "ds_twr"\nrate_hz = 2.0\n'
        f"pairs = [{pairs}]\nexchange_spacing_s = 0.006\nresponse_delay_s = 0.0004\nfinal_delay_s = 0.0031\n"
    )
    text = text.replace('[protocol]\nkind = "smnr"\nrate_hz = 10.0\nslot_s = 0.001\n', protocol)
    assert 'kind = "ds_twr"' in text
    (d / "ds.toml").write_text(text)
    run("run", d / "ds.toml", "--set", "periods=30", "--out", d / "run")
    return d / "run"


def test_calibrate_and_apply_take_a_ds_twr_log_as_the_cli_does(trained, ds_twr, tmp_path):
    with open(ds_twr / "trace.csv") as f:
        assert f.readline().startswith("# catoa-log v2 prf_mhz=64")
    model = catoa.Model.load(trained)
    log = ds_twr / "trace.csv"
    offsets = catoa.calibrate(model, [log])
    py_file, cli_file = tmp_path / "py.json", tmp_path / "cli.json"
    offsets.save(py_file)
    run("calibrate", trained, "--log", log, "--out", cli_file)
    assert py_file.read_bytes() == cli_file.read_bytes()
    out = tmp_path / "ranges.csv"
    printed = run("apply", trained, "--offsets", cli_file, "--log", log, "--positions", ds_twr / "nodes.csv", "--out", out)
    cli = read_csv_floats(out)
    py = catoa.apply(model, offsets, log, positions_path=ds_twr / "nodes.csv")
    # Every exchange the log ranges (30 periods x 28 pairs, less those a lost frame broke).
    ranged = int(re.search(r"two-way exchanges: (\d+) of 840 ranged", printed).group(1))
    assert len(py["period"]) == len(cli["period"]) == ranged - sum(py["skipped"].values()) > 0.5 * 840
    for k in ["period", "i", "j", "raw_range_m", "calibrated_range_m", "calibrated_sigma_m", "true_range_m"]:
        assert np.array_equal(py[k].astype(float), cli[k]), k
    # The fixture model trained 120 steps on 40 periods: it compares paths, not accuracy
    # (tests/twr_logs.rs holds the accuracy bounds).
    assert py["rmse_m"]["calibrated"] < py["rmse_m"]["raw"]


def test_read_log_train_log_calibrate_and_apply_on_a_ds_twr_log(ds_twr, tmp_path):
    log, nodes = ds_twr / "trace.csv", ds_twr / "nodes.csv"
    columns = catoa.read_log(log)
    assert {"poll", "response", "final"} <= set(columns["kind"])
    assert len(columns["clock_offset_ppm"]) == len(columns["kind"])
    # The warm start on the two-way log alone is the CLI's, byte for byte.
    model = catoa.train_log(log, nodes, iterations=60)
    assert model.data["protocols"] == ["ds_twr"]
    py_file, cli_file = tmp_path / "py.json", tmp_path / "cli.json"
    model.save(py_file)
    printed = run("train", "--log", log, "--positions", nodes, "--iterations", "60", "--out", cli_file)
    assert "two-way exchanges:" in printed
    assert py_file.read_bytes() == cli_file.read_bytes()
    # Its cold start and apply run on the same log.
    offsets = catoa.calibrate(model, [log])
    out = catoa.apply(model, offsets, log, positions_path=nodes)
    assert len(out["period"]) > 0.5 * 840
    assert out["rmse_m"]["calibrated"] < out["rmse_m"]["raw"]

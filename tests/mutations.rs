//! Every file a user hands in (scenario, sweep, log, positions, model, offsets), mutated a few
//! hundred times from a shipped or freshly made one: fields replaced by empty, NaN, ±inf, huge
//! and negative numbers, lines dropped, duplicated or cut, columns swapped or removed. Each
//! copy is either accepted or refused with one bounded message; never a panic. The readers
//! only parse and check (nothing runs long on an accepted copy: a scenario is validated, not
//! simulated), so the test stays in the test command.

use crate::common::{repo, scratch_dir};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha12Rng;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

/// Copies per file kind.
const COPIES: usize = 250;
/// The longest message a refusal may have, bytes.
const MAX_MESSAGE: usize = 1024;

/// What replaces a field.
const VALUES: [&str; 12] =
    ["", "NaN", "nan", "inf", "-inf", "1e308", "-1e308", "-1", "0", "18446744073709551616", "abc", "\"x\""];

/// One mutation of `text`, drawn from `rng`: a field's value replaced, a line dropped,
/// duplicated or cut, or (CSV) a column swapped or removed.
fn mutate(text: &str, csv: bool, rng: &mut ChaCha12Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if lines.is_empty() {
        return String::new();
    }
    let k = rng.random_range(0..lines.len());
    match rng.random_range(0..if csv { 6 } else { 4 }) {
        0 => {
            lines.remove(k);
        }
        1 => {
            let l = lines[k].clone();
            lines.insert(k, l);
        }
        2 => {
            let l = &lines[k];
            let cut = rng.random_range(0..=l.len());
            let cut = (0..=cut).rev().find(|&c| l.is_char_boundary(c)).unwrap_or(0);
            lines[k] = l[..cut].to_string();
        }
        3 => lines[k] = replace_field(&lines[k], csv, rng),
        4 => {
            // A column removed from every line.
            let c = rng.random_range(0..lines[k].split(',').count().max(1));
            for l in lines.iter_mut().filter(|l| !l.starts_with('#')) {
                let mut f: Vec<&str> = l.split(',').collect();
                if c < f.len() {
                    f.remove(c);
                }
                *l = f.join(",");
            }
        }
        _ => {
            // Two columns of the header swapped.
            let Some(h) = lines.iter().position(|l| !l.starts_with('#')) else { return lines.join("\n") };
            let mut f: Vec<String> = lines[h].split(',').map(String::from).collect();
            let (a, b) = (rng.random_range(0..f.len()), rng.random_range(0..f.len()));
            f.swap(a, b);
            lines[h] = f.join(",");
        }
    }
    lines.join("\n") + "\n"
}

/// One value of a line replaced: a CSV cell, or the token after a TOML `=` / a JSON number.
fn replace_field(line: &str, csv: bool, rng: &mut ChaCha12Rng) -> String {
    let value = VALUES[rng.random_range(0..VALUES.len())];
    if csv {
        let mut f: Vec<&str> = line.split(',').collect();
        let c = rng.random_range(0..f.len());
        f[c] = value.trim_matches('"');
        return f.join(",");
    }
    // The value after `=` or `:`, up to a separator.
    let Some(at) = line.find(['=', ':']) else { return value.to_string() };
    let rest = &line[at + 1..];
    let end = rest.find([',', ']', '}']).unwrap_or(rest.len());
    format!("{} {value}{}", &line[..=at], &rest[end..])
}

/// Run `check` on `COPIES` mutations of `text`: no panic, and every refusal one message of at
/// most `MAX_MESSAGE` bytes. Returns (accepted, refused).
fn survive(kind: &str, text: &str, csv: bool, seed: u64, check: &dyn Fn(&str) -> Result<(), String>) -> (usize, usize) {
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    let (mut accepted, mut refused, mut bad) = (0, 0, Vec::new());
    for copy in 0..COPIES {
        let mutated = mutate(text, csv, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| check(&mutated))) {
            Ok(Ok(())) => accepted += 1,
            Ok(Err(m)) if m.len() <= MAX_MESSAGE && !m.is_empty() => refused += 1,
            Ok(Err(m)) => bad.push(format!("copy {copy}: a {}-byte message: {:.200}", m.len(), m)),
            Err(_) => bad.push(format!("copy {copy}: panicked")),
        }
    }
    assert!(bad.is_empty(), "{kind}: {} of {COPIES} copies misbehaved: {:?}", bad.len(), &bad[..bad.len().min(5)]);
    println!("{kind}: {accepted} accepted, {refused} refused, of {COPIES}");
    (accepted, refused)
}

/// A small simulated log (8 single-antenna DW1000 nodes, 12 periods) with its positions, the
/// model trained on it and the offsets of its cold start.
fn small_files(dir: &Path) -> (String, String, String, String) {
    let sets =
        ["periods=12", "nodes.antennas_m=[[0.0, 0.0, 0.0]]", "radio.channel.nlos_probability=0.0", "output.trace=true"];
    let overrides: Vec<scenarios::Override> = sets.iter().map(|s| scenarios::Override::parse(s).unwrap()).collect();
    let file = repo().join("scenarios/dw1000-smnr.toml");
    let (out, _) = scenarios::run_to_dir(&file, &overrides, Some(&dir.join("run")), Default::default()).unwrap();
    let log_text = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let positions_text = std::fs::read_to_string(out.join("nodes.csv")).unwrap();
    let log = calib::log::parse_log(&log_text, "trace.csv").unwrap();
    let positions = calib::log::parse_positions(&positions_text, "nodes.csv").unwrap();
    let mut settings = calib::model::TrainSettings::default();
    settings.iterations = 30;
    let (model, _) = calib::log::train_warm(&log, &positions, &settings, &Default::default(), |_| {}).unwrap();
    let offsets = calib::pipeline::calibrate_logs(&model, &[log], &Default::default()).unwrap().offsets;
    (log_text, positions_text, model.to_json(), offsets.to_json())
}

#[test]
fn mutated_user_files_are_accepted_or_refused_in_one_bounded_message_never_a_panic() {
    let dir = scratch_dir("mutations");
    let (log_text, positions_text, model_text, offsets_text) = small_files(&dir);
    let model = calib::model::TrainedModel::from_json(&model_text).unwrap();
    let log = calib::log::parse_log(&log_text, "trace.csv").unwrap();
    let text = |e: &dyn std::fmt::Display| e.to_string();
    let results = [
        survive(
            "scenario",
            &std::fs::read_to_string(repo().join("scenarios/paper/cold-start.toml")).unwrap(),
            false,
            1,
            &|t| {
                scenarios::parse(t, &repo().join("scenarios/paper/cold-start.toml"), &[])
                    .map(drop)
                    .map_err(|e| text(&e))
            },
        ),
        survive("sweep", &sweep_text(), false, 2, &|t| {
            let path = dir.join("sweep.toml");
            std::fs::write(&path, t).unwrap();
            scenarios::sweep::load_sweep(&path, &[]).map(drop).map_err(|e| text(&e))
        }),
        survive("log", &log_text, true, 3, &|t| {
            let log = calib::log::parse_log(t, "trace.csv").map_err(|e| text(&e))?;
            calib::pipeline::apply(&model, None, &log, None, &Default::default()).map(drop).map_err(|e| text(&e))
        }),
        survive("positions", &positions_text, true, 4, &|t| {
            let p = calib::log::parse_positions(t, "nodes.csv").map_err(|e| text(&e))?;
            calib::log::smnr_pairs(&log, Some(&p), &Default::default()).map(drop).map_err(|e| text(&e))
        }),
        survive("model", &model_text, false, 5, &|t| {
            let m = calib::model::TrainedModel::from_json(t).map_err(|e| text(&e))?;
            calib::calibrator::OnNodeCalibrator::new(&m, 0.0).map_err(|e| text(&e))?;
            calib::pipeline::apply(&m, None, &log, None, &Default::default()).map(drop).map_err(|e| text(&e))
        }),
        survive("offsets", &offsets_text, false, 6, &|t| {
            let o = calib::pipeline::OffsetsFile::from_json(t, "offsets.json").map_err(|e| text(&e))?;
            calib::pipeline::apply(&model, Some(&o), &log, None, &Default::default()).map(drop).map_err(|e| text(&e))
        }),
    ];
    // Each reader both accepts and refuses some copies: the mutations reach past the syntax.
    for (kind, (accepted, refused)) in ["scenario", "sweep", "log", "positions", "model", "offsets"].iter().zip(results)
    {
        assert!(accepted > 0 && refused > 0, "{kind}: {accepted} accepted, {refused} refused");
    }
}

/// The shipped delay-spread sweep with its scenario path made absolute (the copies live in a
/// scratch directory).
fn sweep_text() -> String {
    let text = std::fs::read_to_string(repo().join("scenarios/sweeps/delay-spread.toml")).unwrap();
    let scenario = repo().join("scenarios/paper/warm-start.toml");
    text.replace("\"../paper/warm-start.toml\"", &format!("{:?}", scenario.display().to_string()))
}

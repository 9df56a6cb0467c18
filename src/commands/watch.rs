//! `catoa run --rerun`: the run with the rerun logger beside it (the binary's `rerun`
//! feature); without the feature the flag is refused and the binary holds no rerun code.

#[cfg(feature = "rerun")]
mod with_rerun {
    use anyhow::Result;
    use std::path::{Path, PathBuf};

    /// Run the scenario with the logger beside it.
    pub fn run(
        scenario_file: &Path,
        overrides: &[scenarios::Override],
        out: Option<&Path>,
        catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
        sink: &str,
        cir: Option<&str>,
    ) -> Result<(PathBuf, scenarios::Summary)> {
        let sink: viz::logger::Sink = sink.parse()?;
        let s = scenarios::load(scenario_file, overrides)?;
        let tracking =
            s.experiment.as_ref().map(|e| e.kind) == Some(scenarios::scenario::schema::ExperimentKind::Tracking);
        if tracking {
            if cir.is_some() {
                anyhow::bail!("--rerun-cir: a tracking experiment logs its tracks, not a link's CIR");
            }
            return tracks(&s, scenario_file, overrides, out, &sink);
        }
        if s.experiment.is_some() {
            // Refused before the recording (and its file) exists.
            anyhow::bail!(
                "{}: a calibration experiment cannot be watched (--rerun); watch a plain scenario or a tracking experiment",
                scenario_file.display()
            );
        }
        let streams = sim_core::RngStreams::new(s.seed);
        let world = scenarios::scenario::build::world(&s, &streams)?;
        let protocol = scenarios::scenario::build::protocol_of(&s.protocol)?;
        let probe = match cir {
            Some(link) => {
                let (tx, rx) = viz::logger::parse_link(link, world.len())?;
                Some(radio_model::CirProbe::new(tx, rx, world.nodes[rx].reference_antenna))
            }
            None => None,
        };
        let central = scenarios::simulate::observe::central::CentralRanging::new(
            &world,
            &protocol,
            scenarios::simulate::run::smnr_options(&s),
            scenarios::scenario::build::prf(&s),
            catoa.as_ref().map_or(calib::features::FeatureSet::Paper, |(m, _)| m.feature_set()),
        );
        let method = catoa.as_ref().map(|(m, o)| calib::baselines::catoa::Catoa {
            model: m.clone(),
            offsets_s: o.clone(),
            offsets_std_s: None,
        });
        let rec = viz::logger::recording(&s.name, s.seed, &sink)?;
        let text = toml::to_string(&s)?;
        let mut logger =
            viz::logger::RerunLogger::new(rec, &world, &protocol, central, s.periods, &text, method, probe.clone())?;
        // The run simulates this same world (no second copy beside it).
        let options = scenarios::DirOptions {
            catoa,
            observer: Some(&mut logger),
            cir_probe: probe,
            world: Some(&world),
            progress: None,
        };
        let result = scenarios::run_to_dir(scenario_file, overrides, out, options)?;
        logger.finish()?;
        Ok(result)
    }

    /// A tracking experiment: run it into its directory, then log its tracks.csv (every
    /// method's estimate beside the truth, per period).
    fn tracks(
        s: &scenarios::Scenario,
        scenario_file: &Path,
        overrides: &[scenarios::Override],
        out: Option<&Path>,
        sink: &viz::logger::Sink,
    ) -> Result<(PathBuf, scenarios::Summary)> {
        let (dir, summary) = scenarios::run_to_dir(scenario_file, overrides, out, scenarios::DirOptions::default())?;
        let path = dir.join("tracks.csv");
        let text = std::fs::read_to_string(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let rec = viz::logger::recording(&s.name, s.seed, sink)?;
        viz::logger::log_tracks(&rec, &text)?;
        Ok((dir, summary))
    }
}

/// Without the `rerun` feature the flag is refused; the binary holds no rerun code.
#[cfg(not(feature = "rerun"))]
mod with_rerun {
    use anyhow::Result;
    use std::path::{Path, PathBuf};

    /// Run the scenario with the logger beside it.
    pub fn run(
        _scenario_file: &Path,
        _overrides: &[scenarios::Override],
        _out: Option<&Path>,
        _catoa: Option<(calib::model::TrainedModel, Vec<f64>)>,
        _sink: &str,
        _cir: Option<&str>,
    ) -> Result<(PathBuf, scenarios::Summary)> {
        anyhow::bail!(
            "--rerun: this catoa was built without rerun support; rebuild with `cargo build --release --features rerun`"
        )
    }
}

pub use with_rerun::run;

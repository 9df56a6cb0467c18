//! `catoa calibrate`: the cold start (eq. 9) of the nodes in one or several logs, or of a
//! simulated scenario's new nodes, with a saved model; writes the offsets file.

use super::progress::spinner;
use anyhow::Result;
use calib::cold_start::LinkFit;
use calib::pipeline::{CalibrateOptions, OffsetsFile};
use std::path::PathBuf;

/// `catoa calibrate`'s arguments.
#[derive(clap::Args)]
pub struct Args {
    /// Model file from `catoa train`.
    model: PathBuf,
    /// A plain scenario to simulate (instead of --log).
    #[arg(required_unless_present = "log", conflicts_with = "log")]
    scenario: Option<PathBuf>,
    /// A catoa-log (SM-NR pairs, SS-TWR or DS-TWR exchanges) of the nodes to calibrate. Repeated (`--log A --log B`): the same
    /// nodes in several layouts, moved between the logs, node k of each being the same
    /// node; one o per node from every log at once (docs/cold-start.md, "Several layouts").
    #[arg(long)]
    log: Vec<PathBuf>,
    /// Only these periods of each log: `A..B` (B excluded), `A..` or `..B`.
    #[arg(long, value_parser = calib::log::PeriodRange::parse, requires = "log")]
    periods: Option<calib::log::PeriodRange>,
    /// Offsets file to write.
    #[arg(long, default_value = "offsets.json")]
    out: PathBuf,
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = scenarios::Override::parse, conflicts_with = "log")]
    set: Vec<scenarios::Override>,
    /// Refuse (and write nothing) when an offset lies far outside the warm-start
    /// population or a link's residual is far above its σ; without it these are warnings.
    #[arg(long)]
    strict: bool,
    /// The all-antenna cold start: every antenna's body-frame x,y in metres, in antenna
    /// order, e.g. "0.1,0.1 -0.1,0.1 -0.1,-0.1 0.1,-0.1". Adds each node's heading and
    /// each antenna's o (docs/cold-start.md, "Every antenna").
    #[arg(long, value_name = "X,Y X,Y …", value_parser = parse_antennas_m, allow_hyphen_values = true)]
    antennas_m: Option<AntennasM>,
}

/// Calibrate and write the offsets file.
pub fn run(a: Args) -> Result<()> {
    if a.antennas_m.is_some() && a.log.len() > 1 {
        anyhow::bail!("--antennas-m takes one log: the all-antenna cold start fits one layout");
    }
    let model = calib::model::TrainedModel::load(&a.model)?;
    let mut options = CalibrateOptions::default();
    options.strict = a.strict;
    options.antennas_m = a.antennas_m.map(|m| m.0);
    let bar = spinner()?;
    let o = match (a.scenario, a.log.is_empty()) {
        (_, false) => {
            bar.set_message("cold start (eq. 9)");
            let logs = a.log.iter().map(|f| super::read_log(f, a.periods)).collect::<Result<Vec<_>>>();
            let r = logs.and_then(|logs| Ok(calib::pipeline::calibrate_logs(&model, &logs, &options)?));
            bar.finish_and_clear();
            let r = r?;
            for ((file, pairs), exchanges) in a.log.iter().zip(&r.pairs).zip(&r.exchanges) {
                match exchanges {
                    None => println!("{}: {} pairs of {} periods", file.display(), pairs.pairs, pairs.periods),
                    Some(x) => println!(
                        "{}: {} pairs of {} SM-NR periods; {} of {} two-way exchanges ranged ({} without features on every reception)",
                        file.display(),
                        pairs.pairs,
                        pairs.periods,
                        x.ranged,
                        x.exchanges,
                        x.without_features
                    ),
                }
            }
            r.offsets
        }
        (Some(scenario), true) => {
            bar.set_message("simulating the new nodes, then the cold start (eq. 9)");
            let o = scenarios::experiment::tools::calibrate(&model, &scenario, &a.set, &options);
            bar.finish_and_clear();
            o?
        }
        (None, true) => anyhow::bail!("give a scenario or --log"),
    };
    o.save(&a.out)?;
    print!("{}", report(&o));
    for c in &o.concerns {
        eprintln!("warning: {c}");
    }
    println!("-> {}", a.out.display());
    Ok(())
}

/// What `catoa calibrate` prints: the fit, each o with its standard error, then each link's
/// residual.
fn report(o: &OffsetsFile) -> String {
    let links = if o.layouts.is_empty() { o.links.len() } else { o.layouts.iter().map(|l| l.links.len()).sum() };
    let per_measurement =
        o.measurement_residual_rms_m.map_or(String::new(), |r| format!("{r:.3} m RMS per measurement, "));
    let mut out = format!(
        "cold start in {}-D: fit residual {per_measurement}{:.3} m RMS per link, {} iterations{}; {} of {links} pairs left out as NLOS\n",
        o.dim,
        o.link_residual_rms_m,
        o.iterations,
        if o.converged { "" } else { " (not converged)" },
        o.nlos_pairs,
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

/// The link table of [`report`].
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

/// `--antennas-m`'s value: every antenna's body-frame x, y, m.
#[derive(Clone, Debug)]
struct AntennasM(Vec<[f64; 2]>);

/// `--antennas-m`: "x,y" per antenna, separated by spaces or semicolons.
fn parse_antennas_m(text: &str) -> Result<AntennasM, String> {
    let antennas: Vec<[f64; 2]> = text
        .split(|c: char| c == ';' || c.is_whitespace())
        .filter(|w| !w.is_empty())
        .enumerate()
        .map(|(k, w)| {
            let v: Vec<f64> = w
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| format!("antenna {k} (\"{w}\"): {e}"))?;
            match v[..] {
                [x, y] if x.is_finite() && y.is_finite() => Ok([x, y]),
                _ => Err(format!("antenna {k} (\"{w}\"): give x,y in metres")),
            }
        })
        .collect::<Result<_, _>>()?;
    if antennas.len() < 2 {
        return Err(format!("{} antenna(s): the all-antenna cold start needs 2 or more", antennas.len()));
    }
    Ok(AntennasM(antennas))
}

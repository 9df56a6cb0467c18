//! Progress on a terminal (indicatif hides itself otherwise).

use anyhow::Result;

/// A spinner with the current step, for commands whose length is not known in advance.
pub fn spinner() -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new_spinner();
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    Ok(bar)
}

/// A bar of Adam steps.
pub fn training_bar(iterations: usize) -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(iterations as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "training {bar:40} {pos}/{len} Adam steps (stops early when flat), {elapsed}",
        )
        .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
    );
    Ok(bar)
}

/// A bar of sweep runs.
pub fn runs_bar() -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
            .map_err(|e| anyhow::anyhow!("progress template: {e}"))?,
    );
    Ok(bar)
}

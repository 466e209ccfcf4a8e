//! Training curves of a run (`DIR/curves.png`, beside `metrics.jsonl`): every logged series a
//! user judges a run by, against gradient updates and against training seconds, so runs of
//! different speed compare by what a CPU-second buys.
//!
//! Panels (those with data): the rollout RMSE on the evaluation data and on the held-out
//! training episodes (the `rollout` learner's model selection), the training loss (log
//! scale), and for SAC the reward per step and the temperature α. Each panel has the
//! series against updates (solid) and its twin against seconds is the second column.

use plotters::prelude::*;
use serde_json::Value;

use super::plot::{canvas, PALETTE};
use crate::learn::run_dir::MAX_METRICS_BYTES;

/// (key in metrics.jsonl, label, log scale)
const SERIES: [(&str, &str, bool); 6] = [
    ("eval_rmse", "rollout RMSE, eval data", false),
    ("holdout_rmse", "rollout RMSE, held-out training episodes", false),
    ("loss", "training loss", true),
    ("critic_loss", "critic loss", true),
    ("reward_mean", "reward per step", false),
    ("alpha", "temperature α", true),
];

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing the training curves: {e}")
}

/// The largest magnitude of a value drawn: far beyond any loss, count or second a run logs.
const MAX_PLOTTED: f64 = 1e15;

/// The PNG of the curves in `metrics` (the text of `metrics.jsonl`); None when no line
/// holds a series worth drawing.
pub fn training_curves(metrics: &str, title: &str) -> anyhow::Result<Option<Vec<u8>>> {
    let lines: Vec<Value> = metrics.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
    // (label, log, points vs updates, points vs seconds)
    let mut panels = Vec::new();
    for (key, label, log) in SERIES {
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for v in &lines {
            let (Some(y), Some(u), Some(s)) = (
                v.get(key).and_then(Value::as_f64),
                v.get("grad_steps").and_then(Value::as_f64),
                v.get("elapsed_s").and_then(Value::as_f64),
            ) else {
                continue;
            };
            // a hand-edited or damaged log may hold anything: values this far out would
            // make the axes' ranges overflow, and plotters' tick loop never ends on those
            let sane = |x: f64| x.is_finite() && x.abs() <= MAX_PLOTTED;
            // on a log axis the small end bounds the decades too: 1e-300 beside 1e15 spans
            // more than 308 decades, and the tick loop never ended on that either
            if sane(y) && sane(u) && sane(s) && (!log || y >= 1.0 / MAX_PLOTTED) {
                a.push((u, y));
                b.push((s, y));
            }
        }
        if !a.is_empty() {
            panels.push((label, log, a, b));
        }
    }
    if panels.is_empty() {
        return Ok(None);
    }
    let (w, row_h) = (1200u32, 260u32);
    let h = row_h * panels.len() as u32 + 40;
    let png = canvas((w, h), err, |root| {
        let (head, body) = root.split_vertically(40);
        head.draw_text(title, &("sans-serif", 20).into_font().color(&BLACK), (10, 10))
            .map_err(err)?;
        let cells = body.split_evenly((panels.len(), 2));
        for (i, (label, log, by_updates, by_seconds)) in panels.iter().enumerate() {
            for (c, (pts, xlabel)) in [(by_updates, "gradient updates"), (by_seconds, "training seconds")]
                .into_iter()
                .enumerate()
            {
                let area = &cells[i * 2 + c];
                let xmax = pts.iter().map(|p| p.0).fold(1.0, f64::max);
                let (ymin, ymax) = pts.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p.1), hi.max(p.1))
                });
                let pad = ((ymax - ymin) * 0.05).max(1e-9);
                let colour = PALETTE[i % PALETTE.len()];
                let mut chart = ChartBuilder::on(area);
                chart
                    .caption(*label, ("sans-serif", 15))
                    .margin(8)
                    .x_label_area_size(30)
                    .y_label_area_size(60);
                if *log {
                    let mut ch = chart
                        .build_cartesian_2d(0.0..xmax, (ymin * 0.9..ymax * 1.1).log_scale())
                        .map_err(err)?;
                    ch.configure_mesh()
                        .x_desc(xlabel)
                        .y_label_formatter(&|y| format!("{y:.1e}"))
                        .draw()
                        .map_err(err)?;
                    ch.draw_series(LineSeries::new(pts.iter().copied(), colour.stroke_width(2)))
                        .map_err(err)?;
                } else {
                    let mut ch = chart
                        .build_cartesian_2d(0.0..xmax, (ymin - pad)..(ymax + pad))
                        .map_err(err)?;
                    ch.configure_mesh().x_desc(xlabel).draw().map_err(err)?;
                    ch.draw_series(LineSeries::new(pts.iter().copied(), colour.stroke_width(2)))
                        .map_err(err)?;
                }
            }
        }
        Ok(())
    })?;
    Ok(Some(png))
}

/// Writes `DIR/curves.png` from `DIR/metrics.jsonl` (atomically; nothing when there is
/// nothing to draw).
pub fn write_curves(dir: &std::path::Path, title: &str) -> anyhow::Result<()> {
    let text = rlsysid_core::io::files::read_text(&dir.join("metrics.jsonl"), "metrics log", MAX_METRICS_BYTES)?;
    if let Some(png) = training_curves(&text, title)? {
        let path = dir.join("curves.png");
        crate::atomic::write_atomic(&path, &png).map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A log series spanning more than f64's 308 decades (1e-300 in one round, 1e15 in
    /// another: both pass the plotted-value bound) once made the tick loop spin forever;
    /// now the panel draws in bounded time. The drawing runs in a thread so that a
    /// regression fails here instead of hanging the suite.
    #[test]
    fn a_log_series_over_300_decades_draws_in_bounded_time() {
        let log = [
            r#"{"round":1,"grad_steps":100,"elapsed_s":1.0,"loss":1e-300}"#,
            r#"{"round":2,"grad_steps":200,"elapsed_s":2.0,"loss":1e15}"#,
            r#"{"round":3,"grad_steps":300,"elapsed_s":3.0,"loss":0.5}"#,
        ]
        .join("\n");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(training_curves(&log, "decades").map(|p| p.is_some()));
        });
        let drawn = rx
            .recv_timeout(std::time::Duration::from_secs(30))
            .expect("drawing the curves did not finish in 30 s");
        assert!(drawn.unwrap(), "the loss panel has two drawable points");
    }
}

//! The text outputs of an evaluation: `eval.csv` (one row per model × horizon, then one
//! per trivial predictor × horizon, every number) and `eval.md` (Markdown tables for
//! people and for the docs). Trivial predictors' rows have the algorithm `trivial`.
//! Where a predictor has a band: `calibration.csv` (one row per predictor × horizon) and a
//! calibration section at the end of `eval.md`.

use std::fmt::Write;

use rlsysid_core::TrivialPredictor;

use super::{EvalEntry, EvalReport, TRIVIAL};

/// An optional number: empty in CSV.
fn opt(x: Option<f64>) -> String {
    x.map_or_else(String::new, |v| v.to_string())
}

/// CSV with a header; `hold_rmse_mean` and `skill` (empty when not computed), then
/// per-variable columns `rmse_<name>` (mean over episodes).
pub fn csv(r: &EvalReport) -> String {
    let mut s = String::from(
        "model,algorithm,horizon,episodes,partial_episodes,rows,rmse_mean,rmse_std,rmse_min,rmse_q1,rmse_median,rmse_q3,rmse_max,rmse_pooled,rollout_reward_mean,rollout_reward_std,rollout_reward_min,rollout_reward_max,sparse_similarity_mean,sparse_similarity_std,sparse_similarity_min,sparse_similarity_max,hold_rmse_mean,skill",
    );
    for n in &r.target_names {
        let _ = write!(s, ",rmse_{n}");
    }
    s.push('\n');
    for e in r.entries.iter().chain(&r.trivial) {
        let (a, b, c) = (&e.rmse, &e.rollout_reward, &e.sparse_similarity);
        let numbers = [
            a.mean,
            a.std,
            a.min,
            a.q1,
            a.median,
            a.q3,
            a.max,
            e.rmse_pooled,
            b.mean,
            b.std,
            b.min,
            b.max,
            c.mean,
            c.std,
            c.min,
            c.max,
        ];
        let mut cells = vec![
            quote(&e.model),
            quote(&e.algorithm),
            e.horizon.to_string(),
            e.episodes.to_string(),
            e.partial_episodes.to_string(),
            e.rows.to_string(),
        ];
        cells.extend(numbers.iter().map(f64::to_string));
        cells.extend([opt(e.hold_rmse), opt(e.skill)]);
        s.push_str(&cells.join(","));
        for v in &e.rmse_per_var {
            let _ = write!(s, ",{}", v.mean);
        }
        s.push('\n');
    }
    s
}

fn quote(x: &str) -> String {
    if x.contains([',', '"', '\n']) {
        format!("\"{}\"", x.replace('"', "\"\""))
    } else {
        x.to_string()
    }
}

fn cell(x: &str) -> String {
    x.replace('|', "\\|")
}

/// A column of the summary tables: a model, or a trivial predictor marked as one.
fn column_title(r: &EvalReport, name: &str) -> String {
    if r.models.iter().any(|m| m.label == name) {
        cell(name)
    } else {
        format!("{} (trivial)", cell(name))
    }
}

fn table_head(s: &mut String, r: &EvalReport, names: &[String]) {
    let _ = write!(s, "| h |");
    for n in names {
        let _ = write!(s, " {} |", column_title(r, n));
    }
    let _ = write!(s, "\n|---|");
    for _ in names {
        let _ = write!(s, "---|");
    }
    s.push('\n');
}

/// Markdown: the RMSE-vs-h summary (models, then the trivial predictors, as columns), the
/// skill of each model against hold, the full table, and per-variable RMSE.
pub fn markdown(r: &EvalReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Rollout evaluation ({})\n", r.env);
    let _ = writeln!(
        s,
        "Data: {} — {} episodes, lengths {}. RMSE over the scaled targets, whole episodes, reset to the truth every h steps; ± is the standard deviation over episodes. Episodes shorter than h + 1 rows count as one partial rollout (column `partial`).\n",
        cell(&r.data),
        r.episodes.len(),
        r.episodes.iter().map(|(_, t)| t.to_string()).collect::<Vec<_>>().join(", ")
    );
    let trivial = r.trivial_names();
    if !trivial.is_empty() {
        let _ = writeln!(
            s,
            "Trivial predictors (rows and columns marked `trivial`), measured the same way: `hold` keeps q at the state of the last reset, `constvel` moves q on at the reset's recorded velocity (q̂ = q_t0 + k·dt·qvel_t0).\n"
        );
    }
    let models: Vec<String> = r.models.iter().map(|m| m.label.clone()).collect();
    let columns: Vec<String> = models.iter().chain(&trivial).cloned().collect();
    let _ = writeln!(s, "## Mean RMSE vs h\n");
    table_head(&mut s, r, &columns);
    for &h in &r.horizons {
        let _ = write!(s, "| {h} |");
        for name in &columns {
            match r.any_entry(name, h) {
                Some(e) => {
                    let _ = write!(s, " {:.4} ± {:.4} |", e.rmse.mean, e.rmse.std);
                }
                None => s.push_str(" – |"),
            }
        }
        s.push('\n');
    }
    if !trivial.is_empty() {
        let _ = writeln!(s, "\n## Skill vs h (1 − RMSE / RMSE of hold)\n");
        let _ = writeln!(
            s,
            "1 is a perfect prediction, 0 no better than keeping q at the reset state, below 0 worse. Each model is compared with hold measured in that model's own scaling.\n"
        );
        let skill_columns: Vec<String> = models
            .iter()
            .chain(trivial.iter().filter(|n| !is_hold(n)))
            .cloned()
            .collect();
        table_head(&mut s, r, &skill_columns);
        for &h in &r.horizons {
            let _ = write!(s, "| {h} |");
            for name in &skill_columns {
                match r.any_entry(name, h).and_then(|e| e.skill) {
                    Some(k) => {
                        let _ = write!(s, " {k:.3} |");
                    }
                    None => s.push_str(" – |"),
                }
            }
            s.push('\n');
        }
    }
    let _ = writeln!(s, "\n## All metrics\n");
    s.push_str(
        "| model | algorithm | h | episodes | partial | RMSE mean ± std | RMSE min / median / max | RMSE pooled | 1 − Z_E mean ± std | 1 − Z_E min / max | sparse sim. mean ± std | skill |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let all = || r.entries.iter().chain(&r.trivial);
    for e in all() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.4} ± {:.4} | {:.4} / {:.4} / {:.4} | {:.4} | {:.4} ± {:.4} | {:.4} / {:.4} | {:.4} ± {:.4} | {} |",
            cell(&e.model),
            cell(&e.algorithm),
            e.horizon,
            e.episodes,
            e.partial_episodes,
            e.rmse.mean,
            e.rmse.std,
            e.rmse.min,
            e.rmse.median,
            e.rmse.max,
            e.rmse_pooled,
            e.rollout_reward.mean,
            e.rollout_reward.std,
            e.rollout_reward.min,
            e.rollout_reward.max,
            e.sparse_similarity.mean,
            e.sparse_similarity.std,
            skill_cell(e)
        );
    }
    calibration_markdown(&mut s, r);
    let _ = writeln!(s, "\n## RMSE per variable (mean over episodes)\n");
    let _ = write!(s, "| model | h |");
    for n in &r.target_names {
        let _ = write!(s, " {} |", cell(n));
    }
    let _ = write!(s, "\n|---|---|");
    for _ in &r.target_names {
        s.push_str("---|");
    }
    s.push('\n');
    for e in all() {
        let _ = write!(s, "| {} | {} |", cell(&e.model), e.horizon);
        for v in &e.rmse_per_var {
            let _ = write!(s, " {:.4} |", v.mean);
        }
        s.push('\n');
    }
    simulator_markdown(&mut s, r);
    s
}

/// The model-as-a-simulator section of `eval.md` ([`super::simulator`]): per predictor and
/// h (then the whole episode), the true and predicted return, the relative return error,
/// the terminations and the spectral similarity of the motion.
fn simulator_markdown(s: &mut String, r: &EvalReport) {
    if r.simulator.is_empty() {
        return;
    }
    let _ = writeln!(s, "\n## The model as a simulator\n");
    let _ = writeln!(
        s,
        "From the predicted states and the recorded actions, Gymnasium v5's reward and termination. Return: the sum of rewards over the episode (the prediction's up to its first unhealthy state); rel. error: mean over episodes of |R̂ − R| / |R|. Terminations: agree = both or neither terminate; early = the prediction terminates where the truth does not, or before it; missed = the truth terminates and the prediction runs on; Δt = mean steps between the two where both do. Spectral similarity: Σ min / Σ max of the amplitude spectra (≤ 10 Hz) of each position but rootx, predicted against true, mean over positions and episodes (1: the same motion, 0: no motion). `episode`: one rollout from the first row without resets.\n"
    );
    s.push_str("| model | h | return true | return pred. | rel. error mean ± std | agree | early | missed | Δt | spectral sim. mean ± std | dominant freq. error (Hz) |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for e in &r.simulator {
        let h = e.horizon.map_or("episode".to_string(), |h| h.to_string());
        let _ = writeln!(
            s,
            "| {} | {h} | {:.1} | {:.1} | {:.3} ± {:.3} | {}/{} | {} | {} | {} | {:.3} ± {:.3} | {:.2} |",
            cell(&e.model),
            e.return_true_mean,
            e.return_pred_mean,
            e.return_rel_error.mean,
            e.return_rel_error.std,
            (e.termination_agreement * e.episodes as f64).round() as usize,
            e.episodes,
            e.early_terminations,
            e.missed_terminations,
            e.termination_step_error.map_or("–".to_string(), |d| format!("{d:.0}")),
            e.spectral_similarity.mean,
            e.spectral_similarity.std,
            e.dominant_freq_error_hz.mean,
        );
    }
}

/// `simulator.csv`: a row per predictor × h (empty h: the whole episode).
pub fn simulator_csv(r: &EvalReport) -> String {
    let mut s = String::from("model,algorithm,horizon,episodes,return_true_mean,return_pred_mean,return_rel_error_mean,return_rel_error_std,termination_agreement,early_terminations,missed_terminations,termination_step_error,spectral_similarity_mean,spectral_similarity_std,dominant_freq_error_hz_mean\n");
    for e in &r.simulator {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            e.model,
            e.algorithm,
            e.horizon.map_or(String::new(), |h| h.to_string()),
            e.episodes,
            e.return_true_mean,
            e.return_pred_mean,
            e.return_rel_error.mean,
            e.return_rel_error.std,
            e.termination_agreement,
            e.early_terminations,
            e.missed_terminations,
            e.termination_step_error.map_or(String::new(), |d| d.to_string()),
            e.spectral_similarity.mean,
            e.spectral_similarity.std,
            e.dominant_freq_error_hz.mean,
        );
    }
    s
}

fn skill_cell(e: &EvalEntry) -> String {
    match e.skill {
        Some(k) if e.algorithm == TRIVIAL && is_hold(&e.model) => format!("{k:.3} (reference)"),
        Some(k) => format!("{k:.3}"),
        None => "–".into(),
    }
}

/// True for hold's row name (`hold`, or `hold@<model>` when the models' scalings differ).
fn is_hold(name: &str) -> bool {
    name.split('@').next() == Some(TrivialPredictor::Hold.name())
}

/// A number or `–`.
fn or_dash(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "–".into(), |v| format!("{v:.digits$}"))
}

/// The calibration section of `eval.md` (nothing when no predictor has a band): per
/// predictor and h, the coverage of the 50 % and 90 % bands, honest or not, the error
/// correlation over segments and the mean predicted over the mean actual error.
fn calibration_markdown(s: &mut String, r: &EvalReport) {
    let rows: Vec<&EvalEntry> = r.entries.iter().filter(|e| e.calibration.is_some()).collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(s, "\n## Calibration of the bands\n");
    let _ = writeln!(
        s,
        "The band at level p is the prediction ± z_p·σ per row and position (z_0.5 = 0.674, z_0.9 = 1.645); coverage is the fraction of true points inside, over rows 1 … T − 1 of every episode. A band is honest when both coverages are within ±10 points of nominal. Error corr. is the Pearson correlation over rollout segments between the predicted error (RMS of σ, scaled) and the actual error (RMS of truth − prediction, scaled); pred./actual is the ratio of their means (below 1: the band is too narrow).\n"
    );
    s.push_str("| model | band | h | coverage 50 % | coverage 90 % | honest | error corr. | pred. / actual error | predicted error mean ± std | actual error mean ± std | return-spread corr. | segments |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for e in rows {
        let Some(c) = &e.calibration else { continue };
        let cov = |level: f64| {
            c.nominal
                .levels
                .iter()
                .position(|&l| (l - level).abs() < 1e-9)
                .map(|k| c.nominal.coverage[k])
        };
        let ratio = (c.mean_actual_error > 0.0).then(|| c.mean_predicted_error / c.mean_actual_error);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.4} ± {:.4} | {:.4} ± {:.4} | {} | {} |",
            cell(&e.model),
            c.source.name(),
            e.horizon,
            or_dash(cov(0.5), 3),
            or_dash(cov(0.9), 3),
            if c.nominal.honest { "yes" } else { "no" },
            or_dash(c.nominal.error_correlation, 3),
            or_dash(ratio, 3),
            c.mean_predicted_error,
            c.predicted_error_std,
            c.mean_actual_error,
            c.actual_error_std,
            or_dash(c.return_spread_correlation, 3),
            c.nominal.segments
        );
    }
    let mut scales: Vec<(&str, f64)> = Vec::new();
    for e in r.entries.iter() {
        if let Some(k) = e.calibration.as_ref().and_then(|c| c.spread_scale) {
            if !scales.iter().any(|(m, _)| *m == e.model) {
                scales.push((&e.model, k));
            }
        }
    }
    if !scales.is_empty() {
        let list: Vec<String> = scales.iter().map(|(m, k)| format!("{} {k:.4}", cell(m))).collect();
        let _ = writeln!(
            s,
            "\nEnsemble spread scale (σ = scale × the members' population std; 1 is the raw spread, otherwise fitted on held-out episodes by `rlsysid ensemble --calibrate-on`): {}.",
            list.join(", ")
        );
    }
}

/// `calibration.csv`: one row per predictor with a band × horizon: the coverage at each
/// nominal level (`coverage_0.5`, `coverage_0.9`), `honest`, the error correlation, the mean
/// predicted and actual errors and their stds over segments, the critic's return-spread correlation (empty otherwise),
/// and the reliability curve (`reliability_0.1` … `reliability_0.9`).
pub fn calibration_csv(r: &EvalReport) -> String {
    let rows: Vec<&EvalEntry> = r.entries.iter().filter(|e| e.calibration.is_some()).collect();
    let Some(first) = rows.first().and_then(|e| e.calibration.as_ref()) else {
        return String::new();
    };
    let mut s = String::from("model,algorithm,band,horizon,episodes,segments,points");
    for l in &first.nominal.levels {
        let _ = write!(s, ",coverage_{l}");
    }
    s.push_str(",honest,error_correlation,mean_predicted_error,mean_actual_error,predicted_error_std,actual_error_std,return_spread_correlation");
    for l in &first.reliability.levels {
        let _ = write!(s, ",reliability_{l}");
    }
    s.push('\n');
    for e in rows {
        let Some(c) = &e.calibration else { continue };
        let _ = write!(
            s,
            "{},{},{},{},{},{},{}",
            quote(&e.model),
            quote(&e.algorithm),
            quote(c.source.name()),
            e.horizon,
            e.episodes,
            c.nominal.segments,
            c.nominal.points
        );
        for v in &c.nominal.coverage {
            let _ = write!(s, ",{v}");
        }
        let _ = write!(
            s,
            ",{},{},{},{},{},{},{}",
            c.nominal.honest,
            opt(c.nominal.error_correlation),
            c.mean_predicted_error,
            c.mean_actual_error,
            c.predicted_error_std,
            c.actual_error_std,
            opt(c.return_spread_correlation)
        );
        for v in &c.reliability.coverage {
            let _ = write!(s, ",{v}");
        }
        s.push('\n');
    }
    s
}

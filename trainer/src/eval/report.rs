//! The text outputs of an evaluation: `eval.csv` (one row per model × horizon, then one
//! per trivial predictor × horizon, every number) and `eval.md` (Markdown tables for
//! people and for the docs). Trivial predictors' rows have the algorithm `trivial`.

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
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            quote(&e.model),
            quote(&e.algorithm),
            e.horizon,
            e.episodes,
            e.partial_episodes,
            e.rows,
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
            opt(e.hold_rmse),
            opt(e.skill)
        );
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

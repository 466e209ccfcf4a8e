//! The text outputs of an evaluation: `eval.csv` (one row per model × horizon, every
//! number) and `eval.md` (Markdown tables for people and for the docs).

use std::fmt::Write;

use super::EvalReport;

/// CSV with a header; per-variable columns `rmse_<name>` (mean over episodes).
pub fn csv(r: &EvalReport) -> String {
    let mut s = String::from(
        "model,algorithm,horizon,episodes,partial_episodes,rows,rmse_mean,rmse_std,rmse_min,rmse_q1,rmse_median,rmse_q3,rmse_max,rmse_pooled,rollout_reward_mean,rollout_reward_std,rollout_reward_min,rollout_reward_max,sparse_similarity_mean,sparse_similarity_std,sparse_similarity_min,sparse_similarity_max",
    );
    for n in &r.target_names {
        let _ = write!(s, ",rmse_{n}");
    }
    s.push('\n');
    for e in &r.entries {
        let (a, b, c) = (&e.rmse, &e.rollout_reward, &e.sparse_similarity);
        let _ = write!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
            c.max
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

/// Markdown: the RMSE-vs-h summary (models as columns), the full table, and per-variable
/// RMSE.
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
    let _ = writeln!(s, "## Mean RMSE vs h\n");
    let _ = write!(s, "| h |");
    for m in &r.models {
        let _ = write!(s, " {} |", cell(&m.label));
    }
    let _ = write!(s, "\n|---|");
    for _ in &r.models {
        let _ = write!(s, "---|");
    }
    s.push('\n');
    for &h in &r.horizons {
        let _ = write!(s, "| {h} |");
        for m in &r.models {
            match r.entry(&m.label, h) {
                Some(e) => {
                    let _ = write!(s, " {:.4} ± {:.4} |", e.rmse.mean, e.rmse.std);
                }
                None => s.push_str(" – |"),
            }
        }
        s.push('\n');
    }
    let _ = writeln!(s, "\n## All metrics\n");
    s.push_str(
        "| model | algorithm | h | episodes | partial | RMSE mean ± std | RMSE min / median / max | RMSE pooled | 1 − Z_E mean ± std | 1 − Z_E min / max | sparse sim. mean ± std |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for e in &r.entries {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.4} ± {:.4} | {:.4} / {:.4} / {:.4} | {:.4} | {:.4} ± {:.4} | {:.4} / {:.4} | {:.4} ± {:.4} |",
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
            e.sparse_similarity.std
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
    for e in &r.entries {
        let _ = write!(s, "| {} | {} |", cell(&e.model), e.horizon);
        for v in &e.rmse_per_var {
            let _ = write!(s, " {:.4} |", v.mean);
        }
        s.push('\n');
    }
    s
}

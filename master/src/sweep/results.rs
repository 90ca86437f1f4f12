//! `DIR/results.csv` (one row per point), `DIR/report.md` (the best points, the figures) and
//! `DIR/figures/economy_vs_<axis>.svg`, made from the points' `point.json` only, so that every executor produces
//! them the same way.
//!
//! Numbers are written with Rust's shortest round-trip form, so two files agree exactly when their values do.
//! Points are ranked on the mean of their charge-balanced mpg over the evaluation cycles; a point with an evaluation
//! that left the trace or has no balanced figure is not ranked (its economy is not comparable).

use std::fmt::Write as _;
use std::path::Path;

use hevsim_report::{line_chart, Band, Series, Table};

use super::point::PointResult;
use super::spec::{eval_folder, Sweep};
use crate::error::{io_error, Error, Result};

/// How many points the report's table shows.
pub const BEST: usize = 10;

fn num(x: f64) -> String {
    format!("{x:?}")
}

fn opt(x: Option<f64>) -> String {
    x.map(num).unwrap_or_default()
}

fn cell(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The column prefix of an evaluation cycle.
fn cycle_key(cycle: &str) -> String {
    eval_folder(cycle)
        .trim_start_matches("evaluate_")
        .to_string()
}

/// The header of results.csv.
pub fn header(sweep: &Sweep, cycles: &[String]) -> Vec<String> {
    let mut h = vec!["point".to_string()];
    h.extend(sweep.axes.iter().cloned());
    for k in [
        "strategy",
        "warm_start",
        "learning_config",
        "cycle",
        "iterations",
        "seed",
    ] {
        if !sweep.axes.iter().any(|a| a == k) {
            h.push(k.to_string());
        }
    }
    for c in cycles {
        let k = cycle_key(c);
        for col in [
            "balanced_mpg",
            "balance_method",
            "corrected_mpg",
            "trace_followed",
        ] {
            h.push(format!("{k}_{col}"));
        }
    }
    h.extend(
        [
            "iterations_to_converge",
            "final_greedy_corrected_mpg",
            "wall_s",
            "cpu_s",
        ]
        .map(String::from),
    );
    h
}

/// The mean balanced mpg over the evaluation cycles, if every evaluation is comparable.
pub fn score(r: &PointResult) -> Option<f64> {
    let mut sum = 0.0;
    for e in &r.evaluations {
        if !e.trace_followed {
            return None;
        }
        sum += e.balanced_mpg?;
    }
    (!r.evaluations.is_empty()).then(|| sum / r.evaluations.len() as f64)
}

/// The ranked points, best first (ties in point-name order).
pub fn ranked(results: &[PointResult]) -> Vec<(&PointResult, f64)> {
    let mut r: Vec<(&PointResult, f64)> = results
        .iter()
        .filter_map(|r| Some((r, score(r)?)))
        .collect();
    r.sort_by(|a, b| {
        b.1.total_cmp(&a.1)
            .then_with(|| a.0.point.name.cmp(&b.0.point.name))
    });
    r
}

/// Writes results.csv, report.md and the figures for `results` (in sweep order).
pub fn write(sweep: &Sweep, results: &[PointResult], out: &Path) -> Result<()> {
    let cycles: Vec<String> = results
        .first()
        .map(|r| r.point.settings.evaluate.clone())
        .unwrap_or_default();
    let mut csv = header(sweep, &cycles).join(",") + "\n";
    for r in results {
        let s = &r.point.settings;
        let mut row = vec![r.point.name.clone()];
        for a in &sweep.axes {
            row.push(
                r.point
                    .values
                    .iter()
                    .find(|(k, _)| k == a)
                    .map_or(String::new(), |(_, v)| v.clone()),
            );
        }
        for (k, v) in [
            ("strategy", s.strategy.clone()),
            ("warm_start", s.warm_start.clone()),
            ("learning_config", s.learning_config.clone()),
            ("cycle", s.cycle.clone()),
            ("iterations", s.iterations.to_string()),
            ("seed", s.seed.to_string()),
        ] {
            if !sweep.axes.iter().any(|a| a == k) {
                row.push(v);
            }
        }
        for c in &cycles {
            match r.evaluations.iter().find(|e| &e.cycle == c) {
                Some(e) => row.extend([
                    opt(e.balanced_mpg),
                    e.balance_method.clone(),
                    opt(e.corrected_mpg),
                    e.trace_followed.to_string(),
                ]),
                None => row.extend(std::iter::repeat_n(String::new(), 4)),
            }
        }
        row.extend([
            r.iterations_to_converge
                .map(|i| i.to_string())
                .unwrap_or_default(),
            opt(r.final_greedy_corrected_mpg),
            num(r.wall_seconds),
            opt(r.cpu_seconds),
        ]);
        let cells: Vec<String> = row.iter().map(|c| cell(c)).collect();
        csv.push_str(&(cells.join(",") + "\n"));
    }
    write_atomic(&out.join("results.csv"), &csv)?;
    let figures = figures(sweep, results, &cycles, &out.join("figures"))?;
    write_atomic(
        &out.join("report.md"),
        &report(sweep, results, &cycles, &figures),
    )
}

fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|e| io_error(path, "cannot write", e))?;
    std::fs::rename(&tmp, path).map_err(|e| io_error(path, "cannot write", e))
}

fn report(
    sweep: &Sweep,
    results: &[PointResult],
    cycles: &[String],
    figures: &[(String, String)],
) -> String {
    let mut md = format!(
        "# Sweep {}\n\n{} points over {}; each evaluated, charge-balanced, on {}.\n\n",
        sweep.file.display(),
        results.len(),
        if sweep.axes.is_empty() {
            "no axis".to_string()
        } else {
            sweep.axes.join(", ")
        },
        cycles.join(", ")
    );
    let ranked = ranked(results);
    let _ = writeln!(
        md,
        "## Best points\n\nRanked on the mean charge-balanced mpg over the evaluation cycles. {} of {} points are \
         ranked; the others have an evaluation that did not follow the trace or has no balanced figure.\n",
        ranked.len(),
        results.len()
    );
    let mut h: Vec<String> = vec!["rank".into(), "point".into()];
    h.extend(sweep.axes.iter().cloned());
    h.extend(cycles.iter().map(|c| format!("{c} balanced mpg")));
    h.extend(["mean".into(), "iterations to converge".into()]);
    let mut t = Table::new(&h);
    for (i, (r, m)) in ranked.iter().take(BEST).enumerate() {
        let mut row = vec![
            (i + 1).to_string(),
            format!("[{0}]({0}/point.json)", r.point.name),
        ];
        row.extend(r.point.values.iter().map(|(_, v)| v.clone()));
        row.extend(
            r.evaluations
                .iter()
                .map(|e| e.balanced_mpg.map_or("-".into(), |x| format!("{x:.2}"))),
        );
        row.push(format!("{m:.2}"));
        row.push(
            r.iterations_to_converge
                .map_or("-".into(), |i| i.to_string()),
        );
        t.row(&row);
    }
    md.push_str(&t.markdown());
    if !figures.is_empty() {
        md.push_str("\n## Economy against each axis\n\nThe mean charge-balanced mpg over the ranked points at each value of the axis, with their range (min to max).\n\n");
        for (axis, f) in figures {
            let _ = writeln!(md, "![economy against {axis}]({f})\n");
        }
    }
    let wall: f64 = results.iter().map(|r| r.wall_seconds).sum();
    let cpu: Option<f64> = results.iter().map(|r| r.cpu_seconds).sum();
    let _ = writeln!(
        md,
        "## Cost\n\nPoint wall time, summed: {wall:.1} s ({:.1} s per point); CPU time, summed: {}.",
        wall / results.len().max(1) as f64,
        cpu.map_or("not known".into(), |c| format!("{c:.1} s"))
    );
    md
}

/// One figure per axis: (axis, relative path).
fn figures(
    sweep: &Sweep,
    results: &[PointResult],
    cycles: &[String],
    dir: &Path,
) -> Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    for axis in &sweep.axes {
        let mut values: Vec<String> = Vec::new();
        for r in results {
            if let Some((_, v)) = r.point.values.iter().find(|(k, _)| k == axis) {
                if !values.contains(v) {
                    values.push(v.clone());
                }
            }
        }
        let numeric: Option<Vec<f64>> = values.iter().map(|v| v.parse::<f64>().ok()).collect();
        let (xs, label) = match numeric {
            Some(mut x) => {
                let mut pairs: Vec<(f64, String)> = x.drain(..).zip(values.drain(..)).collect();
                pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (x, v): (Vec<f64>, Vec<String>) = pairs.into_iter().unzip();
                values = v;
                (x, axis.clone())
            }
            None => (
                (0..values.len()).map(|i| i as f64).collect(),
                format!(
                    "{axis}: {}",
                    values
                        .iter()
                        .enumerate()
                        .map(|(i, v)| format!("{i} = {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ),
        };
        let mut series = Vec::new();
        for (ci, c) in cycles.iter().enumerate() {
            let (mut x, mut y, mut lo, mut hi) = (vec![], vec![], vec![], vec![]);
            for (xv, v) in xs.iter().zip(&values) {
                let at: Vec<f64> = results
                    .iter()
                    .filter(|r| score(r).is_some())
                    .filter(|r| r.point.values.iter().any(|(k, w)| k == axis && w == v))
                    .filter_map(|r| r.evaluations.get(ci).and_then(|e| e.balanced_mpg))
                    .collect();
                if at.is_empty() {
                    continue;
                }
                x.push(*xv);
                y.push(at.iter().sum::<f64>() / at.len() as f64);
                lo.push(at.iter().copied().fold(f64::INFINITY, f64::min));
                hi.push(at.iter().copied().fold(f64::NEG_INFINITY, f64::max));
            }
            if !x.is_empty() {
                series.push(Series {
                    name: c.clone(),
                    x,
                    y,
                    band: Some(Band { lo, hi }),
                });
            }
        }
        if series.is_empty() {
            continue;
        }
        crate::paths::output_dir(dir)?;
        let file = format!(
            "economy_vs_{}.svg",
            axis.replace(|c: char| !c.is_ascii_alphanumeric(), "_")
        );
        line_chart(
            &dir.join(&file),
            &format!("Charge-balanced economy against {axis}"),
            &label,
            "charge-balanced mpg",
            &series,
        )
        .map_err(Error::new)?;
        out.push((axis.clone(), format!("figures/{file}")));
    }
    Ok(out)
}

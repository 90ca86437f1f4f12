//! The report's figures (SVG): learning curves (paper Figs. 5, 13), Q-value and optimal-action maps at
//! initialisation and at the end (Figs. 6-9, 14-15), engine and EM operating points over their efficiency maps
//! (Figs. 10-12) and time series (Figs. 16-18).

use std::path::{Path, PathBuf};

use crate::commands::{run_once, RunRequest, SystemArgs};
use crate::error::{Error, Result};
use crate::system::ControllerSetup;
use hevsim_control::{persist, LearningState, QConfig, WarmStart};
use hevsim_report::learning_stats::{smoothing_window, RunSet};
use hevsim_report::qtable_figures::q_value_maps;
use hevsim_report::results::{model, Results, CYCLES, WARM_STARTS};
use hevsim_report::run_figures::{operating_point_figures, time_series_figure};
pub use hevsim_report::Figure;
use hevsim_report::{finite_series, line_chart, read_csv, Band, FigureList, Series};

fn err(e: String) -> Error {
    Error::new(e)
}

/// Every figure; returns the list for the report.
pub fn all(r: &Results, system: &SystemArgs, out: &Path) -> Result<Vec<Figure>> {
    let dir = out.join("figures");
    crate::paths::output_dir(&dir)?;
    let mut o = FigureList::new(&dir);
    let sets = RunSet::new(r);
    learning_curves(r, &sets, &mut o)?;
    for config in &r.configs {
        // Q-value maps and the tables' operating points: Q-learning's tables only.
        if super::learner(config).strategy != "qlearning" {
            continue;
        }
        let sys = super::system_with(system, config)?;
        for ws in WARM_STARTS {
            let Some(tr) = r
                .trained
                .iter()
                .find(|t| &t.config == config && t.warm_start == ws)
            else {
                continue;
            };
            let init = initial_table(&sys, config, ws, &out.join("init").join(config).join(ws))?;
            let fin = tr.dir.join("qtable_seed1.json");
            for (when, q) in [("init", &init), ("final", &fin)] {
                let state = persist::load(q).map_err(|e| Error::new(e.to_string()))?;
                q_value_maps(&state, config, ws, when, &mut o).map_err(err)?;
                // Operating points of the greedy policy of this table on UDDS.
                let run = out.join("ops").join(config).join(ws).join(when);
                let setup = ControllerSetup {
                    strategy: "qlearning".into(),
                    warm_start: ws.into(),
                    learning: "off".into(),
                    seed: 1,
                    qtable_path: q.display().to_string(),
                };
                run_once(
                    &sys,
                    &RunRequest {
                        cycle: "udds",
                        setup,
                        qtable: Some(q),
                        out: &run,
                        learned_plant: None,
                    },
                )?;
                let ts = read_csv(&run.join("timeseries.csv")).map_err(err)?;
                operating_point_figures(
                    &ts,
                    &sys.plant_model()?.maps,
                    model(&r.plant).params.fuel_lhv,
                    &format!("{config}_{ws}_{when}"),
                    &format!("{config}, {ws} start, {when}"),
                    &mut o,
                )
                .map_err(err)?;
            }
        }
    }
    // Time series: the learned controller (ECMS warm start, seed 1, each configuration) against ECMS.
    for (cycle, label) in CYCLES {
        let mut runs: Vec<(String, PathBuf)> = vec![(
            "ECMS".into(),
            out.join("eval")
                .join("ecms")
                .join(cycle)
                .join("timeseries.csv"),
        )];
        for config in &r.configs {
            runs.push((
                learned_run_name(config),
                out.join("eval")
                    .join(config)
                    .join("ecms")
                    .join("seed1")
                    .join(cycle)
                    .join("timeseries.csv"),
            ));
        }
        for (name, path) in runs {
            if !path.exists() {
                continue;
            }
            let ts = read_csv(&path).map_err(err)?;
            let slug: String = name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            let p = o.path(
                &format!("ts_{cycle}_{slug}.svg"),
                format!("{label}: {name}, time series (Figs. 16-18)"),
            );
            time_series_figure(&ts, &format!("{label}: {name}"), &p).map_err(err)?;
        }
    }
    Ok(o.into_figures())
}

/// The name of a configuration's learned controller (ECMS start) in figure titles: the supervisor's sets are the
/// `supervisor` strategy, every other configuration is Q-learning.
pub fn learned_run_name(config: &str) -> String {
    let l = super::learner(config);
    if l.strategy == "supervisor" {
        let cycles = l.cycle.to_uppercase().replace(',', ", ");
        format!("supervisor ({config}, trained on {cycles}, ECMS start)")
    } else {
        format!("Q-learning ({config}, ECMS start)")
    }
}

/// The y label of the learning curves: they plot the 0.30-corrected economy (one greedy run per evaluation), while
/// the report's tables rank on the charge-balanced one; the axis says which.
pub const LEARNING_CURVE_Y_LABEL: &str = "0.30-corrected mpg (not charge-balanced)";

fn learning_curves(r: &Results, sets: &RunSet, o: &mut FigureList) -> Result<()> {
    for config in &r.configs {
        let mut mpg = Vec::new();
        let mut ret = Vec::new();
        for ws in WARM_STARTS {
            let Some(s) = sets.get(config, ws) else {
                continue;
            };
            let x: Vec<f64> = (1..=s.corrected.iter().map(Vec::len).min().unwrap_or(0))
                .map(|i| i as f64)
                .collect();
            mpg.push(finite_series(format!("{ws} start"), &x, &s.smoothed));
            let (m, lo, hi) = hevsim_report::stats::mean_min_max(&s.greedy_return);
            ret.push(Series {
                name: format!("{ws} start"),
                x,
                y: m,
                band: Some(Band { lo, hi }),
            });
        }
        let p = o.path(
            &format!("learning_{config}_mpg.svg"),
            format!(
                "{config}: greedy-policy SOC-corrected economy per iteration (trailing mean over {} iterations), mean \
                 and min-max over seeds (Figs. 5, 13); greedy evaluations that did not follow the trace are left out",
                smoothing_window(r.iterations as usize)
            ),
        );
        line_chart(
            &p,
            &format!("Learning ({config}): greedy policy"),
            "iteration",
            LEARNING_CURVE_Y_LABEL,
            &mpg,
        )
        .map_err(err)?;
        let p = o.path(
            &format!("learning_{config}_return.svg"),
            format!("{config}: sum of rewards of the greedy run (R_tot) per iteration, mean and min-max over seeds"),
        );
        line_chart(
            &p,
            &format!("Learning ({config}): R_tot"),
            "iteration",
            "sum of rewards",
            &ret,
        )
        .map_err(err)?;
    }
    Ok(())
}

/// The table at initialisation: cold and heuristic from the configuration, the ECMS start after its first
/// (ECMS-driven) iteration, trained for one iteration into `dir`.
fn initial_table(
    sys: &crate::system::LoadedSystem,
    config: &str,
    ws: &str,
    dir: &Path,
) -> Result<PathBuf> {
    crate::paths::output_dir(dir)?;
    let file = dir.join("qtable_seed1.json");
    if ws == "ecms" {
        let cfg = crate::training::TrainConfig {
            strategy: "qlearning".into(),
            cycle: "udds".into(),
            warm_start: ws.into(),
            iterations: 1,
            seeds: vec![1],
            jobs: 1,
            out: dir.to_owned(),
            quiet: true,
        };
        crate::training::train(sys, &cfg)?;
    } else {
        let qc = QConfig::named(config).map_err(|e| Error::new(e.to_string()))?;
        let w: WarmStart = ws
            .parse()
            .map_err(|e: hevsim_control::ControlError| Error::new(e.to_string()))?;
        persist::save(&file, &LearningState::new(qc, w, 1))
            .map_err(|e| Error::new(e.to_string()))?;
    }
    Ok(file)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_supervisor_time_series_is_titled_as_the_supervisor() {
        assert_eq!(
            learned_run_name("supervisor"),
            "supervisor (supervisor, trained on UDDS, ECMS start)"
        );
        assert_eq!(
            learned_run_name("supervisor-mix"),
            "supervisor (supervisor-mix, trained on UDDS, HWFET, WLTC, ECMS start)"
        );
        assert_eq!(
            learned_run_name("learning"),
            "Q-learning (learning, ECMS start)"
        );
        // The title as the figure writes it into the SVG.
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("timeseries.csv");
        let mut text = String::from(
            "time,speed_ref,vehicle_speed,soc,fuel_rate,fuel_mass,torque_demand,em_torque,engine_torque\n",
        );
        for t in 0..20 {
            let v = t as f64 * 0.5;
            text.push_str(&format!(
                "{t},{v},{v},0.6,0.3,{},50,20,30\n",
                0.3 * t as f64
            ));
        }
        std::fs::write(&csv, text).unwrap();
        let ts = read_csv(&csv).unwrap();
        let svg = dir.path().join("ts.svg");
        time_series_figure(
            &ts,
            &format!("UDDS: {}", learned_run_name("supervisor")),
            &svg,
        )
        .unwrap();
        let svg = std::fs::read_to_string(&svg).unwrap();
        assert!(
            svg.contains("UDDS: supervisor (supervisor, trained on UDDS, ECMS start)"),
            "the title names the supervisor"
        );
        assert!(!svg.contains("Q-learning"), "not Q-learning");
    }

    #[test]
    fn the_learning_curve_axis_says_which_economy() {
        assert!(LEARNING_CURVE_Y_LABEL.contains("0.30-corrected"));
        assert!(LEARNING_CURVE_Y_LABEL.contains("not charge-balanced"));
    }
}

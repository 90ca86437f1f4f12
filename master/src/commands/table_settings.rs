//! The controller settings a Q-table file records, for `hevsim evaluate`: a table is evaluated with the settings it
//! was learned with, taken from the file, so a table from `hevsim train --learning-config learning` needs no flag.
//!
//! The file records its learning configuration (`config`: the named preset it started from and every value), its
//! warm start and its seed ([`hevsim_control::persist`]). The controller FMU takes the preset by name
//! (`learning_config`) and the values it exposes as parameters (`epsilon`, `alpha`, `gamma`, `s_dis`, `s_chg`,
//! `eta_dis`, `eta_chg`, and `fuel_lhv` for the reward's heating value); the warm start and the seed are protocol
//! parameters the master sets itself. A value the user also sets (`--set controller.NAME=VALUE` or the system file)
//! must agree with the file: a table evaluated with another configuration than its own is not that table's
//! result, so a conflict is an error naming both values. A file whose configuration the preset and these
//! parameters cannot reproduce (a value that has no parameter differs from the preset's) is refused too, naming
//! the field: its evaluation would silently use other constants.

use std::path::Path;

use hevsim_control::supervisor_file::{self, SupervisorState};
use hevsim_control::{persist, AlphaSchedule, LearningState, QConfig};

/// Whether `path` holds a `supervisor` file (its `format`), read before the file's full check so that each format
/// reports its own errors.
fn is_supervisor_file(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v.get("format").and_then(|f| f.as_str()) == Some(supervisor_file::FORMAT))
}

use crate::bail;
use crate::error::{Error, Result};

/// A recorded value: the controller parameter that carries it and its value.
#[derive(Debug, Clone, PartialEq)]
pub enum Recorded {
    Text(String),
    Real(f64),
}

impl Recorded {
    fn as_parameter(&self) -> String {
        match self {
            Recorded::Text(s) => s.clone(),
            Recorded::Real(x) => format!("{x:?}"),
        }
    }

    /// Whether the user's value `v` (as written after `=`) is this value.
    fn agrees(&self, v: &str) -> bool {
        match self {
            Recorded::Text(s) => s == v.trim(),
            Recorded::Real(x) => v.trim().parse::<f64>().is_ok_and(|u| u == *x),
        }
    }
}

/// What a Q-table file fixes for its evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct TableSettings {
    /// The controller's strategy the file belongs to: `qlearning`, or `supervisor` for a supervisor file.
    pub strategy: &'static str,
    /// Controller parameters, in the order they are applied.
    pub parameters: Vec<(&'static str, Recorded)>,
    pub warm_start: String,
    pub seed: i32,
    /// The plant the file was learned on (`None`: the file records none).
    pub plant: Option<hevsim_control::PlantRecord>,
}

impl TableSettings {
    /// Reads the file's settings. Errors name the file (unreadable, not a Q table, a seed the controller's Integer
    /// parameter cannot hold, a configuration the controller's parameters cannot reproduce).
    pub fn read(path: &Path) -> Result<TableSettings> {
        if is_supervisor_file(path) {
            let st = supervisor_file::load(path).map_err(|e| Error::new(e.to_string()))?;
            return Self::of_supervisor(&st).map_err(|e| e.context(path.display()));
        }
        let st = persist::load(path).map_err(|e| Error::new(e.to_string()))?;
        Self::of(&st).map_err(|e| e.context(path.display()))
    }

    /// The settings of a `supervisor` file: its configuration, its adaptive law and predictor, start and seed.
    pub fn of_supervisor(st: &SupervisorState) -> Result<TableSettings> {
        let c = &st.config;
        let list = |xs: &[f64]| {
            Recorded::Text(
                xs.iter()
                    .map(|x| format!("{x:?}"))
                    .collect::<Vec<_>>()
                    .join(","),
            )
        };
        let l = &st.law;
        let parameters = vec![
            ("supervisor_margins", list(&c.margins_nm)),
            ("supervisor_speed_edges", list(&c.speed_edges_mps)),
            ("supervisor_demand_edges", list(&c.demand_edges_nm)),
            ("supervisor_epsilon0", Recorded::Real(c.epsilon0)),
            (
                "supervisor_epsilon_half_life",
                Recorded::Real(c.epsilon_half_life),
            ),
            (
                "supervisor_epsilon_last_iteration",
                Recorded::Text(c.epsilon_last_iteration.to_string()),
            ),
            (
                "supervisor_search_iterations",
                Recorded::Text(c.search_iterations.to_string()),
            ),
            (
                "supervisor_warm_visits",
                Recorded::Text(c.warm_visits.to_string()),
            ),
            ("aecms_soc_target", Recorded::Real(l.soc_target)),
            ("aecms_kp", Recorded::Real(l.kp)),
            ("aecms_ki", Recorded::Real(l.ki)),
            ("aecms_s0", Recorded::Real(l.s0)),
            ("aecms_s_min", Recorded::Real(l.s_min)),
            ("aecms_s_max", Recorded::Real(l.s_max)),
            (
                "aecms_electric_candidate",
                Recorded::Text(l.electric_candidate.to_string()),
            ),
            (
                "pecms_speed_horizon",
                Recorded::Real(st.predictor.speed_horizon_s),
            ),
            (
                "pecms_demand_horizon",
                Recorded::Real(st.predictor.demand_horizon_s),
            ),
            (
                "pecms_demand_max",
                Recorded::Real(st.predictor.demand_max_nm),
            ),
        ];
        let Ok(seed) = i32::try_from(st.seed) else {
            bail!(
                "was learned with seed {}, which the controller's Integer parameter `seed` cannot hold",
                st.seed
            );
        };
        Ok(TableSettings {
            strategy: "supervisor",
            parameters,
            warm_start: st.warm_start.as_str().to_string(),
            seed,
            plant: st.plant.clone(),
        })
    }

    /// The settings of a learning state (see [`TableSettings::read`]).
    pub fn of(st: &LearningState) -> Result<TableSettings> {
        let c = &st.config;
        let alpha = recorded_alpha(c);
        let r = &c.reward;
        let parameters = vec![
            ("learning_config", Recorded::Text(c.name.clone())),
            ("epsilon", Recorded::Real(c.epsilon)),
            ("alpha", Recorded::Real(alpha)),
            ("gamma", Recorded::Real(c.gamma)),
            ("s_dis", Recorded::Real(r.s_dis)),
            ("s_chg", Recorded::Real(r.s_chg)),
            ("eta_dis", Recorded::Real(r.eta_dis)),
            ("eta_chg", Recorded::Real(r.eta_chg)),
            ("fuel_lhv", Recorded::Real(r.q_lhv_j_per_kg)),
        ];
        check_reproducible(c)?;
        let Ok(seed) = i32::try_from(st.seed) else {
            bail!(
                "was learned with seed {}, which the controller's Integer parameter `seed` cannot hold",
                st.seed
            );
        };
        Ok(TableSettings {
            strategy: "qlearning",
            parameters,
            warm_start: st.warm_start.as_str().to_string(),
            seed,
            plant: st.plant.clone(),
        })
    }

    /// Adds the recorded parameters to the user's controller assignments `user` (from `--set` and the system
    /// file): a recorded parameter the user also assigns must agree (else an error naming the parameter, both
    /// values and `file`); the others are added in front.
    pub fn merge_into(&self, user: &mut Vec<(String, String)>, file: &Path) -> Result<()> {
        let mut added = Vec::new();
        for (name, value) in &self.parameters {
            let mut given = user.iter().filter(|(n, _)| n == name).peekable();
            if given.peek().is_none() {
                added.push((name.to_string(), value.as_parameter()));
            }
            for (_, v) in given {
                if !value.agrees(v) {
                    bail!(
                        "controller.{name}={v} (from --set or the system file) conflicts with the Q-table file {}, \
                         which was learned with {name} = {}: evaluate a table with its own settings (drop the \
                         setting, or give {name}={})",
                        file.display(),
                        value.as_parameter(),
                        value.as_parameter()
                    );
                }
            }
        }
        added.append(user);
        *user = added;
        Ok(())
    }
}

/// The controller's `alpha` parameter of a configuration: the constant, or the floor of a visit-count schedule.
fn recorded_alpha(c: &QConfig) -> f64 {
    match c.alpha_schedule {
        AlphaSchedule::Constant => c.alpha,
        AlphaSchedule::VisitCount { min } => min,
    }
}

/// The preset named by `c.name`, with the values the controller exposes as parameters set from `c`, must be `c`
/// itself; else the error names the first field that differs and both values.
fn check_reproducible(c: &QConfig) -> Result<()> {
    let Ok(mut preset) = QConfig::named(&c.name) else {
        bail!(
            "was learned with the configuration {:?}, which is not a named configuration of the controller \
             (paper, learning)",
            c.name
        );
    };
    // as the controller applies them: `alpha` sets the constant and the visit-count floor
    preset.epsilon = c.epsilon;
    preset.alpha = recorded_alpha(c);
    if let AlphaSchedule::VisitCount { min } = &mut preset.alpha_schedule {
        *min = preset.alpha;
    }
    preset.gamma = c.gamma;
    let (p, r) = (&mut preset.reward, &c.reward);
    p.s_dis = r.s_dis;
    p.s_chg = r.s_chg;
    p.eta_dis = r.eta_dis;
    p.eta_chg = r.eta_chg;
    p.q_lhv_j_per_kg = r.q_lhv_j_per_kg;
    if preset == *c {
        return Ok(());
    }
    let (a, b) = (
        serde_json::to_value(c).unwrap_or_default(),
        serde_json::to_value(&preset).unwrap_or_default(),
    );
    let field = first_difference(&a, &b, "config").unwrap_or_else(|| "config".to_string());
    let at = |v: &serde_json::Value| {
        field
            .split('.')
            .skip(1)
            .try_fold(v, |v, k| v.get(k))
            .map_or("(absent)".to_string(), |x| x.to_string())
    };
    bail!(
        "was learned with `{field}` = {}, which the controller cannot reproduce: its configuration {:?} has {} \
         and no parameter for it",
        at(&a),
        c.name,
        at(&b)
    )
}

/// The dotted path of the first field where `a` and `b` differ.
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Option<String> {
    use serde_json::Value::Object;
    match (a, b) {
        (Object(x), Object(y)) => {
            for (k, va) in x {
                let p = format!("{path}.{k}");
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = first_difference(va, vb, &p) {
                            return Some(d);
                        }
                    }
                    None => return Some(p),
                }
            }
            y.keys()
                .find(|k| !x.contains_key(*k))
                .map(|k| format!("{path}.{k}"))
        }
        _ => (a != b).then(|| path.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hevsim_control::WarmStart;

    fn learning_table() -> LearningState {
        LearningState::new(QConfig::learning(), WarmStart::Heuristic, 3)
    }

    #[test]
    fn a_table_records_its_preset_values_warm_start_and_seed() {
        let t = TableSettings::of(&learning_table()).unwrap();
        assert_eq!(t.warm_start, "heuristic");
        assert_eq!(t.seed, 3);
        let get = |n: &str| {
            t.parameters
                .iter()
                .find(|(k, _)| *k == n)
                .unwrap()
                .1
                .clone()
        };
        assert_eq!(get("learning_config"), Recorded::Text("learning".into()));
        assert_eq!(get("gamma"), Recorded::Real(0.9));
        assert_eq!(get("alpha"), Recorded::Real(0.02), "the visit-count floor");
        assert_eq!(get("epsilon").as_parameter(), "0.2");
    }

    #[test]
    fn user_settings_must_agree_with_the_file() {
        let t = TableSettings::of(&learning_table()).unwrap();
        let f = Path::new("q.json");
        // nothing given: every recorded parameter is added, in front of the user's own
        let mut user = vec![("aecms_kp".to_string(), "5".to_string())];
        t.merge_into(&mut user, f).unwrap();
        assert_eq!(
            user[0],
            ("learning_config".to_string(), "learning".to_string())
        );
        assert_eq!(user.last().unwrap().0, "aecms_kp");
        assert_eq!(user.len(), t.parameters.len() + 1);
        // agreeing values (another spelling of the same number) are kept once
        let mut user = vec![
            ("learning_config".to_string(), "learning".to_string()),
            ("gamma".to_string(), "0.90".to_string()),
        ];
        t.merge_into(&mut user, f).unwrap();
        assert_eq!(user.iter().filter(|(n, _)| n == "gamma").count(), 1);
        assert_eq!(
            user.iter().filter(|(n, _)| n == "learning_config").count(),
            1
        );
        // a conflict names the parameter, both values and the file
        for (name, v, recorded) in [
            ("learning_config", "paper", "learning"),
            ("gamma", "1", "0.9"),
            ("s_dis", "abc", "3.0"),
        ] {
            let mut user = vec![(name.to_string(), v.to_string())];
            let e = t.merge_into(&mut user, f).unwrap_err().to_string();
            assert!(
                e.contains(&format!("{name}={v}"))
                    && e.contains(&format!("{name} = {recorded}"))
                    && e.contains("q.json"),
                "{e}"
            );
        }
    }

    #[test]
    fn a_configuration_the_parameters_cannot_reproduce_is_refused() {
        let mut st = learning_table();
        st.config.reward.distance_credit_kg_per_m = 1e-4;
        let e = TableSettings::of(&st).unwrap_err().to_string();
        assert!(
            e.contains("config.reward.distance_credit_kg_per_m") && e.contains("0.0001"),
            "{e}"
        );
        let mut st = learning_table();
        st.config.name = "mine".into();
        let e = TableSettings::of(&st).unwrap_err().to_string();
        assert!(e.contains("\"mine\""), "{e}");
        // the exposed values may differ from the preset's
        let mut st = learning_table();
        st.config.gamma = 0.5;
        st.config.reward.s_chg = 2.0;
        st.config.alpha = 0.05;
        st.config.alpha_schedule = AlphaSchedule::VisitCount { min: 0.05 };
        TableSettings::of(&st).unwrap();
        let mut st = learning_table();
        st.seed = u64::MAX;
        let e = TableSettings::of(&st).unwrap_err().to_string();
        assert!(e.contains(&u64::MAX.to_string()), "{e}");
    }
}

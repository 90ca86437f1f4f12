//! A Q-table file as figures and facts: its Q values over (speed, action) per torque-demand bin, its greedy
//! (optimal) EM torque over (speed, torque demand), and its largest |Q| with its greedy actions (whether learning
//! changed the policy).

use std::path::Path;

use hevsim_control::{persist, LearningState, QTable};

use crate::figure_list::FigureList;
use crate::figures::{heatmap, Heatmap};

/// The Q-value maps (one panel per torque-demand bin, SOC bins averaged) and the greedy-action map of `state`, the
/// table of configuration `config` with warm start `ws` at `when` (`init` or `final`).
pub fn q_value_maps(
    state: &LearningState,
    config: &str,
    ws: &str,
    when: &str,
    o: &mut FigureList,
) -> Result<(), String> {
    let c = &state.config;
    let q: &QTable = &state.q;
    let (ns, nt) = (c.speed_bins_mph.len(), c.torque_bins_nm.len());
    let per_soc = q.n_states() / (ns * nt).max(1);
    let speed_ticks: Vec<String> = c.speed_bins_mph.iter().map(|v| format!("{v:.0}")).collect();
    let action_ticks: Vec<String> = c.actions_nm.iter().map(|v| format!("{v:.0}")).collect();
    // Q over (speed, action), one panel per torque-demand bin (SOC bins, if any, averaged).
    let state_of = |sb: usize, tb: usize, k: usize| (sb * nt + tb) * per_soc + k;
    let maps: Vec<Heatmap> = (0..nt)
        .map(|tb| Heatmap {
            title: "",
            x_label: "speed [mph]",
            y_label: "EM torque [N.m]",
            x_ticks: speed_ticks.clone(),
            y_ticks: action_ticks.clone(),
            values: (0..c.actions_nm.len())
                .map(|a| {
                    (0..ns)
                        .map(|sb| {
                            (0..per_soc)
                                .map(|k| q.get(state_of(sb, tb, k), a))
                                .sum::<f64>()
                                / per_soc as f64
                        })
                        .collect()
                })
                .collect(),
            decimals: None,
        })
        .collect();
    let titles: Vec<String> = c
        .torque_bins_nm
        .iter()
        .map(|t| format!("torque demand {t:.0} N.m"))
        .collect();
    let maps: Vec<Heatmap> = maps
        .into_iter()
        .zip(&titles)
        .map(|(mut m, t)| {
            m.title = t;
            m
        })
        .collect();
    let p = o.path(
        &format!("q_{config}_{ws}_{when}.svg"),
        format!("{config}, {ws} start, Q values at {when} (Figs. 6, 7, 14, 15)"),
    );
    heatmap(
        &p,
        &format!("Q values: {config}, {ws} start, {when}"),
        &maps,
    )?;
    // Optimal (greedy) EM torque over (speed, torque demand).
    let values: Vec<Vec<f64>> = (0..nt)
        .map(|tb| {
            (0..ns)
                .map(|sb| c.actions_nm[q.greedy(state_of(sb, tb, per_soc / 2), c.default_action)])
                .collect()
        })
        .collect();
    let hm = Heatmap {
        title: "greedy EM torque [N.m]",
        x_label: "speed [mph]",
        y_label: "torque demand [N.m]",
        x_ticks: speed_ticks,
        y_ticks: c.torque_bins_nm.iter().map(|v| format!("{v:.0}")).collect(),
        values,
        decimals: Some(0),
    };
    let p = o.path(
        &format!("policy_{config}_{ws}_{when}.svg"),
        format!("{config}, {ws} start, optimal EM torque at {when} (Figs. 8, 9)"),
    );
    heatmap(
        &p,
        &format!("Optimal action: {config}, {ws} start, {when}"),
        &[hm],
    )
}

/// Largest |Q| of a table file, and its greedy actions (to tell whether the policy changed).
pub fn q_table_facts(path: &Path) -> Option<(f64, Vec<usize>)> {
    let st = persist::load(path).ok()?;
    let q = &st.q;
    let mut max = 0.0f64;
    let mut greedy = Vec::with_capacity(q.n_states());
    for s in 0..q.n_states() {
        for a in 0..q.n_actions() {
            max = max.max(q.get(s, a).abs());
        }
        greedy.push(q.greedy(s, st.config.default_action));
    }
    Some((max, greedy))
}

#[cfg(test)]
mod tests {
    use super::*;
    use hevsim_control::{QConfig, WarmStart};

    #[test]
    fn facts_of_a_table_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("qtable.json");
        let mut state = LearningState::new(QConfig::named("paper").unwrap(), WarmStart::Cold, 1);
        let best = state.q.n_actions() - 1;
        state.q.set(0, best, -2.5);
        state.q.set(0, 0, 1.5);
        persist::save(&path, &state).unwrap();
        let (max, greedy) = q_table_facts(&path).unwrap();
        assert_eq!(max, 2.5);
        assert_eq!(greedy.len(), state.q.n_states());
        assert_eq!(greedy[0], state.q.greedy(0, state.config.default_action));
        assert!(q_table_facts(&dir.path().join("none.json")).is_none());
    }

    #[test]
    fn maps_are_written_and_listed() {
        let dir = tempfile::tempdir().unwrap();
        let state = LearningState::new(QConfig::named("paper").unwrap(), WarmStart::Cold, 1);
        let mut list = FigureList::new(dir.path());
        q_value_maps(&state, "paper", "cold", "init", &mut list).unwrap();
        let figs = list.into_figures();
        assert_eq!(figs.len(), 2);
        for f in &figs {
            let name = f.file.strip_prefix("figures/").unwrap();
            let svg = std::fs::read_to_string(dir.path().join(name)).unwrap();
            assert!(svg.starts_with("<svg"), "{name}");
        }
    }
}

//! The state-action value table, its action selection (greedy with a documented tie-break, epsilon-greedy) and the
//! Q update of paper eq. 25 / Table 2 line 20.

use crate::config::{AlphaSchedule, QConfig};
use crate::rng::SplitMix64;
use hevsim_powertrain::float;

/// One experience step: in state `s` the action `a` was applied, reward `r` was observed, the next state is
/// `s_next`. Indices are `u32` to keep the episode buffer compact (24 bytes per step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    pub s: u32,
    pub a: u32,
    pub r: f64,
    pub s_next: u32,
}

/// Q values, `n_states x n_actions`, row-major (one row per state), with a visit count per cell (the number of
/// updates the cell received; kept only by configurations that use it, see [`QConfig::tracks_visits`], else 0).
#[derive(Debug, Clone, PartialEq)]
pub struct QTable {
    n_states: usize,
    n_actions: usize,
    values: Vec<f64>,
    visits: Vec<u64>,
}

impl QTable {
    /// A table with every value equal to `fill` (cold start: 0).
    pub fn new(n_states: usize, n_actions: usize, fill: f64) -> Self {
        QTable {
            n_states,
            n_actions,
            values: vec![fill; n_states * n_actions],
            visits: vec![0; n_states * n_actions],
        }
    }

    /// A table from row-major values, visit counts 0; `None` if the length is not `n_states * n_actions`.
    pub fn from_values(n_states: usize, n_actions: usize, values: Vec<f64>) -> Option<Self> {
        (values.len() == n_states * n_actions).then(|| QTable {
            n_states,
            n_actions,
            values,
            visits: vec![0; n_states * n_actions],
        })
    }

    /// The same table with these row-major visit counts; `None` if the length is not `n_states * n_actions`.
    pub fn with_visits(mut self, visits: Vec<u64>) -> Option<Self> {
        (visits.len() == self.values.len()).then(|| {
            self.visits = visits;
            self
        })
    }

    /// The heuristic warm start (paper Section III.B.1): 0 everywhere, then `rule.value` (1.0) in every cell whose
    /// speed-bin value < 20 mph, torque-demand-bin value > 50 N.m and action value >= 200 N.m. With the paper's
    /// configuration these are speed bins {0, 16} mph x torque bins {100, 200, 300, 400} N.m x actions 17, 18, 19
    /// (213.2, 231.6, 250 N.m): 24 cells. With SOC bins the rule applies in every SOC bin. Visit counts stay 0.
    pub fn heuristic(config: &QConfig) -> Self {
        let h = &config.heuristic;
        let mut q = QTable::new(config.n_states(), config.n_actions(), 0.0);
        for (i, &v) in config.speed_bins_mph.iter().enumerate() {
            for (j, &t) in config.torque_bins_nm.iter().enumerate() {
                if v < h.speed_below_mph && t > h.torque_demand_above_nm {
                    for k in 0..config.n_soc_bins() {
                        let s = config.state_index_soc(i, j, k);
                        for (a, &em) in config.actions_nm.iter().enumerate() {
                            if em >= h.em_torque_at_least_nm {
                                q.set(s, a, h.value);
                            }
                        }
                    }
                }
            }
        }
        q
    }

    pub fn n_states(&self) -> usize {
        self.n_states
    }

    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// All values, row-major.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// All visit counts, row-major.
    pub fn visits(&self) -> &[u64] {
        &self.visits
    }

    /// The visit counts of state `s` (one per action).
    pub fn visits_row(&self, s: usize) -> &[u64] {
        &self.visits[s * self.n_actions..(s + 1) * self.n_actions]
    }

    /// Visit count of a cell.
    #[inline]
    pub fn visit_count(&self, s: usize, a: usize) -> u64 {
        self.visits[s * self.n_actions + a]
    }

    pub fn set_visit_count(&mut self, s: usize, a: usize, n: u64) {
        self.visits[s * self.n_actions + a] = n;
    }

    /// The values of state `s` (one per action).
    #[inline]
    pub fn row(&self, s: usize) -> &[f64] {
        &self.values[s * self.n_actions..(s + 1) * self.n_actions]
    }

    #[inline]
    pub fn get(&self, s: usize, a: usize) -> f64 {
        self.values[s * self.n_actions + a]
    }

    #[inline]
    pub fn set(&mut self, s: usize, a: usize, v: f64) {
        self.values[s * self.n_actions + a] = v;
    }

    /// max_a Q(s, a).
    #[inline]
    pub fn max(&self, s: usize) -> f64 {
        row_max(self.row(s))
    }

    /// Greedy action of state `s`: an action of maximal Q value; among several, the one whose index is nearest
    /// `default_action`; if two are equally near (one below, one above), the **lower** index (the smaller EM torque,
    /// i.e. the one that uses less battery) wins. So on an all-equal row (cold start) the default action is chosen,
    /// as in the paper's cold start at 65.8 N.m.
    #[inline]
    pub fn greedy(&self, s: usize, default_action: usize) -> usize {
        let row = self.row(s);
        let mut best = 0;
        let mut best_v = f64::NEG_INFINITY;
        let mut best_d = usize::MAX;
        for (a, &v) in row.iter().enumerate() {
            let d = a.abs_diff(default_action);
            // Scanning upwards, an equally near later index is the upper one and never replaces the lower.
            if v > best_v || (v == best_v && d < best_d) {
                best = a;
                best_v = v;
                best_d = d;
            }
        }
        best
    }

    /// Epsilon-greedy action: one uniform draw u in [0, 1); if u < epsilon, a uniformly random action (any of the
    /// n actions, the greedy one included, one more draw); else the greedy action. No draw at all when
    /// epsilon <= 0, so a greedy run consumes no random numbers.
    #[inline]
    pub fn epsilon_greedy(
        &self,
        s: usize,
        default_action: usize,
        epsilon: f64,
        rng: &mut SplitMix64,
    ) -> usize {
        self.explore(epsilon, rng)
            .unwrap_or_else(|| self.greedy(s, default_action))
    }

    /// The random half of [`Self::epsilon_greedy`], with the same draws: `Some(action)` when this step explores,
    /// `None` when it takes the greedy action.
    #[inline]
    pub fn explore(&self, epsilon: f64, rng: &mut SplitMix64) -> Option<usize> {
        (epsilon > 0.0 && rng.next_f64() < epsilon)
            .then(|| rng.below(self.n_actions as u64) as usize)
    }

    /// Q update over an episode's transitions in order j = 1..M (Table 2 lines 19-21):
    /// `Q(s_j,a_j) += alpha [R_j + gamma max_a Q(s_{j+1},a) - Q(s_j,a_j)]`. Each update sees the values left by the
    /// previous ones. The last transition's next state is the final observation's state; it is not treated as
    /// terminal (Table 2 has no terminal case).
    pub fn update(&mut self, transitions: &[Transition], alpha: f64, gamma: f64) {
        let n = self.n_actions;
        for t in transitions {
            let (s, a, s1) = (t.s as usize, t.a as usize, t.s_next as usize);
            let max_next = row_max(&self.values[s1 * n..(s1 + 1) * n]);
            let q = &mut self.values[s * n + a];
            *q += alpha * (t.r + gamma * max_next - *q);
        }
    }

    /// The same update counting visits: for each transition in order, `n(s_j,a_j) += 1`, then the update of
    /// [`QTable::update`] with alpha = `alpha` ([`AlphaSchedule::Constant`]) or max(1 / n(s_j,a_j), min)
    /// ([`AlphaSchedule::VisitCount`]).
    pub fn update_counted(
        &mut self,
        transitions: &[Transition],
        schedule: AlphaSchedule,
        alpha: f64,
        gamma: f64,
    ) {
        let n = self.n_actions;
        for t in transitions {
            let (s, a, s1) = (t.s as usize, t.a as usize, t.s_next as usize);
            let max_next = row_max(&self.values[s1 * n..(s1 + 1) * n]);
            let visits = &mut self.visits[s * n + a];
            *visits = visits.saturating_add(1);
            let rate = match schedule {
                AlphaSchedule::Constant => alpha,
                AlphaSchedule::VisitCount { min } => (1.0 / *visits as f64).max(min),
            };
            let q = &mut self.values[s * n + a];
            *q += rate * (t.r + gamma * max_next - *q);
        }
    }

    /// Merge `k` samples of sum `sum` into the running mean of cell (s, a) over its visit count n:
    /// `Q = (n Q + sum) / (n + k)`, `n += k` (nothing when k = 0). With n = 0 the cell becomes the samples' mean.
    pub fn merge_mean(&mut self, s: usize, a: usize, sum: f64, k: u64) {
        if k == 0 {
            return;
        }
        let i = s * self.n_actions + a;
        let n = self.visits[i];
        self.values[i] = (n as f64 * self.values[i] + sum) / (n + k) as f64;
        self.visits[i] = n + k;
    }
}

/// The largest value of a row (`-inf` if empty), as `fold(-inf, f64::max)` gives it for values that are not NaN
/// (Q values are finite: files with others are refused, and updates of finite values stay finite). Four running
/// maxima, so that the comparisons of a row overlap; the maximum does not depend on the order.
#[inline]
fn row_max(row: &[f64]) -> f64 {
    let mut m = [f64::NEG_INFINITY; 4];
    let mut chunks = row.chunks_exact(4);
    for c in &mut chunks {
        for (m, &v) in m.iter_mut().zip(c) {
            *m = float::max(*m, v);
        }
    }
    for &v in chunks.remainder() {
        m[0] = float::max(m[0], v);
    }
    float::max(float::max(m[0], m[1]), float::max(m[2], m[3]))
}

/// Greedy actions of one table, each computed when its state is first visited. Q is updated only at the end of a
/// run, so during a run a state's greedy action does not change; a run makes a thousand steps in a few states.
#[derive(Clone, Debug, Default)]
pub struct GreedyCache {
    actions: Vec<u32>,
}

impl GreedyCache {
    const UNSET: u32 = u32::MAX;

    /// Forget every entry (the table changed) and size the cache for `n_states`.
    pub fn clear(&mut self, n_states: usize) {
        self.actions.clear();
        self.actions.resize(n_states, Self::UNSET);
    }

    /// [`QTable::greedy`] of `q`, which must be the table this cache was cleared for and unchanged since.
    #[inline]
    pub fn greedy(&mut self, q: &QTable, s: usize, default_action: usize) -> usize {
        let a = &mut self.actions[s];
        if *a == Self::UNSET {
            *a = q.greedy(s, default_action) as u32;
        }
        *a as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_max_equals_the_sequential_maximum() {
        let mut rng = SplitMix64::new(7);
        for len in 0..41 {
            for _ in 0..50 {
                // Few distinct values, so that ties are common; infinities included.
                let row: Vec<f64> = (0..len)
                    .map(|_| match rng.below(8) {
                        0 => f64::NEG_INFINITY,
                        1 => f64::INFINITY,
                        k => k as f64 * 0.25 - 1.0,
                    })
                    .collect();
                let expected = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(row_max(&row).to_bits(), expected.to_bits(), "{row:?}");
            }
        }
    }

    #[test]
    fn greedy_cache_gives_the_greedy_action_of_every_state() {
        let mut rng = SplitMix64::new(3);
        let mut q = QTable::new(6, 5, 0.0);
        for s in 0..6 {
            for a in 0..5 {
                q.set(s, a, rng.below(3) as f64);
            }
        }
        let mut cache = GreedyCache::default();
        cache.clear(6);
        for _ in 0..2 {
            for s in (0..6).rev() {
                assert_eq!(cache.greedy(&q, s, 2), q.greedy(s, 2));
            }
        }
        q.set(0, 4, 10.0);
        cache.clear(6);
        assert_eq!(cache.greedy(&q, 0, 2), 4);
    }

    #[test]
    fn update_over_three_transitions_by_hand() {
        // 2 states x 2 actions, alpha 0.5, gamma 0.9, Q = 0.
        let mut q = QTable::new(2, 2, 0.0);
        let ep = [
            Transition {
                s: 0,
                a: 1,
                r: 1.0,
                s_next: 1,
            },
            Transition {
                s: 1,
                a: 0,
                r: 2.0,
                s_next: 0,
            },
            Transition {
                s: 0,
                a: 1,
                r: 1.0,
                s_next: 1,
            },
        ];
        q.update(&ep, 0.5, 0.9);
        // j=1: Q(0,1) = 0 + 0.5 (1 + 0.9 * max(Q(1,.)) = 0 - 0) = 0.5
        // j=2: Q(1,0) = 0 + 0.5 (2 + 0.9 * max(Q(0,.)) = 0.5 -> 2.45 - 0) = 1.225
        // j=3: Q(0,1) = 0.5 + 0.5 (1 + 0.9 * 1.225 - 0.5) = 0.5 + 0.5 * 1.6025 = 1.30125
        assert_eq!(q.get(0, 0), 0.0);
        assert!((q.get(0, 1) - 1.30125).abs() < 1e-15);
        assert!((q.get(1, 0) - 1.225).abs() < 1e-15);
        assert_eq!(q.get(1, 1), 0.0);
    }

    #[test]
    fn visit_count_alpha_over_three_transitions_by_hand() {
        // 2 states x 2 actions, alpha = max(1/n, 0.02), gamma 0.9, Q = 0, n = 0.
        let mut q = QTable::new(2, 2, 0.0);
        let tr = |s, a, r, s_next| Transition { s, a, r, s_next };
        let ep = [tr(0, 1, 1.0, 1), tr(1, 0, 2.0, 0), tr(0, 1, 1.0, 1)];
        q.update_counted(&ep, AlphaSchedule::VisitCount { min: 0.02 }, 0.5, 0.9);
        // j=1: n(0,1) = 1, alpha 1: Q(0,1) = 1 + 0.9 * 0 = 1
        // j=2: n(1,0) = 1, alpha 1: Q(1,0) = 2 + 0.9 * max Q(0,.) = 2 + 0.9 = 2.9
        // j=3: n(0,1) = 2, alpha 1/2: Q(0,1) = 1 + 0.5 (1 + 0.9 * 2.9 - 1) = 1 + 0.5 * 2.61 = 2.305
        assert!((q.get(0, 1) - 2.305).abs() < 1e-15, "{}", q.get(0, 1));
        assert!((q.get(1, 0) - 2.9).abs() < 1e-15);
        assert_eq!((q.get(0, 0), q.get(1, 1)), (0.0, 0.0));
        assert_eq!(q.visits(), &[0, 2, 1, 0]);
        // the floor: a cell visited 99 times gets alpha max(1/100, 0.02) = 0.02 at its 100th update
        let mut q = QTable::new(1, 1, 10.0);
        q.set_visit_count(0, 0, 99);
        q.update_counted(
            &[tr(0, 0, 0.0, 0)],
            AlphaSchedule::VisitCount { min: 0.02 },
            0.5,
            0.5,
        );
        // 10 + 0.02 (0 + 0.5 * 10 - 10) = 10 - 0.1 = 9.9
        assert!((q.get(0, 0) - 9.9).abs() < 1e-14);
        assert_eq!(q.visit_count(0, 0), 100);
        // constant schedule: same values as `update`, visits counted
        let mut a = QTable::new(2, 2, 0.0);
        let mut b = QTable::new(2, 2, 0.0);
        a.update(&ep, 0.5, 0.9);
        b.update_counted(&ep, AlphaSchedule::Constant, 0.5, 0.9);
        assert_eq!(a.values(), b.values());
        assert_eq!(b.visits(), &[0, 2, 1, 0]);
        assert!(
            a.visits().iter().all(|&n| n == 0),
            "`update` counts nothing"
        );
    }

    #[test]
    fn running_mean_merge() {
        let mut q = QTable::new(1, 2, 0.0);
        q.merge_mean(0, 0, 3.0, 2); // mean of 1 and 2 from n = 0
        assert_eq!((q.get(0, 0), q.visit_count(0, 0)), (1.5, 2));
        q.merge_mean(0, 0, 6.0, 1); // (2 * 1.5 + 6) / 3 = 3
        assert_eq!((q.get(0, 0), q.visit_count(0, 0)), (3.0, 3));
        q.merge_mean(0, 1, 9.0, 0);
        assert_eq!((q.get(0, 1), q.visit_count(0, 1)), (0.0, 0));
    }

    #[test]
    fn update_with_paper_rates_gamma_one() {
        // alpha 0.1, gamma 1: self-transition twice with R = 1: 0.1, then 0.1 + 0.1 (1 + 0.1 - 0.1) = 0.2
        let mut q = QTable::new(1, 3, 0.0);
        let t = Transition {
            s: 0,
            a: 2,
            r: 1.0,
            s_next: 0,
        };
        q.update(&[t, t], 0.1, 1.0);
        assert!((q.get(0, 2) - 0.2).abs() < 1e-15);
    }

    #[test]
    fn tie_break_nearest_default_then_lower() {
        let mut q = QTable::new(1, 20, 0.0);
        assert_eq!(q.greedy(0, 9), 9, "all equal: the default action");
        q.set(0, 3, 1.0);
        q.set(0, 17, 1.0);
        // 3 is 6 away from 9, 17 is 8 away
        assert_eq!(q.greedy(0, 9), 3);
        q.set(0, 15, 1.0);
        // 15 is 6 away too: equally near, the lower index (3) wins
        assert_eq!(q.greedy(0, 9), 3);
        q.set(0, 10, 1.0);
        assert_eq!(q.greedy(0, 9), 10);
        q.set(0, 8, 1.0);
        assert_eq!(q.greedy(0, 9), 8, "8 and 10 both 1 away: lower wins");
        q.set(0, 19, 2.0);
        assert_eq!(q.greedy(0, 9), 19, "a strictly larger value always wins");
        let mut neg = QTable::new(1, 4, -5.0);
        neg.set(0, 0, -1.0);
        assert_eq!(neg.greedy(0, 2), 0, "negative values");
    }

    #[test]
    fn epsilon_zero_is_greedy_and_draws_nothing() {
        let mut q = QTable::new(1, 20, 0.0);
        q.set(0, 4, 1.0);
        let mut rng = SplitMix64::new(5);
        for _ in 0..100 {
            assert_eq!(q.epsilon_greedy(0, 9, 0.0, &mut rng), 4);
        }
        assert_eq!(rng, SplitMix64::new(5));
        // epsilon 1: always random, every action reachable
        let mut seen = [false; 20];
        for _ in 0..2000 {
            seen[q.epsilon_greedy(0, 9, 1.0, &mut rng)] = true;
        }
        assert!(seen.iter().all(|&x| x));
    }

    #[test]
    fn epsilon_greedy_explores_about_epsilon() {
        let q = QTable::new(1, 20, 0.0);
        let mut rng = SplitMix64::new(11);
        let n = 100_000;
        let off = (0..n)
            .filter(|_| q.epsilon_greedy(0, 9, 0.1, &mut rng) != 9)
            .count();
        // P(not default) = 0.1 * 19/20 = 0.095; sd about 0.00093 * n
        assert!((off as f64 / n as f64 - 0.095).abs() < 0.005, "{off}");
    }

    #[test]
    fn heuristic_cells() {
        let c = QConfig::paper();
        let q = QTable::heuristic(&c);
        let mut ones = Vec::new();
        for s in 0..25 {
            for a in 0..20 {
                let v = q.get(s, a);
                if v != 0.0 {
                    assert_eq!(v, 1.0);
                    ones.push((s, a));
                }
            }
        }
        // speed bins 0 (0 mph) and 1 (16 mph); torque bins 1..=4 (100..400 N.m); actions 17, 18, 19
        // (213.16, 231.58, 250 N.m; action 16 = 194.74 N.m < 200).
        let mut expected = Vec::new();
        for sb in 0..2 {
            for tb in 1..5 {
                for a in 17..20 {
                    expected.push((sb * 5 + tb, a));
                }
            }
        }
        assert_eq!(ones, expected);
        assert_eq!(ones.len(), 24);
        // greedy from the heuristic: action 17 (nearest 9 among the maximal) where the rule applies, else 9
        assert_eq!(q.greedy(6, 9), 17);
        assert_eq!(q.greedy(5, 9), 9);
        assert_eq!(q.greedy(11, 9), 9);
    }

    #[test]
    fn heuristic_cells_of_the_learning_preset() {
        let c = QConfig::learning();
        let q = QTable::heuristic(&c);
        // speed bins 0, 16 mph; torque bins 100..400 N.m; actions 30..35 (200, 210, ..., 250 N.m): 48 cells at
        // offset / (1 - gamma) = 0.02 / 0.1 = 0.2, every visit count 0
        let mut set = Vec::new();
        for s in 0..25 {
            for a in 0..36 {
                if q.get(s, a) != 0.0 {
                    assert_eq!(q.get(s, a), 0.2);
                    set.push((s, a));
                }
            }
        }
        let mut expected = Vec::new();
        for sb in 0..2 {
            for tb in 1..5 {
                for a in 30..36 {
                    expected.push((sb * 5 + tb, a));
                }
            }
        }
        assert_eq!(set, expected);
        assert!((c.heuristic.value - c.reward.offset / (1.0 - c.gamma)).abs() < 1e-15);
        assert!(q.visits().iter().all(|&n| n == 0));
        assert_eq!(c.actions_nm[30], 200.0);
        // greedy: 200 N.m (index 30, the maximal one nearest the default 10) where the rule applies, else 0 N.m
        assert_eq!(q.greedy(6, 10), 30);
        assert_eq!(q.greedy(5, 10), 10);
        assert_eq!(c.actions_nm[10], 0.0);
    }

    #[test]
    fn heuristic_applies_in_every_soc_bin() {
        let mut c = QConfig::paper();
        c.soc_bins = vec![0.4, 0.6];
        let q = QTable::heuristic(&c);
        assert_eq!(q.n_states(), 50);
        // paper state 6 (16 mph, 100 N.m) is states 12 (SOC 0.4) and 13 (SOC 0.6)
        for s in [12, 13] {
            assert_eq!(q.row(s)[17..], [1.0, 1.0, 1.0]);
        }
        assert!(q.row(10).iter().all(|&v| v == 0.0), "16 mph, 0 N.m");
        assert_eq!(q.values().iter().filter(|&&v| v == 1.0).count(), 48);
    }
}

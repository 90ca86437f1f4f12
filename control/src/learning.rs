//! The paper's Table 2 learning protocol as a state machine over simulation runs (one run = one episode = one drive
//! cycle), so that an FMU can drive it with no master logic: each run starts from a [`LearningState`] (read from the
//! Q-table file), [`LearningState::plan`] says what kind of run it is, and [`LearningState::finish_run`] applies the
//! experience evaluation at the end.
//!
//! One iteration i of Table 2 is one or two runs:
//!
//! 1. an **exploration** run: epsilon-greedy on Q (lines 10-14). In iteration 1 of a warm start the warm-start
//!    supervisory control drives instead (lines 4-8): ECMS on the action set for `ecms`; for `heuristic` the
//!    heuristic Q table with epsilon = 0 (the paper: "the modified Q values are used in supervisory control using
//!    epsilon-greedy method with epsilon = 0").
//! 2. experience evaluation (line 17): if the run's sum of rewards is **strictly** greater than R_tot, Q is updated
//!    over its transitions in order (lines 18-21), `updates` is incremented and the next run is a **greedy** run;
//!    otherwise iteration i is complete and the next run is the exploration of i + 1.
//! 3. a **greedy** run (epsilon = 0, lines 23-27) sets R_tot to its sum of rewards (line 28), whether higher or lower
//!    than before, and completes iteration i.
//!
//! Each exploration run draws from its own generator, seeded from (seed, i) only, so a training interrupted after
//! any run and resumed from its file reproduces an uninterrupted one bit for bit.
//!
//! # Options of other configurations (see [`crate::config`], "Learning configurations")
//!
//! - [`ExperienceFilter::None`]: step 2 accepts every exploration run: Q is updated over its transitions in order,
//!   `updates` += 1, the iteration is complete (`iteration` += 1) and the next run is again an exploration; there
//!   are no greedy runs; R_tot is set to the run's return (for information only).
//! - [`AlphaSchedule::VisitCount`](crate::config::AlphaSchedule): the update counts visits per cell and uses
//!   alpha = max(1/n, min) ([`QTable::update_counted`]).
//! - A decaying epsilon ([`QConfig::epsilon_at`]) for the exploration runs of iteration i.
//! - [`EcmsWarm::ModelAllActions`]: the ECMS-driven run of iteration 1 records, at each step, the model's target
//!   `r_model / (1 - gamma)` of every considered action ([`Episode::add_model_target`]); at the end of the run,
//!   instead of the TD update, those targets are merged into Q as running means over the visit counts
//!   ([`QTable::merge_mean`]). The run is otherwise evaluated like any exploration run.

use std::fmt;
use std::str::FromStr;

use crate::config::{EcmsWarm, ExperienceFilter, QConfig};
use crate::error::ControlError;
use crate::plant_record::PlantRecord;
use crate::qtable::{QTable, Transition};
use crate::rng::SplitMix64;

/// How Q is initialised and what drives iteration 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WarmStart {
    /// Q = 0; iteration 1 is an ordinary epsilon-greedy exploration (on all-equal values: the default action,
    /// 10 % random).
    Cold,
    /// Q = 0; iteration 1 is driven by ECMS on the action set and its experience updates Q from zeros (R_tot = 0, so
    /// it is accepted whenever its return is > 0).
    Ecms,
    /// Q = the heuristic table ([`QTable::heuristic`]); iteration 1 is greedy on it.
    Heuristic,
}

impl WarmStart {
    pub fn as_str(self) -> &'static str {
        match self {
            WarmStart::Cold => "cold",
            WarmStart::Ecms => "ecms",
            WarmStart::Heuristic => "heuristic",
        }
    }
}

impl fmt::Display for WarmStart {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for WarmStart {
    type Err = ControlError;
    fn from_str(s: &str) -> Result<Self, ControlError> {
        match s {
            "cold" => Ok(WarmStart::Cold),
            "ecms" => Ok(WarmStart::Ecms),
            "heuristic" => Ok(WarmStart::Heuristic),
            _ => Err(ControlError::setting(
                "warm_start",
                s,
                "expected \"cold\", \"ecms\" or \"heuristic\"",
            )),
        }
    }
}

/// Which kind of run the protocol expects next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NextRun {
    /// Experience exploration (Table 2 lines 3-15).
    Exploration,
    /// Experience-evaluation criteria update: a greedy run that sets R_tot (lines 22-28).
    Greedy,
}

impl NextRun {
    pub fn as_str(self) -> &'static str {
        match self {
            NextRun::Exploration => "exploration",
            NextRun::Greedy => "greedy",
        }
    }
}

impl fmt::Display for NextRun {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for NextRun {
    type Err = ControlError;
    fn from_str(s: &str) -> Result<Self, ControlError> {
        match s {
            "exploration" => Ok(NextRun::Exploration),
            "greedy" => Ok(NextRun::Greedy),
            _ => Err(ControlError::setting(
                "next_run",
                s,
                "expected \"exploration\" or \"greedy\"",
            )),
        }
    }
}

/// What chooses the actions of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Policy {
    /// Epsilon-greedy on Q; epsilon = 0 is greedy and draws no random numbers.
    EpsilonGreedy { epsilon: f64 },
    /// ECMS restricted to the action set (the ECMS warm start).
    Ecms,
}

/// What a run is: its protocol role, the iteration it belongs to (1-based) and its policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunPlan {
    pub kind: NextRun,
    pub iteration: u64,
    pub policy: Policy,
}

impl RunPlan {
    /// The random generator of this run ([`SplitMix64::for_run`] of (seed, iteration)).
    pub fn rng(&self, seed: u64) -> SplitMix64 {
        SplitMix64::for_run(seed, self.iteration)
    }
}

/// The experience of one run: its transitions in order and their sum of rewards (summed in order j = 1..M), and
/// (ECMS model warm start only) per-cell sums and counts of model targets. Preallocated once; `clear` keeps the
/// capacity so that recording never allocates below it.
#[derive(Debug, Clone, Default)]
pub struct Episode {
    transitions: Vec<Transition>,
    episode_return: f64,
    n_actions: usize,
    target_sum: Vec<f64>,
    target_n: Vec<u64>,
}

impl Episode {
    /// Capacity reserved by the controller: a UDDS cycle is 1370 steps, WLTP 1800.
    pub const DEFAULT_CAPACITY: usize = 4096;

    pub fn with_capacity(n: usize) -> Self {
        Episode {
            transitions: Vec::with_capacity(n),
            episode_return: 0.0,
            n_actions: 0,
            target_sum: Vec::new(),
            target_n: Vec::new(),
        }
    }

    /// Allocate the model-target accumulators for a table of `n_states x n_actions` (see
    /// [`Episode::add_model_target`]); they start at zero.
    pub fn reserve_model_targets(&mut self, n_states: usize, n_actions: usize) {
        self.n_actions = n_actions;
        self.target_sum = vec![0.0; n_states * n_actions];
        self.target_n = vec![0; n_states * n_actions];
    }

    /// Add one model target of cell (s, a). Ignored unless [`Episode::reserve_model_targets`] sized the
    /// accumulators. Never allocates.
    #[inline]
    pub fn add_model_target(&mut self, s: usize, a: usize, target: f64) {
        let i = s * self.n_actions + a;
        if let (Some(sum), Some(n)) = (self.target_sum.get_mut(i), self.target_n.get_mut(i)) {
            *sum += target;
            *n += 1;
        }
    }

    /// (sum, count) of the model targets of cell (s, a) recorded so far.
    pub fn model_target(&self, s: usize, a: usize) -> (f64, u64) {
        let i = s * self.n_actions + a;
        (
            self.target_sum.get(i).copied().unwrap_or(0.0),
            self.target_n.get(i).copied().unwrap_or(0),
        )
    }

    pub fn clear(&mut self) {
        self.transitions.clear();
        self.episode_return = 0.0;
        self.target_sum.iter_mut().for_each(|x| *x = 0.0);
        self.target_n.iter_mut().for_each(|x| *x = 0);
    }

    /// Record a transition and add its reward to the return.
    #[inline]
    pub fn push(&mut self, t: Transition) {
        self.episode_return += t.r;
        self.transitions.push(t);
    }

    pub fn transitions(&self) -> &[Transition] {
        &self.transitions
    }

    /// Sum of rewards so far.
    pub fn episode_return(&self) -> f64 {
        self.episode_return
    }

    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.transitions.is_empty()
    }
}

/// Result of the experience evaluation at the end of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evaluation {
    /// The run that ended.
    pub kind: NextRun,
    /// The iteration it belonged to.
    pub iteration: u64,
    pub episode_return: f64,
    /// An exploration run whose return beat R_tot (every exploration run with [`ExperienceFilter::None`]): Q was
    /// updated with it.
    pub accepted: bool,
    /// The iteration is complete (rejected exploration, or greedy run).
    pub iteration_completed: bool,
}

/// Everything that persists between runs (and is stored in the Q-table file).
#[derive(Debug, Clone, PartialEq)]
pub struct LearningState {
    pub config: QConfig,
    pub warm_start: WarmStart,
    pub seed: u64,
    pub q: QTable,
    /// Experience-evaluation criterion: the return of the last greedy run (0 before the first); with
    /// [`ExperienceFilter::None`], the return of the last run (informational).
    pub r_tot: f64,
    /// Completed iterations.
    pub iteration: u64,
    pub next_run: NextRun,
    /// Accepted experiences (Q updates applied).
    pub updates: u64,
    /// The plant the table was learned on (`None`: unknown; the file's `plant` field, [`crate::plant_record`]).
    pub plant: Option<PlantRecord>,
}

impl LearningState {
    /// The state before iteration 1: the warm start's initial table, R_tot = 0, nothing completed.
    pub fn new(config: QConfig, warm_start: WarmStart, seed: u64) -> Self {
        let q = Self::initial_table(&config, warm_start);
        LearningState {
            config,
            warm_start,
            seed,
            q,
            r_tot: 0.0,
            iteration: 0,
            next_run: NextRun::Exploration,
            updates: 0,
            plant: None,
        }
    }

    /// Q before iteration 1: zeros (cold, ecms) or the heuristic table; visit counts 0.
    pub fn initial_table(config: &QConfig, warm_start: WarmStart) -> QTable {
        match warm_start {
            WarmStart::Heuristic => QTable::heuristic(config),
            WarmStart::Cold | WarmStart::Ecms => {
                QTable::new(config.n_states(), config.n_actions(), 0.0)
            }
        }
    }

    /// The next run of the protocol.
    pub fn plan(&self) -> RunPlan {
        let iteration = self.iteration + 1;
        let policy = match self.next_run {
            NextRun::Greedy => Policy::EpsilonGreedy { epsilon: 0.0 },
            NextRun::Exploration => match (self.warm_start, iteration) {
                (WarmStart::Ecms, 1) => Policy::Ecms,
                (WarmStart::Heuristic, 1) => Policy::EpsilonGreedy { epsilon: 0.0 },
                _ => Policy::EpsilonGreedy {
                    epsilon: self.config.epsilon_at(iteration),
                },
            },
        };
        RunPlan {
            kind: self.next_run,
            iteration,
            policy,
        }
    }

    /// Experience evaluation at the end of the run `plan` (which must be `self.plan()`), with its experience.
    pub fn finish_run(
        &mut self,
        plan: &RunPlan,
        episode: &Episode,
    ) -> Result<Evaluation, ControlError> {
        if plan.kind != self.next_run || plan.iteration != self.iteration + 1 {
            return Err(ControlError::Usage(format!(
                "finish_run: the run ({} of iteration {}) is not the one the learning state expects ({} of iteration {})",
                plan.kind,
                plan.iteration,
                self.next_run,
                self.iteration + 1
            )));
        }
        let ret = episode.episode_return();
        let (accepted, completed) = match plan.kind {
            NextRun::Exploration => match self.config.experience_filter {
                ExperienceFilter::PaperGreedy => {
                    if ret > self.r_tot {
                        self.learn(plan, episode);
                        self.updates += 1;
                        self.next_run = NextRun::Greedy;
                        (true, false)
                    } else {
                        self.iteration += 1;
                        (false, true)
                    }
                }
                ExperienceFilter::None => {
                    self.learn(plan, episode);
                    self.updates += 1;
                    self.iteration += 1;
                    self.r_tot = ret;
                    (true, true)
                }
            },
            NextRun::Greedy => {
                self.r_tot = ret;
                self.iteration += 1;
                self.next_run = NextRun::Exploration;
                (false, true)
            }
        };
        Ok(Evaluation {
            kind: plan.kind,
            iteration: plan.iteration,
            episode_return: ret,
            accepted,
            iteration_completed: completed,
        })
    }

    /// Apply an accepted run: the model targets of an ECMS model warm start, else the TD update over the
    /// transitions in order (counting visits when the configuration keeps them).
    fn learn(&mut self, plan: &RunPlan, episode: &Episode) {
        let c = &self.config;
        if plan.policy == Policy::Ecms && c.ecms_warm == EcmsWarm::ModelAllActions {
            for s in 0..self.q.n_states() {
                for a in 0..self.q.n_actions() {
                    let (sum, k) = episode.model_target(s, a);
                    self.q.merge_mean(s, a, sum, k);
                }
            }
        } else if c.tracks_visits() {
            self.q
                .update_counted(episode.transitions(), c.alpha_schedule, c.alpha, c.gamma);
        } else {
            self.q.update(episode.transitions(), c.alpha, c.gamma);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(rewards: &[f64]) -> Episode {
        let mut e = Episode::with_capacity(8);
        for &r in rewards {
            e.push(Transition {
                s: 0,
                a: 9,
                r,
                s_next: 0,
            });
        }
        e
    }

    #[test]
    fn experience_evaluation_rule() {
        let mut st = LearningState::new(QConfig::paper(), WarmStart::Cold, 1);
        assert_eq!(st.r_tot, 0.0);
        let p = st.plan();
        assert_eq!(p.kind, NextRun::Exploration);
        assert_eq!(p.iteration, 1);
        assert_eq!(p.policy, Policy::EpsilonGreedy { epsilon: 0.1 });

        // Exploration with return 0 is not > R_tot = 0: rejected, iteration 1 complete, Q untouched.
        let ev = st.finish_run(&p, &episode(&[0.5, -0.5])).unwrap();
        assert!(!ev.accepted && ev.iteration_completed);
        assert_eq!(
            (st.iteration, st.updates, st.next_run),
            (1, 0, NextRun::Exploration)
        );
        assert!(st.q.values().iter().all(|&v| v == 0.0));

        // Exploration with return 3 > 0: accepted, Q updated, greedy next, iteration not complete.
        let p = st.plan();
        assert_eq!(p.iteration, 2);
        let ev = st.finish_run(&p, &episode(&[1.0, 2.0])).unwrap();
        assert!(ev.accepted && !ev.iteration_completed);
        assert_eq!(
            (st.iteration, st.updates, st.next_run),
            (1, 1, NextRun::Greedy)
        );
        // Q(0,9): 0 + 0.1 (1 + 0 - 0) = 0.1; then 0.1 + 0.1 (2 + 0.1 - 0.1) = 0.3
        assert!((st.q.get(0, 9) - 0.3).abs() < 1e-15);

        // Greedy run: epsilon 0, sets R_tot = 2.5 and completes iteration 2.
        let p = st.plan();
        assert_eq!(
            (p.kind, p.iteration, p.policy),
            (NextRun::Greedy, 2, Policy::EpsilonGreedy { epsilon: 0.0 })
        );
        let ev = st.finish_run(&p, &episode(&[2.5])).unwrap();
        assert!(!ev.accepted && ev.iteration_completed);
        assert_eq!(
            (st.iteration, st.r_tot, st.next_run),
            (2, 2.5, NextRun::Exploration)
        );

        // Equal to R_tot is not enough.
        let p = st.plan();
        assert!(!st.finish_run(&p, &episode(&[2.5])).unwrap().accepted);
        assert_eq!(st.iteration, 3);
        // Strictly greater is.
        let p = st.plan();
        assert!(st.finish_run(&p, &episode(&[2.5000001])).unwrap().accepted);
        // The greedy run sets R_tot even when lower than before.
        let p = st.plan();
        st.finish_run(&p, &episode(&[1.0])).unwrap();
        assert_eq!((st.r_tot, st.iteration, st.updates), (1.0, 4, 2));

        // A stale plan is refused.
        let stale = RunPlan {
            kind: NextRun::Greedy,
            iteration: 4,
            policy: Policy::EpsilonGreedy { epsilon: 0.0 },
        };
        assert!(st.finish_run(&stale, &episode(&[1.0])).is_err());
    }

    #[test]
    fn epsilon_schedule_of_the_learning_preset() {
        let c = QConfig::learning();
        // max(0.02, 0.2 * 0.5^((i-1)/100)): i = 1: 0.2; i = 101: 0.1; i = 1000: 0.2 * 0.5^9.99 = 1.96e-4 -> 0.02
        assert_eq!(c.epsilon_at(1), 0.2);
        assert!((c.epsilon_at(101) - 0.1).abs() < 1e-15);
        assert!((c.epsilon_at(201) - 0.05).abs() < 1e-15);
        assert_eq!(c.epsilon_at(1000), 0.02);
        // 0.2 * 0.5^((i-1)/100) = 0.02 at i - 1 = 100 log2(10) = 332.2: still above the floor at 333
        assert!(c.epsilon_at(333) > 0.02 && c.epsilon_at(334) == 0.02);
        let mut st = LearningState::new(c, WarmStart::Cold, 3);
        assert_eq!(st.plan().policy, Policy::EpsilonGreedy { epsilon: 0.2 });
        st.iteration = 100;
        assert_eq!(st.plan().iteration, 101);
        assert_eq!(
            st.plan().policy,
            Policy::EpsilonGreedy {
                epsilon: st.config.epsilon_at(101)
            }
        );
        // the paper: constant
        let p = QConfig::paper();
        assert_eq!((p.epsilon_at(1), p.epsilon_at(1000)), (0.1, 0.1));
    }

    #[test]
    fn filter_none_updates_every_run_and_has_no_greedy_runs() {
        let mut c = QConfig::learning();
        c.epsilon_half_life = None; // constant 0.2, to read the plans easily
        let mut st = LearningState::new(c, WarmStart::Cold, 1);
        let ep = |rs: &[f64]| {
            let mut e = Episode::with_capacity(4);
            for (j, &r) in rs.iter().enumerate() {
                e.push(Transition {
                    s: 0,
                    a: 10,
                    r,
                    s_next: if j + 1 < rs.len() { 0 } else { 1 },
                });
            }
            e
        };
        // iteration 1: return -1 (below R_tot = 0): still accepted. Q(0,10): n 1, alpha 1: -0.5 + 0.9 * 0 = -0.5;
        // n 2, alpha 1/2: -0.5 + 0.5 (-0.5 + 0.9 * max Q(1,.) = 0 - -0.5) = -0.5
        let p = st.plan();
        assert_eq!((p.kind, p.iteration), (NextRun::Exploration, 1));
        let ev = st.finish_run(&p, &ep(&[-0.5, -0.5])).unwrap();
        assert!(ev.accepted && ev.iteration_completed);
        assert_eq!(
            (st.iteration, st.updates, st.next_run, st.r_tot),
            (1, 1, NextRun::Exploration, -1.0)
        );
        assert_eq!(st.q.get(0, 10), -0.5);
        assert_eq!(st.q.visit_count(0, 10), 2);
        // iteration 2: a lower return again: accepted, exploration again, R_tot = that return
        let p = st.plan();
        assert_eq!((p.kind, p.iteration), (NextRun::Exploration, 2));
        assert_eq!(p.policy, Policy::EpsilonGreedy { epsilon: 0.2 });
        let ev = st.finish_run(&p, &ep(&[-2.0])).unwrap();
        assert!(ev.accepted && ev.iteration_completed);
        // n 3, alpha 1/3: -0.5 + (-2 + 0 + 0.5) / 3 = -1
        assert!((st.q.get(0, 10) + 1.0).abs() < 1e-15);
        assert_eq!(
            (st.iteration, st.updates, st.next_run, st.r_tot),
            (2, 2, NextRun::Exploration, -2.0)
        );
        for i in 3..=10 {
            let p = st.plan();
            assert_eq!((p.kind, p.iteration), (NextRun::Exploration, i));
            st.finish_run(&p, &ep(&[1.0])).unwrap();
        }
        assert_eq!((st.iteration, st.updates), (10, 10));
    }

    #[test]
    fn warm_start_first_runs() {
        let ecms = LearningState::new(QConfig::paper(), WarmStart::Ecms, 0);
        assert_eq!(ecms.plan().policy, Policy::Ecms);
        assert!(ecms.q.values().iter().all(|&v| v == 0.0));
        let heur = LearningState::new(QConfig::paper(), WarmStart::Heuristic, 0);
        assert_eq!(heur.plan().policy, Policy::EpsilonGreedy { epsilon: 0.0 });
        assert_eq!(heur.q, QTable::heuristic(&QConfig::paper()));
        // From iteration 2 on, every warm start explores with epsilon.
        let mut st = ecms.clone();
        let p = st.plan();
        st.finish_run(&p, &episode(&[-1.0])).unwrap();
        assert_eq!(st.plan().policy, Policy::EpsilonGreedy { epsilon: 0.1 });
    }
}

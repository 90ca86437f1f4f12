//! Learning on a problem whose optimum is known: a three-state Markov decision process driven through the
//! controller's run protocol (`begin_episode`, `step` with observations, `finish_episode`), the code the controller
//! FMU runs, with the learning configurations as they ship (`paper`, `learning`).
//!
//! Through the `Controller` rather than `LearningState` and `QTable` directly: the controller can be fed any problem
//! posed in its observations, and so the test covers what the FMU runs (state binning, the step semantics that
//! close a transition with the next observation, the ε schedule, the experience evaluation, the Q update).
//!
//! The controller sees a state only through its bins (vehicle speed × torque demand) and a reward only through the
//! fuel rate and battery power of the step that ended, so the problem is posed in those terms: three torque demands
//! at standstill are the states, the EM torque commands are the actions, and the environment answers each command
//! with the next state and a fuel rate. At standstill the `learning` reward's distance credit is zero, and the
//! battery power is zero, so the reward is `offset − fuel_rate · 1e-3 · dt`: the lower the fuel, the better.
//!
//! The problem (n actions, indices 0..n):
//! - in A, the action `n − 3` costs 6 g/s now and leads to C (stochastic variant: to C with probability 0.9, else to
//!   B); any other action a costs `3 + 0.1·|a − 2|` g/s and leads to B;
//! - in B, every action leads back to A at `5 + 0.1·|a − n/2|` g/s;
//! - in C, every action leads back to A at `0.5 + 0.1·|a − 5|` g/s.
//!
//! The optimal policy takes `n − 3` in A (6 g/s now, but C is cheap afterwards), `n/2` in B and 5 in C; a myopic
//! policy would take 2 in A. The test checks this optimum by value iteration on the expected rewards before it
//! asks the learner for it. The stochastic variant also adds a uniform ±0.4 g/s to every step's fuel rate.

use hevsim_control::{
    Controller, EpisodeSummary, Observation, QConfig, Settings, SplitMix64, StateSpace, WarmStart,
};

const STATES: usize = 3;
const A: usize = 0;
const B: usize = 1;
const C: usize = 2;
/// The torque demand that puts the controller in each state \[N.m\] (bins 0, 100, 200 at 0 mph).
const DEMAND_NM: [f64; STATES] = [0.0, 100.0, 200.0];
/// Steps per episode.
const STEPS: usize = 40;

struct Mdp {
    n_actions: usize,
    stochastic: bool,
}

impl Mdp {
    fn to_c(&self) -> usize {
        self.n_actions - 3
    }

    /// The designed optimum, action per state.
    fn optimum(&self) -> [usize; STATES] {
        [self.to_c(), self.n_actions / 2, 5]
    }

    /// The outcomes of action `a` in state `s`: (probability, mean fuel rate \[g/s\], next state).
    fn outcomes(&self, s: usize, a: usize) -> Vec<(f64, f64, usize)> {
        let [_, best_b, best_c] = self.optimum();
        // In A and B, any action other than the state's cheapest costs at least 1 g/s more; in C the actions differ
        // by 0.1 g/s per index, so that going to C pays whatever C does near the cold start's default action.
        let extra = |cheapest: usize| {
            if a == cheapest {
                0.0
            } else {
                1.0 + 0.1 * a.abs_diff(cheapest) as f64
            }
        };
        match s {
            A if a == self.to_c() => {
                if self.stochastic {
                    vec![(0.9, 7.0, C), (0.1, 7.0, B)]
                } else {
                    vec![(1.0, 7.0, C)]
                }
            }
            A => vec![(1.0, 4.0 + extra(2), B)],
            B => vec![(1.0, 6.0 + extra(best_b), A)],
            _ => vec![(1.0, 0.5 + 0.1 * a.abs_diff(best_c) as f64, A)],
        }
    }

    /// One step: (fuel rate over the step \[g/s\], next state).
    fn sample(&self, s: usize, a: usize, rng: &mut SplitMix64) -> (f64, usize) {
        let outcomes = self.outcomes(s, a);
        let u = rng.next_f64();
        let mut acc = 0.0;
        let mut pick = outcomes[outcomes.len() - 1];
        for o in &outcomes {
            acc += o.0;
            if u < acc {
                pick = *o;
                break;
            }
        }
        let noise = if self.stochastic {
            0.8 * (rng.next_f64() - 0.5)
        } else {
            0.0
        };
        (pick.1 + noise, pick.2)
    }

    fn obs(&self, s: usize, fuel_rate: f64) -> Observation {
        Observation {
            vehicle_speed: 0.0,
            torque_demand: DEMAND_NM[s],
            soc: 0.6,
            fuel_rate,
            battery_power: 0.0,
            gear: 0,
        }
    }

    /// The expected discounted return from A of always taking `policy` (policy evaluation, `gamma` < 1).
    fn value_of(&self, config: &QConfig, gamma: f64, policy: [usize; STATES]) -> f64 {
        let reward = |fuel: f64| config.reward.reward_at(fuel, 0.0, 0.0);
        let mut v = [0.0; STATES];
        for _ in 0..5000 {
            let mut next = [0.0; STATES];
            for (s, x) in next.iter_mut().enumerate() {
                *x = self
                    .outcomes(s, policy[s])
                    .iter()
                    .map(|&(p, f, n)| p * (reward(f) + gamma * v[n]))
                    .sum();
            }
            v = next;
        }
        v[A]
    }

    /// The optimal policy by value iteration on the expected rewards of `config` with discount `gamma` (< 1),
    /// ties to the lower action.
    fn value_iteration(&self, config: &QConfig, gamma: f64) -> [usize; STATES] {
        let reward = |fuel: f64| config.reward.reward_at(fuel, 0.0, 0.0);
        let q = |v: &[f64; STATES], s: usize, a: usize| {
            self.outcomes(s, a)
                .iter()
                .map(|&(p, f, n)| p * (reward(f) + gamma * v[n]))
                .sum::<f64>()
        };
        let mut v = [0.0; STATES];
        for _ in 0..5000 {
            let mut next = [0.0; STATES];
            for (s, x) in next.iter_mut().enumerate() {
                *x = (0..self.n_actions)
                    .map(|a| q(&v, s, a))
                    .fold(f64::NEG_INFINITY, f64::max);
            }
            v = next;
        }
        let mut policy = [0; STATES];
        for (s, p) in policy.iter_mut().enumerate() {
            let mut best = (f64::NEG_INFINITY, 0);
            for a in 0..self.n_actions {
                let x = q(&v, s, a);
                if x > best.0 + 1e-12 {
                    best = (x, a);
                }
            }
            *p = best.1;
        }
        policy
    }
}

struct Run {
    ctrl: Controller,
    mdp: Mdp,
    space: StateSpace,
    env: SplitMix64,
}

impl Run {
    fn new(config: QConfig, stochastic: bool, seed: u64) -> Run {
        let mdp = Mdp {
            n_actions: config.n_actions(),
            stochastic,
        };
        let space = StateSpace::new(&config);
        let ctrl = Controller::new(Settings {
            config,
            warm_start: WarmStart::Cold,
            seed,
            ..Settings::default()
        })
        .unwrap();
        Run {
            ctrl,
            mdp,
            space,
            env: SplitMix64::new(seed ^ 0x5eed),
        }
    }

    /// One run of the protocol from state A: the controller's command each step, answered by the problem.
    fn episode(&mut self) -> EpisodeSummary {
        self.ctrl.begin_episode().unwrap();
        let (mut s, mut fuel) = (A, 0.0);
        for _ in 0..STEPS {
            let em = self.ctrl.step(&self.mdp.obs(s, fuel)).unwrap();
            let a = self
                .ctrl
                .config()
                .actions_nm
                .iter()
                .position(|&t| t == em)
                .expect("the command is one of the actions");
            (fuel, s) = self.mdp.sample(s, a, &mut self.env);
        }
        self.ctrl.finish_episode(&self.mdp.obs(s, fuel)).unwrap()
    }

    /// The controller state of each problem state.
    fn state(&self, s: usize) -> usize {
        self.space.state(0.0, DEMAND_NM[s])
    }

    /// The greedy action of each problem state on the learned table.
    fn greedy(&self) -> [usize; STATES] {
        let st = self.ctrl.learning_state();
        [A, B, C].map(|s| st.q.greedy(self.state(s), st.config.default_action))
    }
}

#[test]
fn the_designed_optimum_is_the_optimum_and_not_the_myopic_choice() {
    for config in [QConfig::paper(), QConfig::learning()] {
        // Distinct states for the three demands.
        let r = Run::new(config.clone(), false, 1);
        assert_eq!(
            [A, B, C].map(|s| r.state(s)),
            [0, 1, 2].map(|k| config.state_index(0, k))
        );
        for stochastic in [false, true] {
            let mdp = Mdp {
                n_actions: config.n_actions(),
                stochastic,
            };
            // gamma = 1 (paper) has no finite discounted value: 0.99 stands for it (the optimum of the mean
            // reward per step is the same).
            let gamma = config.gamma.min(0.99);
            assert_eq!(
                mdp.value_iteration(&config, gamma),
                mdp.optimum(),
                "{} stochastic {stochastic}",
                config.name
            );
            // Myopically, A's best action is 2.
            let now = |a: usize| mdp.outcomes(A, a)[0].1;
            let myopic = (0..mdp.n_actions)
                .min_by(|&x, &y| now(x).total_cmp(&now(y)))
                .unwrap();
            assert_eq!(myopic, 2);
        }
    }
}

/// The greedy policy's shortfall from the optimum, as a fraction of the cold start's (every state on the default
/// action): 0 = optimal, 1 = no better than the cold start. Discounted with the configuration's gamma (0.99 for
/// gamma = 1).
fn regret(r: &Run) -> f64 {
    let config = r.ctrl.config();
    let gamma = config.gamma.min(0.99);
    let optimum = r.mdp.value_of(config, gamma, r.mdp.optimum());
    let cold = r
        .mdp
        .value_of(config, gamma, [config.default_action; STATES]);
    (optimum - r.mdp.value_of(config, gamma, r.greedy())) / (optimum - cold)
}

fn train(config: QConfig, stochastic: bool, seed: u64, iterations: u64) -> Run {
    let mut r = Run::new(config, stochastic, seed);
    while r.ctrl.iteration() < iterations {
        r.episode();
    }
    assert_eq!(r.ctrl.iteration(), iterations);
    r
}

/// `learning` on the deterministic problem: the delayed decision (pay 7 g/s in A to reach the cheap C, against the
/// myopic 4 g/s) is learned by every seed, and the greedy policy comes within 2 % of the optimum.
///
/// Slowly: 20000 runs of 40 steps for a problem of three states. The visit-count learning rate max(1/n, 0.02)
/// makes a rarely tried action's value the mean of its targets, most of them taken early when every value was
/// still far below its final level, so it looks worse than it is until its tries at the exploration floor
/// (ε = 0.02 over 36 actions) wash those out. The last 0.1 g/s (C's best action against its neighbour) is the
/// slowest: some seeds have not settled it at 20000.
#[test]
fn learning_finds_the_delayed_optimum_of_the_deterministic_problem() {
    for seed in 1..=4 {
        let r = train(QConfig::learning(), false, seed, 20_000);
        let (greedy, optimum) = (r.greedy(), r.mdp.optimum());
        assert_eq!(greedy[A], optimum[A], "seed {seed}: greedy {greedy:?}");
        assert!(
            greedy[C].abs_diff(optimum[C]) <= 1,
            "seed {seed}: greedy {greedy:?}"
        );
        let x = regret(&r);
        assert!(
            (0.0..=0.02).contains(&x),
            "seed {seed}: greedy {greedy:?}, optimum {optimum:?}, regret {x}"
        );
        // Every exploration run updated Q (no experience filter).
        assert_eq!(r.ctrl.updates(), 20_000);
    }
}

/// `learning` on the stochastic problem (C reached with probability 0.9, ±0.4 g/s on every fuel rate): every
/// seed improves on the cold start, most reach the delayed optimum; a seed whose early estimates of C stayed low
/// keeps the myopic action in A (the same visit-count averaging as above: C is then visited only by exploration,
/// and its values stay stale).
#[test]
fn learning_improves_the_policy_of_the_stochastic_problem() {
    let runs: Vec<(u64, [usize; STATES], f64)> = (1..=4)
        .map(|seed| {
            let r = train(QConfig::learning(), true, seed, 20_000);
            (seed, r.greedy(), regret(&r))
        })
        .collect();
    let optimum = Mdp {
        n_actions: QConfig::learning().n_actions(),
        stochastic: true,
    }
    .optimum();
    for &(seed, greedy, x) in &runs {
        assert!(x < 0.5, "seed {seed}: greedy {greedy:?}, regret {x}");
    }
    let found: Vec<u64> = runs
        .iter()
        .filter(|r| r.1[A] == optimum[A] && r.2 <= 0.05)
        .map(|r| r.0)
        .collect();
    assert!(found.len() >= 3, "{runs:?}");
}

/// `paper` (Table 2 literally) on both problems: it never leaves the cold start's policy, the default action in
/// every state, although its experience evaluation accepts explorations here (the default action is poor enough
/// for some ε-greedy runs to beat the greedy one). What holds the policy is γ = 1 with rewards near +1 and no
/// terminal state: each accepted run moves the greedy actions' values by α·(≈1 + max Q(s′) − Q), so they grow
/// without bound (to the hundreds here), while an action an exploration tried once holds α of one such target and
/// stays far below them. Noise does not change that, so the stochastic variant does not learn either.
#[test]
fn paper_keeps_the_cold_starts_policy_while_its_values_grow() {
    for stochastic in [false, true] {
        for seed in 1..=2 {
            let r = train(QConfig::paper(), stochastic, seed, 2_000);
            let d = r.ctrl.config().default_action;
            assert_eq!(
                r.greedy(),
                [d; STATES],
                "stochastic {stochastic} seed {seed}"
            );
            assert_eq!(regret(&r), 1.0);
            assert!(r.ctrl.updates() > 100, "{}", r.ctrl.updates());
            let st = r.ctrl.learning_state();
            let q_max = (0..STATES)
                .map(|s| st.q.max(r.state(s)))
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(q_max > 100.0, "max Q {q_max}");
        }
    }
}

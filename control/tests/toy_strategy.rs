//! A strategy from outside the crate runs in the controller's shell: an "all electric" strategy (the EM gives the
//! whole demand) built by the test and handed to `Controller::with_strategy`. The shell still validates
//! observations, computes the state and the reward of every closed transition and reports them.

use hevsim_control::{
    Action, ControlError, Controller, Observation, RunKind, RunOutcome, Settings, Strategy,
    StrategyInputs, Transition,
};

struct AllElectric {
    recorded: Vec<Transition>,
    runs: u64,
}

impl AllElectric {
    fn build(inputs: StrategyInputs) -> Result<Box<dyn Strategy + Send>, ControlError> {
        Ok(Box::new(AllElectric {
            recorded: Vec::with_capacity(inputs.episode_capacity),
            runs: 0,
        }))
    }
}

impl Strategy for AllElectric {
    fn begin_episode(&mut self) -> Result<RunKind, ControlError> {
        self.runs += 1;
        Ok(RunKind::Evaluation)
    }

    fn act(&mut self, obs: &Observation, _state: u32) -> Action {
        Action {
            index: 0,
            torque_nm: obs.torque_demand,
        }
    }

    fn record(&mut self, transition: Transition) {
        self.recorded.push(transition);
    }

    fn finish_episode(&mut self) -> Result<RunOutcome, ControlError> {
        Ok(RunOutcome::default())
    }

    fn abort_episode(&mut self) {
        self.recorded.clear();
    }

    fn run_iteration(&self) -> u64 {
        self.runs
    }

    fn transitions(&self) -> &[Transition] {
        &self.recorded
    }
}

fn obs(speed: f64, demand: f64, fuel_rate: f64, battery_power: f64) -> Observation {
    Observation {
        vehicle_speed: speed,
        torque_demand: demand,
        soc: 0.6,
        fuel_rate,
        battery_power,
        gear: 0,
    }
}

#[test]
fn a_strategy_from_outside_runs_in_the_shell() {
    let mut c = Controller::with_strategy(Settings::default(), AllElectric::build).unwrap();
    assert_eq!(c.strategy(), None);
    assert_eq!(c.begin_episode().unwrap(), RunKind::Evaluation);
    assert_eq!(c.step(&obs(5.0, 80.0, 0.0, 0.0)).unwrap(), 80.0);
    assert_eq!(c.step(&obs(6.0, 120.0, 0.2, 9_000.0)).unwrap(), 120.0);
    assert_eq!(c.status().run_iteration, 1);
    let reward = c.config().reward.reward_at(0.2, 9_000.0, 6.0);
    assert_eq!(c.last_reward(), reward);
    let space = hevsim_control::StateSpace::new(c.config());
    let t = c.transitions()[0];
    assert_eq!(t.s as usize, space.state_of(5.0, 80.0, 0.6));
    assert_eq!(t.s_next as usize, space.state_of(6.0, 120.0, 0.6));
    assert_eq!(t.r, reward);

    // The shell rejects a bad observation before the strategy sees it.
    let err = c
        .step(&obs(f64::NAN, 0.0, 0.0, 0.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("vehicle_speed"), "{err}");

    let s = c.finish_episode(&obs(6.0, 0.0, 0.1, 1_000.0)).unwrap();
    assert_eq!(s.run, RunKind::Evaluation);
    assert_eq!(s.steps, 2);
    assert_eq!(s.transitions, 2);
    assert!(!s.accepted && !s.saved);
    // A strategy that does not learn reports a protocol that has not started.
    assert_eq!((s.iteration, s.updates, s.r_tot), (0, 0, 0.0));
}

#[test]
fn the_shell_validates_the_settings_for_an_outside_strategy() {
    let settings = Settings {
        ecms_grid_step_nm: 0.0,
        ..Settings::default()
    };
    let err = Controller::with_strategy(settings, AllElectric::build)
        .unwrap_err()
        .to_string();
    assert!(err.contains("ecms_grid_step"), "{err}");
}

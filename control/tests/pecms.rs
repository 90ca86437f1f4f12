//! Predictive adaptive ECMS through the `Controller` on the real powertrain model: causality, determinism, the
//! relation to adaptive ECMS, and its settings.

use hevsim_control::{
    AecmsParams, Controller, Observation, PecmsParams, RunKind, Settings, StrategyKind,
};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

fn powertrain() -> Powertrain {
    Powertrain::new(PlantParams::default(), Maps::embedded_arc())
}

fn controller(pt: &Powertrain, strategy: StrategyKind, pecms: PecmsParams) -> Controller {
    Controller::new(Settings {
        strategy,
        model: Some(Box::new(pt.clone())),
        pecms,
        ..Settings::default()
    })
    .unwrap()
}

/// Observations along a cycle: its speed, a demand that follows the acceleration (with a floor for the road load),
/// and an SOC drifting around 0.6. Not a closed loop: these tests are about what the controller does with inputs.
fn observations(n: usize) -> Vec<Observation> {
    let cycle = DriveCycle::builtin("udds").unwrap();
    (0..n)
        .map(|k| {
            let v = cycle.speed_mps[k];
            let a = cycle.speed_mps[k + 1] - v;
            let demand = if v > 0.0 || a > 0.0 {
                (30.0 + 120.0 * a).clamp(0.0, 400.0)
            } else {
                0.0
            };
            Observation {
                vehicle_speed: v,
                torque_demand: demand,
                soc: 0.6 + 0.02 * (k as f64 / 50.0).sin(),
                fuel_rate: 0.3,
                battery_power: 1000.0,
                gear: 0,
            }
        })
        .collect()
}

fn run(c: &mut Controller, obs: &[Observation]) -> Vec<f64> {
    c.begin_episode().unwrap();
    let out = obs.iter().map(|o| c.step(o).unwrap()).collect();
    c.finish_episode(obs.last().unwrap()).unwrap();
    out
}

#[test]
fn the_choice_at_t_does_not_depend_on_later_inputs() {
    let pt = powertrain();
    let obs = observations(300);
    let mut c = controller(&pt, StrategyKind::Pecms, PecmsParams::default());
    let base = run(&mut c, &obs);
    for k in [0, 1, 57, 150, 298] {
        // everything after step k replaced: a hard acceleration at full demand, another SOC
        let mut changed = obs.clone();
        for o in &mut changed[k + 1..] {
            o.vehicle_speed += 7.0;
            o.torque_demand = 400.0;
            o.soc = 0.35;
        }
        let out = run(&mut c, &changed);
        assert_eq!(out[..=k], base[..=k], "choices up to step {k}");
        if k + 2 < obs.len() {
            assert_ne!(
                out[k + 1..],
                base[k + 1..],
                "the later inputs matter after step {k}"
            );
        }
    }
}

#[test]
fn same_inputs_same_outputs() {
    let pt = powertrain();
    let obs = observations(400);
    let mut a = controller(&pt, StrategyKind::Pecms, PecmsParams::default());
    let mut b = controller(&pt, StrategyKind::Pecms, PecmsParams::default());
    let first = run(&mut a, &obs);
    assert_eq!(
        run(&mut a, &obs),
        first,
        "a second episode on the same instance"
    );
    assert_eq!(run(&mut b, &obs), first, "another instance");
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&run(&mut b, &obs)), bits(&first));
}

#[test]
fn zero_horizons_are_adaptive_ecms_and_the_prediction_changes_choices() {
    let pt = powertrain();
    let obs = observations(400);
    let zero = PecmsParams {
        speed_horizon_s: 0.0,
        demand_horizon_s: 0.0,
        ..PecmsParams::default()
    };
    let mut p0 = controller(&pt, StrategyKind::Pecms, zero);
    let mut a = controller(&pt, StrategyKind::Aecms, PecmsParams::default());
    let aecms = run(&mut a, &obs);
    assert_eq!(run(&mut p0, &obs), aecms);
    let mut p = controller(&pt, StrategyKind::Pecms, PecmsParams::default());
    let pecms = run(&mut p, &obs);
    let differ = pecms.iter().zip(&aecms).filter(|(x, y)| x != y).count();
    assert!(differ > 10, "{differ} of {} steps differ", obs.len());
    // while the speed and demand are steady the prediction is the observation: same choice as adaptive ECMS
    // whenever the two previous observations were equal and the law's state agrees (here: step 1 after two
    // identical standstill observations)
    assert_eq!(
        (obs[0].vehicle_speed, obs[0].torque_demand),
        (obs[1].vehicle_speed, obs[1].torque_demand)
    );
    assert_eq!(pecms[..2], aecms[..2]);
}

#[test]
fn pecms_strategy_settings() {
    let pt = powertrain();
    assert_eq!(
        "pecms".parse::<StrategyKind>().unwrap(),
        StrategyKind::Pecms
    );
    assert!(StrategyKind::Pecms.needs_model());
    let e = "PECMS".parse::<StrategyKind>().unwrap_err().to_string();
    assert!(e.contains("pecms"), "{e}");
    let e = Controller::new(Settings {
        strategy: StrategyKind::Pecms,
        ..Settings::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("model"), "{e}");
    let e = Controller::new(Settings {
        strategy: StrategyKind::Pecms,
        model: Some(Box::new(pt.clone())),
        pecms: PecmsParams {
            speed_horizon_s: -1.0,
            ..PecmsParams::default()
        },
        ..Settings::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("pecms_speed_horizon") && e.contains("-1"), "{e}");
    let mut c = controller(&pt, StrategyKind::Pecms, PecmsParams::default());
    let kind = c.begin_episode().unwrap();
    assert_eq!(
        (kind, kind.as_str(), kind.code()),
        (RunKind::Pecms, "pecms", 6)
    );
    assert_eq!(c.equivalence_factor(), Some(AecmsParams::default().s0));
    assert_eq!(c.prediction(), None);
    c.step(&Observation {
        vehicle_speed: 5.0,
        torque_demand: 50.0,
        soc: 0.6,
        ..Observation::default()
    })
    .unwrap();
    let p = c.prediction().unwrap();
    assert_eq!((p.speed_mps, p.torque_demand_nm), (5.0, 50.0));
    assert!(c.transitions().is_empty(), "no learning, nothing recorded");
    let s = c
        .finish_episode(&Observation {
            soc: 0.6,
            ..Observation::default()
        })
        .unwrap();
    assert!(!s.saved && s.run == RunKind::Pecms);
}

/// Under `arbitration = hold` the plant fixes the engine from the demand it sees at the step start, so what
/// predictive adaptive ECMS keeps of its choice at the prediction is the engine's torque: the command leaves the
/// engine, at the observed demand, the torque the same choice leaves it at the predicted demand (or the engine off
/// when the choice is electric). Under `follow` the command is the choice itself.
#[test]
fn under_hold_the_command_keeps_the_engine_torque_chosen_at_the_prediction() {
    use hevsim_control::{ecms::fine_grid, PredictiveEcms, RewardParams};
    use hevsim_powertrain::params::Arbitration;
    let model = |arbitration| {
        Powertrain::new(
            PlantParams {
                arbitration,
                ..PlantParams::default()
            },
            Maps::embedded_arc(),
        )
    };
    let (hold, follow) = (model(Arbitration::Hold), model(Arbitration::Follow));
    let pecms = || {
        PredictiveEcms::new(
            fine_grid(-100.0, 250.0, 1.0),
            RewardParams::default(),
            AecmsParams::default(),
            PecmsParams::default(),
        )
    };
    let (mut h, mut f) = (pecms(), pecms());
    h.reset(&hold);
    f.reset(&follow);
    let mut checked = 0;
    for o in observations(400) {
        let th = h.choose_torque(&hold, o.vehicle_speed, o.torque_demand, o.soc);
        let tf = f.choose_torque(&follow, o.vehicle_speed, o.torque_demand, o.soc);
        let p = h.last_prediction().expect("a prediction");
        if o.torque_demand <= 0.0 || p.torque_demand_nm == o.torque_demand {
            assert_eq!(th, tf, "nothing to translate");
            continue;
        }
        let gear = h.gear();
        let at_prediction = hold.engine_need(gear, p.torque_demand_nm, tf);
        let now = hold.select_gear(o.vehicle_speed, gear, o.torque_demand);
        let applied = hold.engine_need(now, o.torque_demand, th);
        if at_prediction > 0.0 {
            assert!(
                (applied - at_prediction).abs() < 1e-9 * (1.0 + at_prediction),
                "engine {applied} N.m at the observed demand against {at_prediction} N.m chosen"
            );
            checked += 1;
        } else {
            assert!(
                applied <= 1e-9,
                "electric choice, engine left {applied} N.m"
            );
        }
    }
    assert!(
        checked > 20,
        "only {checked} steps with the engine on and a prediction that differs"
    );
}

//! Bit-exact figures of every strategy through the controller on the quasi-static model: one UDDS episode each
//! (fuel and final SOC) and a short Q-learning training (hash of the Q table and R_tot). They pin the results so
//! that a change of the controller's structure that changes any number, however little, fails here. The figures
//! are this build's own, not the paper's.

use hevsim_control::{
    closed_loop, Controller, LearningMode, PecmsParams, Settings, StrategyKind, WarmStart,
};
use hevsim_optimal::{qss, CycleSteps};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

fn setup() -> (Powertrain, CycleSteps) {
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    let steps = CycleSteps::new(&pt, &DriveCycle::builtin("udds").unwrap());
    (pt, steps)
}

fn settings(pt: &Powertrain, strategy: StrategyKind) -> Settings {
    let mut s = Settings {
        strategy,
        pecms: PecmsParams::default(),
        ..Settings::default()
    };
    closed_loop::for_plant(&mut s, &pt.params, Some(pt.clone()));
    s
}

/// FNV-1a over the bits of every Q value.
fn hash(values: &[f64]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn episode(strategy: StrategyKind) -> (u64, u64) {
    let (pt, steps) = setup();
    let mut c = Controller::new(settings(&pt, strategy)).unwrap();
    let run = qss::run_controller(&pt, &steps, 0.6, &mut c).unwrap();
    eprintln!(
        "{strategy}: fuel {} g ({:#x}), soc {} ({:#x})",
        run.fuel_g,
        run.fuel_g.to_bits(),
        run.soc_final,
        run.soc_final.to_bits()
    );
    (run.fuel_g.to_bits(), run.soc_final.to_bits())
}

fn training(warm_start: WarmStart, runs: usize) -> (u64, u64) {
    let (pt, steps) = setup();
    let steps = steps.truncated(300);
    let mut s = settings(&pt, StrategyKind::QLearning);
    s.warm_start = warm_start;
    s.learning = LearningMode::Train;
    s.seed = 7;
    let mut c = Controller::new(s).unwrap();
    for _ in 0..runs {
        qss::run_controller(&pt, &steps, 0.6, &mut c).unwrap();
    }
    let st = c.learning_state();
    let h = hash(st.q.values());
    eprintln!(
        "{warm_start:?}: q hash {h:#x}, r_tot {} ({:#x}), updates {}",
        st.r_tot,
        st.r_tot.to_bits(),
        st.updates
    );
    (h, st.r_tot.to_bits())
}

#[test]
fn ecms_episode_is_pinned() {
    assert_eq!(
        episode(StrategyKind::Ecms),
        (0x40614e484d2e030f, 0x3fdc635734f3da20)
    );
}

#[test]
fn aecms_episode_is_pinned() {
    assert_eq!(
        episode(StrategyKind::Aecms),
        (0x4076af5aac2038bb, 0x3fe32509e049ce92)
    );
}

#[test]
fn pecms_episode_is_pinned() {
    assert_eq!(
        episode(StrategyKind::Pecms),
        (0x4076a29078be4a85, 0x3fe31b7866d6a5a7)
    );
}

#[test]
fn qlearning_first_training_run_is_pinned() {
    assert_eq!(
        episode(StrategyKind::QLearning),
        (0x405e5279d74dd1a6, 0x3fe3691ea404d754)
    );
}

#[test]
fn cold_training_is_pinned() {
    assert_eq!(
        training(WarmStart::Cold, 8),
        (0x3bc4a4ccb4cdb93f, 0x4072be172c30c7ac)
    );
}

#[test]
fn heuristic_training_is_pinned() {
    assert_eq!(
        training(WarmStart::Heuristic, 8),
        (0xd4ab0f2d5cd5b7be, 0x4072be2244ada979)
    );
}

#[test]
fn ecms_training_is_pinned() {
    assert_eq!(
        training(WarmStart::Ecms, 8),
        (0xc3f889c431d84884, 0x4072bd61d9b055ec)
    );
}

//! The `supervisor`'s learned correction of its model on plants with a known mismatch (no FMI): the plant is our
//! powertrain with one thing changed, the controller keeps the nominal model, and what it learns must have the
//! sign and size of the change.

use std::sync::Arc;

use hevsim_control::closed_loop::{self, LoopPlant};
use hevsim_control::plant_estimate::PlantEstimate;
use hevsim_control::supervisor_file;
use hevsim_control::{
    ControlError, Controller, LearningMode, Observation, Settings, StrategyKind, WarmStart,
};
use hevsim_powertrain::{DriveCycle, Maps, Plant, PlantParams, Powertrain};

struct Forward<'a> {
    plant: Plant,
    cycle: &'a DriveCycle,
}

impl LoopPlant for Forward<'_> {
    type Error = ControlError;

    fn observe(&mut self, _k: usize) -> Observation {
        Observation::from(&self.plant.outputs())
    }

    fn apply(&mut self, k: usize, cmd: f64) -> Result<(), ControlError> {
        let c = self.cycle;
        let t = c.time_s[k];
        let h = c.time_s[k + 1] - t;
        self.plant
            .step(t, h, c.speed_at(t), c.slope_at(t), cmd)
            .expect("plant step");
        Ok(())
    }
}

/// Trains the supervisor (ECMS start, nominal model) for `iterations` runs of UDDS on a plant with `params` and
/// `maps`, and returns what its file holds of the plant.
fn learn(params: &PlantParams, maps: Arc<Maps>, iterations: usize) -> PlantEstimate {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("supervisor.json");
    let nominal = PlantParams::default();
    let mut settings = Settings {
        strategy: StrategyKind::Supervisor,
        warm_start: WarmStart::Ecms,
        learning: LearningMode::Train,
        qtable_path: Some(path.clone()),
        qtable_sync: false,
        ..Settings::default()
    };
    closed_loop::for_plant(
        &mut settings,
        &nominal,
        Some(Powertrain::new(nominal.clone(), Maps::embedded_arc())),
    );
    let mut ctrl = Controller::new(settings).unwrap();
    let cycle = DriveCycle::builtin("udds").unwrap();
    for _ in 0..iterations {
        let mut plant = Plant::new(params.clone(), maps.clone()).unwrap();
        plant.update_outputs(cycle.speed_at(0.0), 0.0);
        let mut f = Forward {
            plant,
            cycle: &cycle,
        };
        closed_loop::run_episode(&mut ctrl, &mut f, cycle.len() - 1).unwrap();
    }
    supervisor_file::load(&path).unwrap().estimate
}

#[test]
fn a_less_efficient_em_gear_is_learned_as_a_weaker_em() {
    let plant = PlantParams {
        em_mech_efficiency: 0.90,
        ..PlantParams::default()
    };
    let est = learn(&plant, Maps::embedded_arc(), 6);
    // The EM's torque at the wheels is 0.90 / 0.97 of the model's.
    let rho = est.correction.em_effectiveness;
    let truth = 0.90 / PlantParams::default().em_mech_efficiency;
    assert!(
        (rho - truth).abs() < 0.04,
        "learned effectiveness {rho}, the plant's {truth}"
    );
    // The model's prediction of the electric steps' battery power, off by about 8 % at first, is right at the end.
    assert!(est.previous_ratio.is_some(), "ρ never moved");
    let last_ratio = est.last_ratio.expect("a run measured electric driving");
    assert!(
        (last_ratio - 1.0).abs() <= 0.02,
        "measured / predicted electric energy {last_ratio} in the last run"
    );
    assert!(est.electric_samples > 500, "{}", est.electric_samples);
}

#[test]
fn an_engine_that_burns_more_is_learned_as_a_positive_fuel_residual() {
    let mut maps = Maps::embedded();
    for z in maps.engine_fuel.z.iter_mut() {
        *z *= 1.10;
    }
    let est = learn(&PlantParams::default(), Arc::new(maps), 3);
    let nominal = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    // Typical UDDS engine points: 1500-2500 rpm at 40-80 N.m; the plant burns 10 % more there.
    for (rpm, torque) in [(1500.0, 40.0), (2000.0, 60.0), (2500.0, 80.0)] {
        let w = rpm * std::f64::consts::PI / 30.0;
        let model = nominal.maps.engine_fuel.eval(rpm, torque);
        let r = est.correction.bounded_fuel_residual(w, torque, model);
        assert!(
            (0.04..=0.16).contains(&(r / model)),
            "at {rpm} rpm, {torque} N.m: residual {r:.4} g/s of the model's {model:.4} g/s"
        );
    }
    // The EM is as modelled: ρ stays near 1.
    assert!((est.correction.em_effectiveness - 1.0).abs() < 0.03);
    assert!(est.fuel_samples > 500, "{}", est.fuel_samples);
}

#[test]
fn on_the_plant_the_model_describes_the_correction_stays_small() {
    let est = learn(&PlantParams::default(), Maps::embedded_arc(), 3);
    assert!((est.correction.em_effectiveness - 1.0).abs() < 0.03);
    let nominal = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    for (rpm, torque) in [(1500.0, 40.0), (2000.0, 60.0), (2500.0, 80.0)] {
        let w = rpm * std::f64::consts::PI / 30.0;
        let model = nominal.maps.engine_fuel.eval(rpm, torque);
        let r = est.correction.bounded_fuel_residual(w, torque, model);
        assert!(
            (r / model).abs() < 0.03,
            "at {rpm} rpm, {torque} N.m: residual {r:.4} g/s of {model:.4} g/s"
        );
    }
}

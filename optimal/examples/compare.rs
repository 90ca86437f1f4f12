//! DP, adaptive ECMS, ECMS and the rule-based split on UDDS, HWFET and WLTC Class 3b (quasi-static model), then
//! ECMS, ECMS with the electric candidate, adaptive ECMS and the DP schedule in the forward plant (the powertrain
//! crate's `Plant`, driver in the loop, no FMU), all with SOC-corrected economy.
//! `cargo run --release -p hevsim-optimal --example compare [cycle...]`; `... -- sweep`: adaptive-ECMS (s0, kp,
//! electric candidate) sweep in the forward plant.

use hevsim_control::closed_loop::{self, LoopPlant};
use hevsim_control::{AecmsParams, ControlError, Controller, Observation, Settings, StrategyKind};
use hevsim_optimal::{compare, DpOptions, FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY};
use hevsim_powertrain::{DriveCycle, Maps, Plant, PlantParams, Powertrain};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(|s| s.as_str()) == Some("sweep") {
        let params = PlantParams::default();
        let pt = Powertrain::new(params.clone(), Maps::embedded_arc());
        for name in ["udds", "hwfet", "wltc"] {
            let cycle = DriveCycle::builtin(name).expect("cycle");
            for ev in [false, true] {
                for s0 in [2.6, 2.8, 3.0, 3.2, 3.4] {
                    for kp in [10.0, 20.0, 40.0] {
                        let a = AecmsParams {
                            s0,
                            kp,
                            electric_candidate: ev,
                            ..AecmsParams::default()
                        };
                        let (f, soc, e) =
                            forward_with(&params, &pt, &cycle, StrategyKind::Aecms, false, a);
                        println!("{name} ev={ev} s0={s0} kp={kp}: fuel {f:.1} soc {soc:.4} corr mpg {:.2} mpg {:.2}", e.corrected_mpg, e.mpg);
                    }
                }
            }
        }
        return;
    }
    let cycles: Vec<&str> = if args.is_empty() {
        vec!["udds", "hwfet", "wltc"]
    } else {
        args.iter().map(|s| s.as_str()).collect()
    };
    let params = PlantParams::default();
    let pt = Powertrain::new(params.clone(), Maps::embedded_arc());
    for name in cycles {
        let cycle = DriveCycle::builtin(name).expect("cycle");
        let (dp, rows) =
            compare(&pt, &cycle, &DpOptions::default(), &AecmsParams::default()).expect("compare");
        println!(
            "== {name}: {:.0} m, DP solve {:.2} s ({} SOC points), value {:.2} g, marginal {:.0} g/SOC (efficiency {:.3}), unmet {}",
            dp.distance_m, dp.solve_time_s, dp.soc_points, dp.value_g, dp.marginal_fuel_g_per_soc,
            dp.marginal_efficiency, dp.unmet_steps
        );
        println!(
            "  {:<11} {:>9} {:>8} {:>8} {:>9} {:>8} {:>9} {:>7}",
            "strategy", "fuel g", "mpg", "SOC end", "NEC %", "corr g", "corr mpg", "% DP"
        );
        for r in &rows {
            println!(
                "  {:<11} {:>9.2} {:>8.2} {:>8.4} {:>+9.3} {:>8.2} {:>9.2} {:>7.1}{}",
                r.strategy,
                r.fuel_g,
                r.economy.mpg,
                r.soc_final,
                100.0 * r.economy.nec_fraction,
                r.economy.corrected_fuel_g,
                r.economy.corrected_mpg,
                r.percent_of_dp,
                if r.economy.nec_flag {
                    "  (|NEC| > 1 %)"
                } else {
                    ""
                }
            );
        }
        // Forward replay through the plant (no FMU): speed_ref with its slope, DP command held per second.
        let mut plant = Plant::new(params.clone(), Maps::embedded_arc()).expect("plant");
        let sched = dp.em_torque_schedule();
        for (k, &cmd) in sched.iter().enumerate() {
            let t = cycle.time_s[k];
            let h = cycle.time_s[k + 1] - t;
            plant
                .step(t, h, cycle.speed_at(t), cycle.slope_at(t), cmd)
                .expect("plant step");
        }
        let o = plant.outputs();
        for (strategy, ev) in [
            (StrategyKind::Ecms, false),
            (StrategyKind::Ecms, true),
            (StrategyKind::Aecms, true),
        ] {
            let (fuel, soc, e) = forward_controller(&params, &pt, &cycle, strategy, ev);
            println!(
                "  {strategy}{} in the forward plant: fuel {fuel:.2} g, SOC end {soc:.4}, {}",
                if ev && strategy == StrategyKind::Ecms {
                    " (electric candidate)"
                } else {
                    ""
                },
                e.summary_line()
            );
        }
        let e = FuelEconomy::from_soc(
            &pt,
            o.fuel_mass,
            o.distance,
            params.soc_init,
            o.soc,
            DEFAULT_EQUIVALENCE_EFFICIENCY,
        );
        println!(
            "  DP schedule in the forward plant: fuel {:.2} g, SOC end {:.4}, {} ",
            o.fuel_mass,
            o.soc,
            e.summary_line()
        );
    }
}

/// A controller strategy against the forward plant (driver in the loop), as the co-simulation master runs them.
fn forward_controller(
    params: &PlantParams,
    pt: &Powertrain,
    cycle: &DriveCycle,
    strategy: StrategyKind,
    electric: bool,
) -> (f64, f64, FuelEconomy) {
    forward_with(
        params,
        pt,
        cycle,
        strategy,
        electric,
        AecmsParams::default(),
    )
}

pub fn forward_with(
    params: &PlantParams,
    pt: &Powertrain,
    cycle: &DriveCycle,
    strategy: StrategyKind,
    electric: bool,
    aecms: AecmsParams,
) -> (f64, f64, FuelEconomy) {
    let mut settings = Settings {
        strategy,
        ecms_electric_candidate: electric,
        aecms,
        ..Settings::default()
    };
    closed_loop::for_plant(&mut settings, params, Some(pt.clone()));
    let mut ctrl = Controller::new(settings).expect("settings");
    let mut plant = Plant::new(params.clone(), Maps::embedded_arc()).expect("plant");
    plant.update_outputs(cycle.speed_at(0.0), 0.0);
    let mut forward = Forward { plant, cycle };
    closed_loop::run_episode(&mut ctrl, &mut forward, cycle.len() - 1).expect("episode");
    let o = forward.plant.outputs();
    let e = FuelEconomy::from_soc(
        pt,
        o.fuel_mass,
        o.distance,
        params.soc_init,
        o.soc,
        DEFAULT_EQUIVALENCE_EFFICIENCY,
    );
    (o.fuel_mass, o.soc, e)
}

/// The plant in the loop, following `cycle`.
struct Forward<'a> {
    plant: Plant,
    cycle: &'a DriveCycle,
}

impl LoopPlant for Forward<'_> {
    type Error = ControlError;

    fn observe(&mut self, _k: usize) -> Observation {
        Observation::from(&self.plant.outputs())
    }

    fn apply(&mut self, k: usize, em_torque_cmd: f64) -> Result<(), ControlError> {
        let c = self.cycle;
        let t = c.time_s[k];
        let h = c.time_s[k + 1] - t;
        self.plant
            .step(t, h, c.speed_at(t), c.slope_at(t), em_torque_cmd)
            .expect("plant step");
        Ok(())
    }
}

//! hevsim-optimal: optimal and adaptive baselines on the project's quasi-static powertrain model.
//!
//! - [`charge_balance`]: the charge-balanced fuel economy strategies are ranked on (SAE J1711 regression over
//!   initial SOCs, or back-to-back repeats until charge-sustaining), independent of an assumed efficiency.
//! - [`economy`]: SOC-corrected fuel economy (net battery energy, SAE J1711 flag, corrected mpg) for every report.
//! - [`steps`]: a drive cycle seen backward (speed followed exactly): wheel force, gear, demand or brake per step.
//! - [`qss`]: quasi-static runs of any strategy (ECMS, adaptive ECMS, rule-based, a replayed schedule) on those
//!   steps, through the same `Powertrain::evaluate` as the plant.
//! - [`dp`]: dynamic programming over the cycle: the fuel-optimal EM torque sequence under a charge-sustaining
//!   terminal window, its SOC trajectory and the schedule to replay in the plant FMU.
//!
//! Entry points for the master: [`dp::solve`] (or [`dp::solve_steps`]), [`dp::DpSolution::em_torque_schedule`],
//! [`dp::DpSolution::write_csv`], [`economy::FuelEconomy`], and [`compare`] for the table of strategies on one cycle.

pub mod charge_balance;
pub mod dp;
pub mod economy;
pub mod mismatch;
pub mod qss;
pub mod steps;

pub use dp::{solve, solve_steps, ActionSet, DeltaSoc, DpError, DpOptions, DpSolution, DpSummary};
pub use economy::{
    battery_energy_from_soc, FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY, J1711_NEC_LIMIT,
};
pub use qss::QssRun;
pub use steps::{CycleSteps, Step, StepKind};

use hevsim_control::AecmsParams;
use hevsim_powertrain::cycle::DriveCycle;
use hevsim_powertrain::powertrain::Powertrain;
use serde::{Deserialize, Serialize};

/// One strategy's line in a comparison on the quasi-static model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComparisonRow {
    pub strategy: String,
    pub fuel_g: f64,
    pub soc_final: f64,
    pub economy: FuelEconomy,
    /// Corrected mpg as a percentage of the DP's corrected mpg.
    pub percent_of_dp: f64,
    pub unmet_steps: usize,
}

/// DP, adaptive ECMS, ECMS and the rule-based split on one cycle, all on the quasi-static model from the plant's
/// `soc_init`, with the economy at `DEFAULT_EQUIVALENCE_EFFICIENCY`. Returns the DP solution and the rows (DP first).
pub fn compare(
    pt: &Powertrain,
    cycle: &DriveCycle,
    dp_options: &DpOptions,
    aecms: &AecmsParams,
) -> Result<(DpSolution, Vec<ComparisonRow>), DpError> {
    let steps = CycleSteps::new(pt, cycle);
    let dp = solve_steps(pt, &steps, dp_options)?;
    let soc0 = dp.soc_init;
    let runs = [
        dp.replay(pt, &steps),
        qss::run_aecms(pt, &steps, soc0, aecms.clone()),
        qss::run_ecms(pt, &steps, soc0),
        qss::run_rule_based(pt, &steps, soc0),
    ];
    let dp_mpg = dp.economy.corrected_mpg;
    let rows = runs
        .iter()
        .map(|r| {
            let economy = r.economy_at(pt, dp_options.equivalence_efficiency);
            ComparisonRow {
                strategy: r.strategy.clone(),
                fuel_g: r.fuel_g,
                soc_final: r.soc_final,
                percent_of_dp: 100.0 * economy.corrected_mpg / dp_mpg,
                economy,
                unmet_steps: r.unmet_steps,
            }
        })
        .collect();
    Ok((dp, rows))
}

//! The defaults of the parameter table of docs/plant.md that `absolute_fuel.rs` (`documented_defaults`) does not
//! hold already: the battery, the EM's reduction-gear efficiency, the SOC window, the driver's gains, the torque
//! reference, the current limit, the heating value, the modes and the sub-step. Written out here, not taken from
//! the code, so that a changed default fails until the table is changed with it.

use hevsim_powertrain::params::{Arbitration, EmNoLoadLoss};
use hevsim_powertrain::powertrain::Powertrain;
use hevsim_powertrain::units::G_PER_US_GALLON;
use hevsim_powertrain::{Maps, PlantParams, SplitMode};

#[test]
fn the_parameter_table_holds_the_plant_defaults() {
    let p = PlantParams::default();
    // battery: 250 cells in series, 1 in parallel, 6.5 Ah each; 200 A both ways.
    assert_eq!(p.cells_series, 250);
    assert_eq!(p.cells_parallel, 1);
    assert_eq!(p.cell_capacity, 6.5);
    assert_eq!(p.battery_current_max, 200.0);
    // EM reduction gear: 6.0 (held by absolute_fuel.rs), efficiency 0.97.
    assert_eq!(p.em_mech_efficiency, 0.97);
    // SOC window and start.
    assert_eq!((p.soc_min, p.soc_max, p.soc_init), (0.3, 0.9, 0.6));
    // The driver: T_dmd = accelerator x 400 N.m; PI gains 1.0 per m/s, 0.1 per m, no D.
    assert_eq!(p.torque_ref, 400.0);
    assert_eq!((p.driver_kp, p.driver_ki, p.driver_kd), (1.0, 0.1, 0.0));
    // Fuel: 42.6 MJ/kg, 2835 g per US gallon.
    assert_eq!(p.fuel_lhv, 42.6e6);
    assert_eq!(G_PER_US_GALLON, 2835.0);
    // Engine speed limit 6000 rpm (idle 800 rpm: absolute_fuel.rs).
    assert_eq!(p.engine_max_speed, 6000.0);
    // Modes and the integration sub-step.
    assert_eq!(p.split, SplitMode::Wheel);
    assert_eq!(p.arbitration, Arbitration::Hold);
    assert_eq!(p.em_no_load_loss, EmNoLoadLoss::Map);
    assert_eq!(p.substep, 0.1);
}

#[test]
fn the_em_is_rated_400_nm() {
    let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
    assert_eq!(pt.em.torque_min_rated, -400.0);
}

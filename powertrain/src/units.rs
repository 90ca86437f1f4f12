//! Unit conversions used across the workspace (exact definitions, so mpg figures are comparable).

/// m/s per mph (exact: 1 mile = 1609.344 m).
pub const MPH_TO_MPS: f64 = 0.44704;
/// m/s per km/h.
pub const KMH_TO_MPS: f64 = 1.0 / 3.6;
/// rad/s per rpm.
pub const RPM_TO_RAD_S: f64 = std::f64::consts::PI / 30.0;
/// rpm per rad/s.
pub const RAD_S_TO_RPM: f64 = 30.0 / std::f64::consts::PI;
/// L per US gallon (exact: 231 cubic inches).
pub const L_PER_US_GALLON: f64 = 3.785_411_784;
/// J/kg, lower heating value of gasoline (ADVISOR's): the plant's fuel energy and the reward's equivalent fuel.
pub const GASOLINE_LHV_J_PER_KG: f64 = 42.6e6;
/// g of gasoline per US gallon (ADVISOR density 749 g/L x 3.785 L).
pub const G_PER_US_GALLON: f64 = 2835.0;
/// m per mile.
pub const M_PER_MILE: f64 = 1609.344;
/// s per hour (battery Ah to coulombs).
pub const S_PER_H: f64 = 3600.0;

/// Miles per US gallon from a distance \[m\] and a fuel mass \[g\]; infinite when no fuel was burnt.
pub fn mpg(distance_m: f64, fuel_g: f64) -> f64 {
    (distance_m / M_PER_MILE) / (fuel_g / G_PER_US_GALLON)
}

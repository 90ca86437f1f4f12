//! Longitudinal vehicle: road load and speed state (paper eqs 1-4).

use crate::params::PlantParams;
use serde::{Deserialize, Serialize};

/// Road-load constants, precomputed from [`PlantParams`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vehicle {
    /// kg.
    pub mass: f64,
    /// 1/kg.
    pub inv_mass: f64,
    /// m, wheel radius (front and rear).
    pub wheel_radius: f64,
    /// 1/m.
    pub inv_wheel_radius: f64,
    /// N/(m/s)², `rho * Cd * A / 2`.
    pub aero_coeff: f64,
    /// N, `cos(beta) * f_roll * m * g`, acting against motion.
    pub rolling_force: f64,
    /// N, `sin(beta) * m * g`, positive uphill.
    pub grade_force: f64,
}

/// Road-load forces at one speed \[N\]; all oppose motion except a negative (downhill) grade force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadLoad {
    pub aero: f64,
    pub rolling: f64,
    pub grade: f64,
}

impl RoadLoad {
    pub fn total(&self) -> f64 {
        self.aero + self.rolling + self.grade
    }
}

/// The vehicle's kinematic state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    /// m/s, never negative.
    pub speed: f64,
    /// m travelled.
    pub distance: f64,
}

impl Vehicle {
    pub fn new(p: &PlantParams) -> Vehicle {
        let mg = p.mass * p.gravity;
        Vehicle {
            mass: p.mass,
            inv_mass: 1.0 / p.mass,
            wheel_radius: p.wheel_radius,
            inv_wheel_radius: 1.0 / p.wheel_radius,
            aero_coeff: 0.5 * p.air_density * p.drag_coefficient * p.frontal_area,
            rolling_force: p.road_grade.cos() * p.rolling_resistance * mg,
            grade_force: p.road_grade.sin() * mg,
        }
    }

    /// Road load while moving forward at `speed` [m/s] (eq 4).
    #[inline]
    pub fn road_load(&self, speed: f64) -> RoadLoad {
        RoadLoad {
            aero: self.aero_coeff * speed * speed,
            rolling: self.rolling_force,
            grade: self.grade_force,
        }
    }

    /// Wheel angular speed [rad/s] (eqs 11, 17).
    #[inline]
    pub fn wheel_speed(&self, speed: f64) -> f64 {
        speed * self.inv_wheel_radius
    }
}

/// Result of integrating the longitudinal dynamics over one sub-step with constant forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// m/s at the end of the sub-step.
    pub speed: f64,
    /// m travelled during the sub-step (the exact integral of the piecewise-linear speed).
    pub distance: f64,
    /// m/s², the acceleration applied while moving.
    pub accel: f64,
}

impl Vehicle {
    /// Integrates `m dv/dt = F_trac - F_road(v0) - F_brake` over `dt` with the forces held (explicit Euler).
    /// The speed never goes negative: a vehicle that would reverse stops inside the sub-step (brakes and static
    /// friction then hold it), and a vehicle at rest stays at rest unless the traction exceeds the road load.
    /// `friction_brake` is the magnitude of the friction-brake force \[N\].
    #[inline]
    pub fn advance(
        &self,
        v0: f64,
        traction: f64,
        friction_brake: f64,
        load: &RoadLoad,
        dt: f64,
    ) -> Motion {
        let net = traction - load.total() - friction_brake;
        let a = net * self.inv_mass;
        if v0 <= 0.0 && a <= 0.0 {
            return Motion {
                speed: 0.0,
                distance: 0.0,
                accel: 0.0,
            };
        }
        let v1 = v0 + a * dt;
        if v1 >= 0.0 {
            Motion {
                speed: v1,
                distance: 0.5 * (v0 + v1) * dt,
                accel: a,
            }
        } else {
            // Stops after t_s = -v0/a: distance v0 * t_s / 2.
            Motion {
                speed: 0.0,
                distance: -0.5 * v0 * v0 / a,
                accel: a,
            }
        }
    }
}

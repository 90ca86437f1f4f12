//! Backward-looking view of a drive cycle: per step `[t_k, t_{k+1}]` the speed follows the cycle exactly (linear
//! between samples), and the wheels must deliver the force that does it.
//!
//! Per step (`dt = t_{k+1} - t_k`, `v0`, `v1` the cycle speeds):
//! - `v_mean = (v0 + v1) / 2` is the speed at which the powertrain is evaluated (quasi-static over the step);
//! - `accel = (v1 - v0) / dt`;
//! - wheel force `F = m * accel + F_aero + F_roll + F_grade` with the aerodynamic force at the time-mean of `v²`
//!   over the linear speed profile, `(v0² + v0 v1 + v1²) / 3` (its work over the step is then exact to first order);
//!   `F = 0` at standstill (`v0 = v1 = 0`: brakes hold the car, as in the plant);
//! - gear: the plant's shift logic ([`Powertrain::select_gear`]) applied to `v_mean` and the torque demand that
//!   gives `F` (0 if braking) in the gear engaged at the step's start, step after step, from 1st gear (the gear is
//!   not a control: the plant shifts by its own logic and the supervisor has no gear input);
//! - traction (`F > 0`): driver demand at the transmission input `T_dmd = F * r_w / (r_gear * r_fd * eta_trans)`,
//!   the torque that gives `F` under the wheel-consistent split whatever the EM does;
//! - braking (`F < 0`): accelerator 0, brake pedal `theta = T_EM(F) / T_EM,min` (the plant's eq. 20: the brake
//!   request `theta * T_EM,min` at the EM shaft gives exactly `F` at the wheels); the EM regenerates within its
//!   limits, friction takes the rest (the plant's [`Powertrain::evaluate`]). A pedal above 1 (more than 0.5 g) is
//!   clamped and the step is marked not followable.

use hevsim_powertrain::cycle::DriveCycle;
use hevsim_powertrain::powertrain::Powertrain;

/// What the powertrain has to do over a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepKind {
    /// At rest over the whole step: nothing to decide.
    Standstill,
    /// The wheels need a force >= 0 (accelerating, cruising or coasting with the road load).
    Traction,
    /// The wheels need a negative force: brake pedal, regeneration within the EM/battery limits, friction brakes.
    Braking,
}

/// One step of the cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// s, start of the step.
    pub t: f64,
    /// s.
    pub dt: f64,
    /// m/s at the start and end of the step (cycle samples).
    pub v0: f64,
    pub v1: f64,
    /// m/s, evaluation speed.
    pub v_mean: f64,
    /// m/s².
    pub accel: f64,
    /// m, `v_mean * dt`.
    pub distance: f64,
    /// N, force the wheels must deliver (powertrain plus brakes).
    pub wheel_force: f64,
    /// 1-based gear (the plant's shift logic).
    pub gear: u8,
    /// N.m at the transmission input (0 unless traction).
    pub torque_demand: f64,
    /// Brake pedal in [0, 1] (0 unless braking).
    pub brake: f64,
    pub kind: StepKind,
    /// The brake pedal did not have to be clamped (traction steps: decided by the powertrain's limits later).
    pub brake_followable: bool,
}

/// A cycle as steps.
#[derive(Clone, Debug, PartialEq)]
pub struct CycleSteps {
    pub name: String,
    pub steps: Vec<Step>,
    /// s, the cycle's sample times (`steps.len() + 1`).
    pub time_s: Vec<f64>,
}

impl CycleSteps {
    pub fn new(pt: &Powertrain, cycle: &DriveCycle) -> CycleSteps {
        let veh = &pt.vehicle;
        let mut gear = 1u8;
        let mut steps = Vec::with_capacity(cycle.len().saturating_sub(1));
        for k in 0..cycle.len().saturating_sub(1) {
            let (t0, t1) = (cycle.time_s[k], cycle.time_s[k + 1]);
            let (v0, v1) = (cycle.speed_mps[k], cycle.speed_mps[k + 1]);
            let dt = t1 - t0;
            let v_mean = 0.5 * (v0 + v1);
            let accel = (v1 - v0) / dt;
            let wheel_force = if v_mean > 0.0 {
                let v2 = (v0 * v0 + v0 * v1 + v1 * v1) / 3.0;
                veh.mass * accel + veh.aero_coeff * v2 + veh.rolling_force + veh.grade_force
            } else {
                0.0
            };
            // The demand the trace implies in the gear engaged at the step's start, as the plant's driver asks it.
            let implied = pt
                .gearbox
                .torque_for_wheel_force(wheel_force.max(0.0), gear);
            gear = pt.select_gear(v_mean, gear, implied);
            let mut step = Step {
                t: t0,
                dt,
                v0,
                v1,
                v_mean,
                accel,
                distance: v_mean * dt,
                wheel_force,
                gear,
                torque_demand: 0.0,
                brake: 0.0,
                kind: StepKind::Standstill,
                brake_followable: true,
            };
            if v_mean > 0.0 {
                let f = wheel_force;
                if f >= 0.0 {
                    step.kind = StepKind::Traction;
                    step.torque_demand = pt.gearbox.torque_for_wheel_force(f, gear);
                } else {
                    step.kind = StepKind::Braking;
                    let t_req = pt.em.torque_for_wheel_force(f);
                    let pedal = t_req / pt.em.torque_min_rated;
                    step.brake_followable = pedal <= 1.0;
                    step.brake = pedal.clamp(0.0, 1.0);
                }
            }
            steps.push(step);
        }
        CycleSteps {
            name: cycle.name.clone(),
            steps,
            time_s: cycle.time_s.clone(),
        }
    }

    pub fn len(&self) -> usize {
        self.steps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// m, sum of the steps' distances (= the cycle's trapezoidal distance).
    pub fn distance(&self) -> f64 {
        self.steps.iter().map(|s| s.distance).sum()
    }

    /// The first `n` steps as a cycle of their own (for tests and quick looks).
    pub fn truncated(&self, n: usize) -> CycleSteps {
        let n = n.min(self.steps.len());
        CycleSteps {
            name: format!("{}[0..{n}]", self.name),
            steps: self.steps[..n].to_vec(),
            time_s: self.time_s[..=n].to_vec(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hevsim_powertrain::{Maps, PlantParams};

    #[test]
    fn forces_demands_and_pedals() {
        let pt = Powertrain::new(PlantParams::default(), Maps::embedded_arc());
        let cyc =
            DriveCycle::from_csv_str("t", "time_s,speed_mps\n0,0\n1,0\n2,2\n3,4\n4,4\n5,1\n6,0\n")
                .unwrap();
        let s = CycleSteps::new(&pt, &cyc);
        assert_eq!(s.len(), 6);
        assert_eq!(s.steps[0].kind, StepKind::Standstill);
        assert_eq!(s.steps[0].wheel_force, 0.0);
        // Step 1: 0 -> 2 m/s, a = 2: F = 1636 * 2 + 0.396 * 4/3 + 0.009 * 1636 * 9.81
        let st = s.steps[1];
        let f = 1636.0 * 2.0 + 0.5 * 1.2 * 0.3 * 2.2 * (4.0 / 3.0) + 0.009 * 1636.0 * 9.81;
        assert!((st.wheel_force - f).abs() < 1e-9, "{}", st.wheel_force);
        assert_eq!(st.kind, StepKind::Traction);
        assert_eq!(st.gear, 1);
        // The demand gives the force back through the gearbox.
        assert!((pt.gearbox.wheel_force(st.torque_demand, 1) - f).abs() < 1e-9);
        // Step 4: 4 -> 1 m/s in 1 s: braking; the brake request at the EM gives F.
        let st = s.steps[4];
        assert_eq!(st.kind, StepKind::Braking);
        assert!(st.brake > 0.0 && st.brake <= 1.0 && st.brake_followable);
        assert!(
            (pt.em.wheel_force(st.brake * pt.em.torque_min_rated) - st.wheel_force).abs() < 1e-9
        );
        assert!((s.distance() - cyc.distance()).abs() < 1e-12);
    }
}

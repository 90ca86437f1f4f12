//! N vehicles stepped in one call, for Gymnasium's vector API: the caller hands over N actions and one buffer per
//! result, and the loop over the vehicles runs without touching Python (the bindings release the GIL around it).
//!
//! Autoreset follows Gymnasium's default (`AutoresetMode.NEXT_STEP`): the step that ends a vehicle's episode
//! returns its final observation; that vehicle's next step ignores its action, resets it and returns the first
//! observation of the new episode with reward 0 and neither flag set.

use crate::vehicle::{EpisodeInfo, Vehicle};

pub struct VehicleBatch {
    vehicles: Vec<Vehicle>,
    /// The vehicle ended its episode at the last step and resets at the next.
    pending_reset: Vec<bool>,
    /// The initial SOC an autoreset starts from, per vehicle (None: the parameters').
    reset_soc: Vec<Option<f64>>,
}

/// Where a batch step writes its results: `obs` has `n * features` values, the others `n`.
pub struct BatchOut<'a> {
    pub obs: &'a mut [f64],
    pub rewards: &'a mut [f64],
    pub terminated: &'a mut [bool],
    /// Whether this step reset the vehicle (its action was ignored).
    pub reset: &'a mut [bool],
}

impl VehicleBatch {
    pub fn new(vehicles: Vec<Vehicle>) -> Result<VehicleBatch, String> {
        if vehicles.is_empty() {
            return Err("num_envs: 0, a vector environment needs at least one vehicle".into());
        }
        let n = vehicles.len();
        Ok(VehicleBatch {
            vehicles,
            pending_reset: vec![false; n],
            reset_soc: vec![None; n],
        })
    }

    pub fn len(&self) -> usize {
        self.vehicles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vehicles.is_empty()
    }

    pub fn features(&self) -> usize {
        self.vehicles[0].spec().features.len()
    }

    pub fn vehicle(&self, i: usize) -> &Vehicle {
        &self.vehicles[i]
    }

    /// Resets every vehicle, vehicle `i` to `soc[i]` (None: the parameters'); later autoresets use the same SOC.
    pub fn reset(&mut self, soc: &[Option<f64>], obs: &mut [f64]) -> Result<(), String> {
        if soc.len() != self.len() {
            return Err(format!(
                "{} initial SOCs for {} vehicles",
                soc.len(),
                self.len()
            ));
        }
        let m = self.features();
        for (i, v) in self.vehicles.iter_mut().enumerate() {
            v.reset(soc[i])?;
            v.observe(&mut obs[i * m..(i + 1) * m]);
        }
        self.reset_soc.copy_from_slice(soc);
        self.pending_reset.fill(false);
        Ok(())
    }

    /// The initial SOC of vehicle `i`'s next autoreset (None: the parameters'); checked when the reset happens.
    pub fn set_reset_soc(&mut self, i: usize, soc: Option<f64>) -> Result<(), String> {
        let n = self.len();
        let slot = self
            .reset_soc
            .get_mut(i)
            .ok_or_else(|| format!("vehicle {i} of {n}"))?;
        *slot = soc;
        Ok(())
    }

    /// Ends vehicle `i`'s episode where it is (a time limit truncated it): its next step resets it, ignoring its
    /// action, as after the end of the cycle.
    pub fn end_episode(&mut self, i: usize) -> Result<(), String> {
        let n = self.len();
        let slot = self
            .pending_reset
            .get_mut(i)
            .ok_or_else(|| format!("vehicle {i} of {n}"))?;
        *slot = true;
        Ok(())
    }

    /// One step of every vehicle. A bad action stops the step at that vehicle (the ones before it have stepped);
    /// the error names the vehicle.
    pub fn step(&mut self, actions: &[f64], out: BatchOut<'_>) -> Result<(), String> {
        let n = self.len();
        let m = self.features();
        if actions.len() != n
            || out.obs.len() != n * m
            || out.rewards.len() != n
            || out.terminated.len() != n
            || out.reset.len() != n
        {
            return Err(format!(
                "{} actions for {n} vehicles (the result buffers must hold {n} vehicles)",
                actions.len()
            ));
        }
        for (i, (v, &action)) in self.vehicles.iter_mut().zip(actions).enumerate() {
            if self.pending_reset[i] {
                v.reset(self.reset_soc[i])?;
                self.pending_reset[i] = false;
                out.rewards[i] = 0.0;
                out.terminated[i] = false;
                out.reset[i] = true;
            } else {
                let s = v.step(action).map_err(|e| format!("vehicle {i}: {e}"))?;
                out.rewards[i] = s.reward;
                out.terminated[i] = s.terminated;
                out.reset[i] = false;
                self.pending_reset[i] = s.terminated;
            }
            v.observe(&mut out.obs[i * m..(i + 1) * m]);
        }
        Ok(())
    }

    /// The figures of vehicle `i`'s episode so far (at a step that terminated it: its whole episode).
    pub fn episode_info(&self, i: usize) -> EpisodeInfo {
        self.vehicles[i].episode_info()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::tests::spec;

    #[test]
    fn a_batch_is_its_vehicles_stepped_alone() {
        let n = 3;
        let m = crate::spaces::Feature::ALL.len();
        let mut batch = VehicleBatch::new(
            (0..n)
                .map(|_| Vehicle::new(spec("udds", "paper")).unwrap())
                .collect(),
        )
        .unwrap();
        let socs = [Some(0.55), None, Some(0.65)];
        let mut alone: Vec<Vehicle> = (0..n)
            .map(|i| {
                let mut v = Vehicle::new(spec("udds", "paper")).unwrap();
                v.reset(socs[i]).unwrap();
                v
            })
            .collect();
        let mut obs = vec![0.0; n * m];
        batch.reset(&socs, &mut obs).unwrap();
        let (mut rewards, mut term, mut reset) = (vec![0.0; n], vec![false; n], vec![false; n]);
        let steps = alone[0].steps();
        let mut single = vec![0.0; m];
        for k in 0..=steps {
            let actions: Vec<f64> = (0..n).map(|i| ((k * (i + 3)) % 20) as f64).collect();
            let out = BatchOut {
                obs: &mut obs,
                rewards: &mut rewards,
                terminated: &mut term,
                reset: &mut reset,
            };
            batch.step(&actions, out).unwrap();
            for (i, v) in alone.iter_mut().enumerate() {
                if k < steps {
                    let s = v.step(actions[i]).unwrap();
                    assert_eq!(
                        (rewards[i], term[i], reset[i]),
                        (s.reward, s.terminated, false)
                    );
                } else {
                    // the step after the end resets
                    assert!(reset[i] && !term[i] && rewards[i] == 0.0);
                    v.reset(socs[i]).unwrap();
                }
                v.observe(&mut single);
                assert_eq!(
                    &obs[i * m..(i + 1) * m],
                    &single[..],
                    "vehicle {i} step {k}"
                );
            }
        }
        let e = batch
            .step(
                &[0.0, 99.0, 0.0],
                BatchOut {
                    obs: &mut obs,
                    rewards: &mut rewards,
                    terminated: &mut term,
                    reset: &mut reset,
                },
            )
            .unwrap_err();
        assert!(e.starts_with("vehicle 1: action 99"), "{e}");
        // the next autoreset of vehicle 2 starts from the SOC set for it
        batch.reset(&[None; 3], &mut obs).unwrap();
        batch.set_reset_soc(2, Some(0.5)).unwrap();
        assert!(batch.set_reset_soc(3, None).is_err());
        for _ in 0..=steps {
            let out = BatchOut {
                obs: &mut obs,
                rewards: &mut rewards,
                terminated: &mut term,
                reset: &mut reset,
            };
            batch.step(&[0.0; 3], out).unwrap();
        }
        assert!(reset.iter().all(|&r| r));
        assert_eq!(batch.vehicle(2).outputs().soc, 0.5);
        assert_eq!(batch.vehicle(1).outputs().soc, 0.6);
        assert!(VehicleBatch::new(Vec::new()).is_err());
    }
}

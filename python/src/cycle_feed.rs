//! The drive cycle as the environment feeds it: sampled at the 1 s communication points, each step given the
//! reference at its start and the slope to the next point, as our master feeds a plant that interpolates its inputs
//! (the HevPlant FMU does). The cycle's tail shorter than one step is not driven, as in the master.

use std::path::Path;

use hevsim_powertrain::cycle::{DriveCycle, BUILTIN_CYCLES};

/// One supervisory step \[s\]: the paper's controller decides once per second, and its reward (eq. 28) has dt = 1 s.
pub const STEP_S: f64 = 1.0;

/// A built-in cycle by name (udds, hwfet, wltc, wltc_class3b) or a `time_s,speed_mps` CSV file.
pub fn load_cycle(spec: &str) -> Result<DriveCycle, String> {
    if BUILTIN_CYCLES.contains(&spec) {
        return DriveCycle::builtin(spec).map_err(|e| e.to_string());
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(format!(
            "drive cycle {spec:?}: not a built-in cycle ({}) and no such file",
            BUILTIN_CYCLES.join(", ")
        ));
    }
    DriveCycle::from_csv_path(path).map_err(|e| e.to_string())
}

/// The reference at every communication point `t_k = t0 + k h`, `k = 0..=steps`.
#[derive(Clone, Debug)]
pub struct Feed {
    pub cycle: DriveCycle,
    pub t0: f64,
    pub h: f64,
    pub steps: usize,
    /// `v(t_k)` \[m/s\].
    pub at_point: Vec<f64>,
    /// `(v(t_{k+1}) - v(t_k)) / h` \[m/s2\].
    pub slope: Vec<f64>,
}

impl Feed {
    pub fn new(cycle: DriveCycle) -> Result<Feed, String> {
        let h = STEP_S;
        let t0 = cycle.start_time();
        let steps = ((cycle.duration() / h) + 1e-9).floor() as usize;
        if steps == 0 {
            return Err(format!(
                "drive cycle {}: it lasts {} s, less than one step of {h} s",
                cycle.name,
                cycle.duration()
            ));
        }
        let at_point: Vec<f64> = (0..=steps)
            .map(|k| cycle.speed_at(t0 + k as f64 * h))
            .collect();
        let slope = at_point.windows(2).map(|w| (w[1] - w[0]) / h).collect();
        Ok(Feed {
            cycle,
            t0,
            h,
            steps,
            at_point,
            slope,
        })
    }

    #[inline]
    pub fn time(&self, k: usize) -> f64 {
        self.t0 + k as f64 * self.h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feed_of_a_short_cycle() {
        let c = DriveCycle::from_csv_str("t", "time_s,speed_mps\n0,0\n1,1\n2,3\n2.5,3\n").unwrap();
        let f = Feed::new(c).unwrap();
        assert_eq!(f.steps, 2);
        assert_eq!(f.at_point, vec![0.0, 1.0, 3.0]);
        assert_eq!(f.slope, vec![1.0, 2.0]);
    }

    #[test]
    fn unknown_cycle_is_named() {
        let e = load_cycle("nonexistent_cycle").unwrap_err();
        assert!(
            e.contains("\"nonexistent_cycle\"") && e.contains("udds"),
            "{e}"
        );
        assert_eq!(Feed::new(load_cycle("udds").unwrap()).unwrap().steps, 1369);
    }
}

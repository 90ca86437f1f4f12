//! Deterministic dynamic programming over a drive cycle: the fuel-optimal EM torque sequence with perfect knowledge
//! of the cycle, on the quasi-static model of [`crate::qss`] (the same `Powertrain`: maps, limits, split).
//!
//! # Problem
//!
//! - Steps: [`CycleSteps`] (speed followed exactly; wheel force, gear from the plant's shift logic, demand or brake
//!   pedal per step). The gear is not a control (the plant FMU shifts by its own schedule and has no gear input, so
//!   a DP choosing gears would bound another vehicle and could not be replayed).
//! - State: SOC on a uniform grid of `soc_points` nodes over `[soc_min, soc_max]` (default the plant's window
//!   0.3..0.9, 2001 nodes: 0.0003 apart); the cost-to-go is interpolated linearly between nodes.
//! - Control on traction steps: the supervisor's EM torque. The full action set ([`ActionSet::Grid`], step 1 N.m) is
//!   every multiple of 1 N.m with which the powertrain delivers the step's wheel force exactly: within the EM's
//!   peak-torque envelope at that speed, engine torque in `[0, T_ice,max(w)]`, plus the one torque at which the EM
//!   covers the whole demand and the engine is off ("exact electric": not on a 1 N.m grid in general, and without it
//!   electric driving would always cost idle fuel for a remainder below 1 N.m). Torques beyond it would overshoot
//!   the cycle. Its range contains every torque of the ECMS grid (-100..250 N.m) that the EM can give and that meets the demand. The battery
//!   power window at each SOC node (current limit, SOC window over the step) removes actions node by node, exactly
//!   as [`Powertrain::evaluate`] would flag them limited. [`ActionSet::List`] restricts the torques to a list (e.g.
//!   the paper's 20 actions).
//! - Braking steps: no control. The supervisor command is 0 N.m and the plant's regenerative braking applies (the
//!   brake request goes to the EM within its torque and battery limits, friction brakes take the rest, fade below
//!   1 m/s), evaluated by the same [`Powertrain::evaluate`] at every SOC node. Replaying 0 N.m in the plant gives the
//!   plant's own braking. Standstill steps: nothing happens.
//! - Cost: engine fuel over the step \[g\]. SOC dynamics: battery power -> Rint current at the node's OCV and
//!   resistance -> `dSOC = -I dt / Q` (the functions of the battery model).
//! - Terminal cost: `J_N(s) = C(s) + penalty * max(|s - soc_init| - tol, 0)`: the terminal window
//!   `|SOC_N - SOC_0| <= tol` (`soc_final_tol`, default 0.005) as a steep linear penalty (1e5 g per unit SOC, i.e.
//!   1 kg per 1 % of SOC, about 70 times the fuel value of that charge: the window is never left if it can be
//!   reached, and the linear interpolation stays meaningful at its edges), plus `C(s)`, the SOC correction of
//!   [`crate::economy`] for ending at `s` (`NEC(soc_init -> s) / (eta_eq LHV)`; on by default, `terminal_soc_credit`).
//!   With `C` the DP minimises exactly the SOC-corrected fuel on which strategies are ranked, over all trajectories
//!   ending in the window; without it, raw fuel (it then ends near the bottom of the window).
//!
//! # Algorithm
//!
//! Backward pass: per step, the candidates' fuel and battery power are computed once (they do not depend on SOC
//! unless a battery limit binds) and sorted by power; per SOC node, the battery window selects a contiguous range
//! of them. The next SOC of each candidate comes from the Rint current (the battery model's formula) computed
//! exactly on a SOC sub-grid (the battery table's breakpoints, 0.005 apart, where OCV and R are linear in between)
//! and interpolated linearly to the nodes ([`DeltaSoc::Subgrid`]; [`DeltaSoc::Exact`] computes it at every node).
//! The sub-grid gives the same solution (DP value and corrected fuel within 1e-6 g, tested) for less work than the
//! exact current at every node (docs/benchmarks.md has the timing). Then the cost-to-go is interpolated and the
//! minimum kept. Nodes are split between threads (std scoped threads, one split per step). Forward pass: from
//! `soc_init`, at each step every candidate is evaluated by [`crate::qss::apply`] at the exact SOC, and the one
//! minimising fuel + interpolated cost-to-go is applied. The reported fuel and SOC trajectory are those of this
//! forward pass on the exact model, so they are reproduced bit for bit by [`crate::qss::run_schedule`] with
//! [`DpSolution::em_torque_schedule`].
//!
//! # Accuracy and cost
//!
//! The default of 2001 SOC points is the resolution at which the DP's own discretisation error is well below the
//! gap between the optimum and a constant-factor ECMS tuned per cycle (which Pontryagin's principle puts close to
//! the optimum when the SOC limits do not bind); at 1001 points it is of that order on short cycles. The corrected
//! fuel against the number of points (`cargo run --release --example accuracy`) is in docs/benchmarks.md.
//! Its solve time is in docs/benchmarks.md (`cargo bench -p hevsim-optimal --bench dp`).

use std::path::Path;
use std::time::Instant;

use hevsim_powertrain::cycle::DriveCycle;
use hevsim_powertrain::powertrain::Powertrain;
use serde::{Deserialize, Serialize};

use crate::economy::{FuelEconomy, DEFAULT_EQUIVALENCE_EFFICIENCY};
use crate::qss::{self, QssRun};
use crate::steps::{CycleSteps, Step, StepKind};

/// Which EM torques the DP may choose on traction steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ActionSet {
    /// Every multiple of `step_nm` in the feasible range at that step (the full action set with 1 N.m).
    Grid { step_nm: f64 },
    /// These torques only (those with which the cycle is followed exactly).
    List(Vec<f64>),
}

/// How the backward pass gets the SOC change of a candidate at a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DeltaSoc {
    /// Rint current with the node's own OCV and resistance at every (node, candidate): a square root and a
    /// division each.
    Exact,
    /// Computed exactly on a sub-grid (the battery table's SOC breakpoints, <= 0.01 apart: 121 points for
    /// 0.3..0.9) and interpolated linearly to the nodes. OCV and R are linear in SOC between breakpoints, so the
    /// error is the curvature of the current in (OCV, R) over one cell: about 1e-7 of the SOC change, 1e-10 in SOC
    /// per step (the node spacing is 6e-4).
    Subgrid,
}

/// DP settings; `Default` is the full problem of the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DpOptions {
    /// SOC grid nodes (>= 2). Default 2001 (0.0003 apart over 0.3..0.9; see the module documentation for the
    /// accuracy against finer grids).
    pub soc_points: usize,
    /// Grid range; `None`: the plant's `soc_min` / `soc_max`.
    pub soc_grid_min: Option<f64>,
    pub soc_grid_max: Option<f64>,
    /// Initial SOC; `None`: the plant's `soc_init`.
    pub soc_init: Option<f64>,
    /// Centre of the terminal window; `None`: the initial SOC (charge-sustaining).
    pub soc_final_target: Option<f64>,
    /// Terminal window `|SOC_N - target| <= tol`. Default 0.005.
    pub soc_final_tol: f64,
    /// g per unit SOC outside the terminal window. Default 1e5.
    pub terminal_penalty_g_per_soc: f64,
    /// Add the SOC correction for the final SOC to the terminal cost (minimise corrected fuel). Default true.
    pub terminal_soc_credit: bool,
    pub actions: ActionSet,
    /// Add the torque at which the EM alone covers the demand (engine off). Default true.
    pub exact_electric: bool,
    /// Worker threads for the backward pass; 0: all available cores.
    pub threads: usize,
    /// SOC change in the backward pass. Default [`DeltaSoc::Subgrid`].
    pub delta_soc: DeltaSoc,
    /// For the economy of the result. Default [`DEFAULT_EQUIVALENCE_EFFICIENCY`].
    pub equivalence_efficiency: f64,
}

impl Default for DpOptions {
    fn default() -> Self {
        DpOptions {
            soc_points: 2001,
            soc_grid_min: None,
            soc_grid_max: None,
            soc_init: None,
            soc_final_target: None,
            soc_final_tol: 0.005,
            terminal_penalty_g_per_soc: 1e5,
            terminal_soc_credit: true,
            actions: ActionSet::Grid { step_nm: 1.0 },
            exact_electric: true,
            threads: 0,
            delta_soc: DeltaSoc::Subgrid,
            equivalence_efficiency: DEFAULT_EQUIVALENCE_EFFICIENCY,
        }
    }
}

/// Options the DP cannot run with.
#[derive(Clone, Debug, PartialEq)]
pub struct DpError(pub String);

impl std::fmt::Display for DpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "dynamic programming: {}", self.0)
    }
}

impl std::error::Error for DpError {}

/// The optimal control of a cycle and its result on the quasi-static model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DpSolution {
    pub cycle: String,
    /// s, `steps + 1` sample times.
    pub time_s: Vec<f64>,
    /// SOC at each sample time (forward pass, exact model).
    pub soc: Vec<f64>,
    /// N.m, the supervisor's EM command per step (0 on braking and standstill steps).
    pub em_torque_nm: Vec<f64>,
    /// N.m, EM torque produced per step (regenerative braking included).
    pub em_torque_total_nm: Vec<f64>,
    /// N.m, engine torque per step (0: the engine is off): the DP's engine decisions, which a replay under
    /// `Arbitration::Hold` gives the plant.
    pub engine_torque_nm: Vec<f64>,
    pub gear: Vec<u8>,
    /// g per step.
    pub fuel_g_step: Vec<f64>,
    /// g, fuel of the forward pass.
    pub fuel_g: f64,
    /// g, the DP's own value `J_0(soc_init)` (interpolated; includes the terminal cost: with `terminal_soc_credit`,
    /// an estimate of the corrected fuel).
    pub value_g: f64,
    pub soc_init: f64,
    pub soc_final: f64,
    pub distance_m: f64,
    pub economy: FuelEconomy,
    /// g per unit SOC: `-dJ_0/dSOC` at `soc_init` (central difference over +/- 0.01): the fuel value of initial
    /// charge under the optimal policy (the terminal target stays at `soc_init`).
    pub marginal_fuel_g_per_soc: f64,
    /// The same as an efficiency from fuel to stored chemical energy: `Q Uoc(soc_init) / (marginal * LHV)`.
    pub marginal_efficiency: f64,
    /// Steps on which the cycle could not be followed exactly (beyond the powertrain's capability).
    pub unmet_steps: usize,
    pub soc_points: usize,
    /// Candidate evaluations (node x action) of the backward pass.
    pub evaluations: u64,
    /// s: precomputation (candidates, their fuel and power, braking steps at every node), backward pass
    /// (precomputation included), forward pass, total.
    pub precompute_time_s: f64,
    pub backward_time_s: f64,
    pub forward_time_s: f64,
    pub solve_time_s: f64,
    pub threads: usize,
    pub options: DpOptions,
}

/// The scalar part of [`DpSolution`] (dp_summary.json).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DpSummary {
    pub cycle: String,
    pub fuel_g: f64,
    pub value_g: f64,
    pub soc_init: f64,
    pub soc_final: f64,
    pub distance_m: f64,
    pub economy: FuelEconomy,
    pub marginal_fuel_g_per_soc: f64,
    pub marginal_efficiency: f64,
    pub unmet_steps: usize,
    pub soc_points: usize,
    pub evaluations: u64,
    pub precompute_time_s: f64,
    pub backward_time_s: f64,
    pub forward_time_s: f64,
    pub solve_time_s: f64,
    pub threads: usize,
    pub options: DpOptions,
}

impl DpSolution {
    /// The supervisor's EM command \[N.m\] for each 1 s step `[t_k, t_k+1]`, to feed a plant that holds the EM
    /// command over the step (`arbitration = follow`). In a forward plant the driver's demand is not the cycle's
    /// exact demand, so there the engine takes up the difference; a plant that holds the engine instead
    /// (`arbitration = hold`) is better given [`Self::engine_torque_nm`] (docs/validity.md, "The bound and the reference").
    pub fn em_torque_schedule(&self) -> Vec<f64> {
        self.em_torque_nm.clone()
    }

    pub fn summary(&self) -> DpSummary {
        DpSummary {
            cycle: self.cycle.clone(),
            fuel_g: self.fuel_g,
            value_g: self.value_g,
            soc_init: self.soc_init,
            soc_final: self.soc_final,
            distance_m: self.distance_m,
            economy: self.economy,
            marginal_fuel_g_per_soc: self.marginal_fuel_g_per_soc,
            marginal_efficiency: self.marginal_efficiency,
            unmet_steps: self.unmet_steps,
            soc_points: self.soc_points,
            evaluations: self.evaluations,
            precompute_time_s: self.precompute_time_s,
            backward_time_s: self.backward_time_s,
            forward_time_s: self.forward_time_s,
            solve_time_s: self.solve_time_s,
            threads: self.threads,
            options: self.options.clone(),
        }
    }

    /// Cost of the forward pass under the DP's own terminal cost: `fuel_g + J_N(soc_final)` \[g\].
    pub fn objective_g(&self, pt: &Powertrain) -> f64 {
        self.fuel_g + terminal_cost(pt, &self.options, self.soc_init, self.soc_final)
    }

    /// Writes `dir/dp_controls.csv` (`time_s,em_torque_nm,soc,gear,fuel_g_cum`: one row per sample time; the command
    /// and gear of a row apply over the step that starts there, the last row repeats the last gear with 0 N.m; SOC
    /// and cumulative fuel are at the row's time) and `dir/dp_summary.json` ([`DpSummary`]). Creates `dir`.
    pub fn write_csv(&self, dir: &Path) -> std::io::Result<()> {
        use std::fmt::Write as _;
        std::fs::create_dir_all(dir)?;
        let mut csv = String::with_capacity(48 * (self.time_s.len() + 1));
        csv.push_str("time_s,em_torque_nm,soc,gear,fuel_g_cum\n");
        let mut cum = 0.0;
        for (k, &t) in self.time_s.iter().enumerate() {
            let em = self.em_torque_nm.get(k).copied().unwrap_or(0.0);
            let gear = self.gear.get(k).or(self.gear.last()).copied().unwrap_or(1);
            let _ = writeln!(csv, "{t},{em},{},{gear},{cum}", self.soc[k]);
            cum += self.fuel_g_step.get(k).copied().unwrap_or(0.0);
        }
        std::fs::write(dir.join("dp_controls.csv"), csv)?;
        let json = serde_json::to_string_pretty(&self.summary())
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))?;
        std::fs::write(dir.join("dp_summary.json"), json + "\n")
    }

    /// The schedule replayed on the quasi-static model (equal to this solution's fuel and SOC).
    pub fn replay(&self, pt: &Powertrain, steps: &CycleSteps) -> QssRun {
        qss::run_schedule(pt, steps, self.soc_init, "dp", &self.em_torque_nm)
    }
}

/// The SOC grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Grid {
    pub lo: f64,
    pub h: f64,
    pub n: usize,
}

impl Grid {
    #[inline]
    pub fn soc(&self, i: usize) -> f64 {
        self.lo + self.h * i as f64
    }
    /// Linear interpolation of `j` (one value per node) at `soc`; +inf outside the grid.
    #[inline]
    pub fn interp(&self, j: &[f64], soc: f64) -> f64 {
        let x = (soc - self.lo) / self.h;
        interp_at(j, x, self.n)
    }
}

/// `j` at fractional node position `x`; +inf outside `[0, n-1]` (with a 1e-9 node margin for rounding).
#[inline]
fn interp_at(j: &[f64], x: f64, n: usize) -> f64 {
    let top = (n - 1) as f64;
    if !(x >= -1e-9 && x <= top + 1e-9) {
        return f64::INFINITY;
    }
    let x = x.clamp(0.0, top);
    let i = (x as usize).min(n - 2);
    let w = x - i as f64;
    let a = j[i];
    let b = j[i + 1];
    if w == 0.0 {
        a
    } else if w == 1.0 {
        b
    } else {
        a + w * (b - a)
    }
}

/// Battery quantities at each node for one step length.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct NodeBattery {
    pub dt: f64,
    pub ocv: Vec<f64>,
    pub ocv2: Vec<f64>,
    /// 4 R, discharging / charging.
    pub r4_dis: Vec<f64>,
    pub r4_chg: Vec<f64>,
    pub p_min: Vec<f64>,
    pub p_max: Vec<f64>,
    /// dt / (Q h): node positions moved per ampere.
    pub scale: f64,
    /// The SOC sub-grid for [`DeltaSoc::Subgrid`].
    pub sub: SubGrid,
}

/// SOC sub-grid on which the SOC change of every candidate is computed exactly, then interpolated to the nodes:
/// the battery table's own SOC breakpoints inside the grid range (OCV and R are linear between them, so the Rint
/// current is a smooth function of SOC inside each cell), the range ends, and extra points so that no cell is
/// wider than [`SUBGRID_MAX_CELL`].
#[derive(Clone, Debug, PartialEq, Default)]
pub(crate) struct SubGrid {
    pub ocv: Vec<f64>,
    pub ocv2: Vec<f64>,
    pub r4_dis: Vec<f64>,
    pub r4_chg: Vec<f64>,
    /// Per node: the sub-grid cell and the weight of its upper end.
    pub cell: Vec<u32>,
    pub w: Vec<f64>,
}

/// Widest SOC cell of the sub-grid (the shipped battery table has 0.005 between breakpoints).
pub const SUBGRID_MAX_CELL: f64 = 0.01;

impl SubGrid {
    fn new(pt: &Powertrain, grid: &Grid, dt: f64) -> SubGrid {
        let (lo, hi) = (grid.lo, grid.soc(grid.n - 1));
        let mut pts = vec![lo];
        for &x in pt.maps.battery.soc.points() {
            if x > lo && x < hi {
                pts.push(x);
            }
        }
        pts.push(hi);
        let mut fine = vec![lo];
        for w in pts.windows(2) {
            let m = ((w[1] - w[0]) / SUBGRID_MAX_CELL).ceil().max(1.0) as usize;
            for k in 1..=m {
                fine.push(if k == m {
                    w[1]
                } else {
                    w[0] + (w[1] - w[0]) * k as f64 / m as f64
                });
            }
        }
        let mut sg = SubGrid::default();
        for &x in &fine {
            let b = pt.battery.at_soc(&pt.maps, x, dt);
            sg.ocv.push(b.ocv);
            sg.ocv2.push(b.ocv * b.ocv);
            sg.r4_dis.push(4.0 * b.r_dis);
            sg.r4_chg.push(4.0 * b.r_chg);
        }
        let cells = fine.len() - 1;
        for i in 0..grid.n {
            let x = grid.soc(i);
            let c = (fine.partition_point(|&p| p <= x).max(1) - 1).min(cells - 1);
            sg.cell.push(c as u32);
            sg.w.push(((x - fine[c]) / (fine[c + 1] - fine[c])).clamp(0.0, 1.0));
        }
        sg
    }

    pub fn len(&self) -> usize {
        self.ocv.len()
    }
}

impl NodeBattery {
    pub fn new(pt: &Powertrain, grid: &Grid, dt: f64) -> NodeBattery {
        let n = grid.n;
        let mut nb = NodeBattery {
            dt,
            ocv: Vec::with_capacity(n),
            ocv2: Vec::with_capacity(n),
            r4_dis: Vec::with_capacity(n),
            r4_chg: Vec::with_capacity(n),
            p_min: Vec::with_capacity(n),
            p_max: Vec::with_capacity(n),
            scale: dt / (pt.battery.capacity * grid.h),
            sub: SubGrid::new(pt, grid, dt),
        };
        for i in 0..n {
            let b = pt.battery.at_soc(&pt.maps, grid.soc(i), dt);
            nb.ocv.push(b.ocv);
            nb.ocv2.push(b.ocv * b.ocv);
            nb.r4_dis.push(4.0 * b.r_dis);
            nb.r4_chg.push(4.0 * b.r_chg);
            nb.p_min.push(b.p_min);
            nb.p_max.push(b.p_max);
        }
        nb
    }
}

/// Rint current \[A\] for terminal power `p` (as [`hevsim_powertrain::battery::Battery::current`]).
#[inline(always)]
fn current(p2: f64, p: f64, ocv: f64, ocv2: f64, r4: f64) -> f64 {
    let disc = (ocv2 - r4 * p).max(0.0);
    p2 / (ocv + disc.sqrt())
}

/// One step of the DP.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Stage {
    /// Nothing happens: `J_k = J_{k+1}`.
    Idle,
    /// Candidates sorted by battery power; `n_neg` of them charge (power < 0). `nb` indexes the node batteries.
    Actions {
        torque: Vec<f64>,
        fuel_g: Vec<f64>,
        power_w: Vec<f64>,
        /// 2 * power (for the current formula).
        power2: Vec<f64>,
        n_neg: usize,
        nb: usize,
        /// The cycle can be followed with these candidates.
        followed: bool,
    },
    /// No decision; per node: fuel and next-node position offset (`x_next = i + dx[i]`, NaN = infeasible).
    Fixed { fuel_g: Vec<f64>, dx: Vec<f64> },
}

/// The DP's candidate EM torques \[N.m\] on a traction step (unsorted), and whether they follow the cycle exactly
/// (false: the step is beyond the powertrain, and the single candidate is the best effort). Battery limits are not
/// applied here (they depend on SOC).
pub fn candidate_torques(pt: &Powertrain, step: &Step, opts: &DpOptions) -> (Vec<f64>, bool) {
    let maps = &*pt.maps;
    let g = step.gear;
    let w_in = pt.transmission_input_speed(step.v_mean, g);
    let peak = pt.em.at_speed(maps, pt.em.speed(step.v_mean)).peak_torque;
    let t_max = pt.engine_max_torque(w_in);
    let t_ev = pt.em_torque_for_input_torque(g, step.torque_demand);
    // Nudged up so that the engine's remaining demand is <= 0 (off) despite rounding, still within the split's 1e-9
    // tolerance of meeting the demand.
    let t_ev = t_ev + 1e-10 + 1e-12 * t_ev.abs();
    let lo = pt
        .em_torque_for_input_torque(g, step.torque_demand - t_max)
        .max(-peak);
    let hi = t_ev.min(peak);
    let mut out = Vec::new();
    if lo > hi + 1e-9 {
        // Beyond EM + engine: the most assist the EM can give (the engine at full load), not followed.
        return (vec![peak.min(t_ev)], false);
    }
    match &opts.actions {
        ActionSet::Grid { step_nm } => {
            let k0 = (lo / step_nm - 1e-9).ceil() as i64;
            let k1 = (hi / step_nm + 1e-9).floor() as i64;
            out.extend(
                (k0..=k1)
                    .map(|k| k as f64 * step_nm)
                    .filter(|&t| t >= lo - 1e-9 && t <= hi),
            );
        }
        ActionSet::List(list) => {
            out.extend(list.iter().copied().filter(|&t| t >= lo - 1e-9 && t <= hi));
        }
    }
    if opts.exact_electric && t_ev <= peak && !out.contains(&t_ev) {
        out.push(t_ev);
    }
    if out.is_empty() {
        // A list with nothing inside the range: the listed torque nearest to it (the cycle is then not followed).
        if let ActionSet::List(list) = &opts.actions {
            let d = |t: f64| (lo - t).max(t - hi).max(0.0);
            if let Some(&t) = list.iter().min_by(|a, b| d(**a).total_cmp(&d(**b))) {
                return (vec![t], false);
            }
        }
        return (vec![0.0], false);
    }
    (out, true)
}

impl Stage {
    fn build(
        pt: &Powertrain,
        step: &Step,
        opts: &DpOptions,
        grid: &Grid,
        nb_index: usize,
    ) -> Stage {
        match step.kind {
            StepKind::Standstill => Stage::Idle,
            StepKind::Braking => {
                let mut fuel_g = Vec::with_capacity(grid.n);
                let mut dx = Vec::with_capacity(grid.n);
                for i in 0..grid.n {
                    let s = grid.soc(i);
                    let a = qss::apply(pt, step, 0.0, s);
                    fuel_g.push(a.fuel_g);
                    dx.push((a.soc_next - s) / grid.h);
                }
                Stage::Fixed { fuel_g, dx }
            }
            StepKind::Traction => {
                let (torques, followed) = candidate_torques(pt, step, opts);
                let maps = &*pt.maps;
                let g = step.gear;
                let w_in = pt.transmission_input_speed(step.v_mean, g);
                let ems = pt.em.at_speed(maps, pt.em.speed(step.v_mean));
                let mut c: Vec<(f64, f64, f64)> = torques
                    .iter()
                    .filter(|t| t.abs() <= ems.peak_torque)
                    .map(|&t| {
                        let t_ice = step.torque_demand - pt.input_torque_for_em_torque(g, t);
                        let fuel = pt.engine.operate(maps, w_in, t_ice).fuel_rate * step.dt;
                        let p = pt.em.power(maps, &ems, t);
                        (t, fuel, p)
                    })
                    .collect();
                c.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.abs().total_cmp(&b.0.abs())));
                Stage::Actions {
                    n_neg: c.partition_point(|x| x.2 < 0.0),
                    torque: c.iter().map(|x| x.0).collect(),
                    fuel_g: c.iter().map(|x| x.1).collect(),
                    power_w: c.iter().map(|x| x.2).collect(),
                    power2: c.iter().map(|x| 2.0 * x.2).collect(),
                    nb: nb_index,
                    followed,
                }
            }
        }
    }
}

/// Minimum over actions `[a0, a1)` of `fuel + J(x_i - I * scale)` at node `i` with resistance `r4` (4 R).
/// Branch-free: a next SOC outside the grid gives +inf through a select, the minimum is a `min`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn best_over(
    fuel: &[f64],
    power: &[f64],
    power2: &[f64],
    ocv: f64,
    ocv2: f64,
    r4: f64,
    xi: f64,
    scale: f64,
    jn: &[f64],
    top: f64,
) -> f64 {
    let mut best = f64::INFINITY;
    let nm2 = jn.len() - 2;
    let n = fuel.len().min(power.len()).min(power2.len());
    for a in 0..n {
        let x = xi - current(power2[a], power[a], ocv, ocv2, r4) * scale;
        let xc = x.clamp(0.0, top);
        let j = (xc as usize).min(nm2);
        let w = xc - j as f64;
        let (j0, j1) = (jn[j], jn[j + 1]);
        let v = fuel[a] + j0 + w * (j1 - j0);
        let v = if x >= 0.0 && x <= top {
            v
        } else {
            f64::INFINITY
        };
        best = best.min(v);
    }
    best
}

/// As [`best_over`], with the next-node offsets interpolated between two sub-grid rows: `dx = lo + w (hi - lo)`.
#[inline(always)]
fn best_over_sub(
    fuel: &[f64],
    lo: &[f64],
    hi: &[f64],
    w: f64,
    xi: f64,
    jn: &[f64],
    top: f64,
) -> f64 {
    let n = fuel.len().min(lo.len()).min(hi.len());
    let (fuel, lo, hi) = (&fuel[..n], &lo[..n], &hi[..n]);
    let nm2 = jn.len().max(2) - 2;
    let jn = &jn[..nm2 + 2];
    let topi = nm2 as i32;
    let mut best = f64::INFINITY;
    for a in 0..n {
        let x = xi + lo[a] + w * (hi[a] - lo[a]);
        let xc = x.clamp(0.0, top);
        let j = (xc as i32).min(topi) as usize;
        let f = xc - j as f64;
        let j0 = jn[j];
        let j1 = jn[j + 1];
        let v = fuel[a] + j0 + f * (j1 - j0);
        let v = if x >= 0.0 && x <= top {
            v
        } else {
            f64::INFINITY
        };
        best = best.min(v);
    }
    best
}

/// Fills `table` (sub-grid node major, `torque.len()` per row) with the next-node offset `-I dt / (Q h)` of every
/// candidate of an `Actions` stage at every sub-grid node.
fn subgrid_table(stage: &Stage, nbs: &[NodeBattery], table: &mut Vec<f64>) {
    table.clear();
    if let Stage::Actions {
        power_w,
        power2,
        nb,
        ..
    } = stage
    {
        let b = &nbs[*nb];
        let sg = &b.sub;
        for c in 0..sg.len() {
            for (&p, &p2) in power_w.iter().zip(power2) {
                let r4 = if p >= 0.0 { sg.r4_dis[c] } else { sg.r4_chg[c] };
                table.push(-current(p2, p, sg.ocv[c], sg.ocv2[c], r4) * b.scale);
            }
        }
    }
}

/// `J_k` on the nodes `[i0, i0 + out.len())` from `J_{k+1}` (`jn`); `table` is the stage's
/// [`subgrid_table`] (empty: exact SOC change at every node).
fn stage_values(
    stage: &Stage,
    nbs: &[NodeBattery],
    table: &[f64],
    jn: &[f64],
    i0: usize,
    out: &mut [f64],
) {
    let n = jn.len();
    let top = (n - 1) as f64;
    match stage {
        Stage::Idle => out.copy_from_slice(&jn[i0..i0 + out.len()]),
        Stage::Fixed { fuel_g, dx } => {
            for (o, i) in out.iter_mut().zip(i0..) {
                let d = dx[i];
                *o = if d.is_nan() {
                    f64::INFINITY
                } else {
                    fuel_g[i] + interp_at(jn, i as f64 + d, n)
                };
            }
        }
        Stage::Actions {
            fuel_g,
            power_w,
            power2,
            n_neg,
            nb,
            ..
        } => {
            let b = &nbs[*nb];
            let na = power_w.len();
            for (o, i) in out.iter_mut().zip(i0..) {
                let (pmin, pmax) = (b.p_min[i], b.p_max[i]);
                let a0 = power_w.partition_point(|&p| p < pmin);
                let a1 = power_w.partition_point(|&p| p <= pmax);
                let xi = i as f64;
                if !table.is_empty() {
                    let c = b.sub.cell[i] as usize;
                    let lo = &table[c * na..(c + 1) * na];
                    let hi = &table[(c + 1) * na..(c + 2) * na];
                    *o = if a0 < a1 {
                        best_over_sub(
                            &fuel_g[a0..a1],
                            &lo[a0..a1],
                            &hi[a0..a1],
                            b.sub.w[i],
                            xi,
                            jn,
                            top,
                        )
                    } else {
                        f64::INFINITY
                    };
                    continue;
                }
                let mid = (*n_neg).clamp(a0, a1.max(a0));
                let mut best = f64::INFINITY;
                if a0 < mid {
                    best = best.min(best_over(
                        &fuel_g[a0..mid],
                        &power_w[a0..mid],
                        &power2[a0..mid],
                        b.ocv[i],
                        b.ocv2[i],
                        b.r4_chg[i],
                        xi,
                        b.scale,
                        jn,
                        top,
                    ));
                }
                if mid < a1 {
                    best = best.min(best_over(
                        &fuel_g[mid..a1],
                        &power_w[mid..a1],
                        &power2[mid..a1],
                        b.ocv[i],
                        b.ocv2[i],
                        b.r4_dis[i],
                        xi,
                        b.scale,
                        jn,
                        top,
                    ));
                }
                *o = best;
            }
        }
    }
}

/// The backward pass over prepared stages: returns all cost-to-go tables, row k = `J_k` (`stages.len() + 1` rows
/// of `grid.n`), and the number of (node x action) evaluations.
pub(crate) fn backward(
    stages: &[Stage],
    nbs: &[NodeBattery],
    terminal: &[f64],
    threads: usize,
    mode: DeltaSoc,
) -> (Vec<f64>, u64) {
    let mut table = Vec::new();
    let n = terminal.len();
    let k_steps = stages.len();
    let mut j = vec![0.0; (k_steps + 1) * n];
    j[k_steps * n..].copy_from_slice(terminal);
    let mut evals = 0u64;
    for k in (0..k_steps).rev() {
        let (head, tail) = j.split_at_mut((k + 1) * n);
        let cur = &mut head[k * n..];
        let next = &tail[..n];
        let stage = &stages[k];
        let work = match stage {
            Stage::Actions { torque, .. } => torque.len() * n,
            _ => n,
        };
        evals += work as u64;
        if mode == DeltaSoc::Subgrid {
            subgrid_table(stage, nbs, &mut table);
        } else {
            table.clear();
        }
        let table = &table[..];
        if threads > 1 && work > 20_000 {
            let chunk = n.div_ceil(threads);
            std::thread::scope(|s| {
                let mut parts = cur.chunks_mut(chunk).enumerate();
                let first = parts.next();
                for (c, part) in parts {
                    s.spawn(move || stage_values(stage, nbs, table, next, c * chunk, part));
                }
                if let Some((_, part)) = first {
                    stage_values(stage, nbs, table, next, 0, part);
                }
            });
        } else {
            stage_values(stage, nbs, table, next, 0, cur);
        }
    }
    (j, evals)
}

/// The terminal cost `J_N` \[g\] of ending at `soc_final` from `soc_init` (module documentation).
pub fn terminal_cost(pt: &Powertrain, opts: &DpOptions, soc_init: f64, soc_final: f64) -> f64 {
    let target = opts.soc_final_target.unwrap_or(soc_init);
    let credit = if opts.terminal_soc_credit {
        FuelEconomy::from_soc(
            pt,
            0.0,
            0.0,
            soc_init,
            soc_final,
            opts.equivalence_efficiency,
        )
        .fuel_correction_g
    } else {
        0.0
    };
    credit
        + opts.terminal_penalty_g_per_soc
            * ((soc_final - target).abs() - opts.soc_final_tol).max(0.0)
}

/// Solves the DP for a cycle (see the module documentation).
pub fn solve(pt: &Powertrain, cycle: &DriveCycle, opts: &DpOptions) -> Result<DpSolution, DpError> {
    let steps = CycleSteps::new(pt, cycle);
    solve_steps(pt, &steps, opts)
}

/// [`solve`] on prepared steps.
pub fn solve_steps(
    pt: &Powertrain,
    steps: &CycleSteps,
    opts: &DpOptions,
) -> Result<DpSolution, DpError> {
    let t_start = Instant::now();
    let p = &pt.params;
    let lo = opts.soc_grid_min.unwrap_or(p.soc_min);
    let hi = opts.soc_grid_max.unwrap_or(p.soc_max);
    let soc0 = opts.soc_init.unwrap_or(p.soc_init);
    if opts.soc_points < 2 || opts.soc_points > 10_000_000 {
        return Err(DpError(format!(
            "soc_points = {} must be in 2..=10^7",
            opts.soc_points
        )));
    }
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(DpError(format!("SOC grid [{lo}, {hi}] is empty")));
    }
    if !(soc0 >= lo && soc0 <= hi) {
        return Err(DpError(format!(
            "initial SOC {soc0} is outside the SOC grid [{lo}, {hi}]"
        )));
    }
    if !(opts.soc_final_tol.is_finite() && opts.soc_final_tol >= 0.0) {
        return Err(DpError(format!(
            "soc_final_tol = {} must be finite and >= 0",
            opts.soc_final_tol
        )));
    }
    if !(opts.terminal_penalty_g_per_soc.is_finite() && opts.terminal_penalty_g_per_soc >= 0.0) {
        return Err(DpError(format!(
            "terminal_penalty_g_per_soc = {} must be finite and >= 0",
            opts.terminal_penalty_g_per_soc
        )));
    }
    if let ActionSet::Grid { step_nm } = opts.actions {
        if !(step_nm.is_finite() && step_nm >= 1e-3) {
            return Err(DpError(format!(
                "action grid step {step_nm} N.m must be >= 0.001"
            )));
        }
    }
    if steps.steps.iter().any(|s| s.dt.is_nan() || s.dt <= 0.0) {
        return Err(DpError("every step needs dt > 0".into()));
    }
    let grid = Grid {
        lo,
        h: (hi - lo) / (opts.soc_points - 1) as f64,
        n: opts.soc_points,
    };
    let threads = if opts.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.threads
    };

    // Node batteries per distinct step length.
    let mut nbs: Vec<NodeBattery> = Vec::new();
    let mut stages = Vec::with_capacity(steps.len());
    for step in &steps.steps {
        let idx = match nbs.iter().position(|b| b.dt == step.dt) {
            Some(i) => i,
            None => {
                nbs.push(NodeBattery::new(pt, &grid, step.dt));
                nbs.len() - 1
            }
        };
        stages.push(Stage::build(pt, step, opts, &grid, idx));
    }
    if !(opts.equivalence_efficiency.is_finite() && opts.equivalence_efficiency > 0.0) {
        return Err(DpError(format!(
            "equivalence_efficiency = {} must be > 0",
            opts.equivalence_efficiency
        )));
    }
    let target = opts.soc_final_target.unwrap_or(soc0);
    if !(target >= lo && target <= hi) {
        return Err(DpError(format!(
            "final SOC target {target} is outside the SOC grid [{lo}, {hi}]"
        )));
    }
    let terminal: Vec<f64> = (0..grid.n)
        .map(|i| terminal_cost(pt, opts, soc0, grid.soc(i)))
        .collect();
    let precompute_time_s = t_start.elapsed().as_secs_f64();
    let (j, evaluations) = backward(&stages, &nbs, &terminal, threads, opts.delta_soc);
    let backward_time_s = t_start.elapsed().as_secs_f64();

    // Forward pass on the exact model.
    let t_fwd = Instant::now();
    let n = grid.n;
    let row = |k: usize| &j[k * n..(k + 1) * n];
    let mut schedule = Vec::with_capacity(steps.len());
    let mut soc = soc0;
    for (k, (step, stage)) in steps.steps.iter().zip(&stages).enumerate() {
        let cmd = match stage {
            Stage::Actions { torque, .. } => {
                let jn = row(k + 1);
                let mut best: Option<(f64, f64)> = None; // (value, torque)
                let mut fallback: Option<(f64, f64)> = None; // (fuel, torque) among unlimited
                for &t in torque {
                    let a = qss::apply(pt, step, t, soc);
                    if a.op.em_limited {
                        continue;
                    }
                    if fallback.is_none_or(|f| a.fuel_g < f.0) {
                        fallback = Some((a.fuel_g, t));
                    }
                    let v = a.fuel_g + grid.interp(jn, a.soc_next);
                    let better = match best {
                        None => v.is_finite(),
                        Some((bv, bt)) => v < bv || (v == bv && t.abs() < bt.abs()),
                    };
                    if better {
                        best = Some((v, t));
                    }
                }
                best.or(fallback).map_or(0.0, |b| b.1)
            }
            _ => 0.0,
        };
        schedule.push(cmd);
        soc = qss::apply(pt, step, cmd, soc).soc_next;
    }
    let run = qss::run_schedule(pt, steps, soc0, "dp", &schedule);
    let forward_time_s = t_fwd.elapsed().as_secs_f64();

    let j0 = row(0);
    let value_g = grid.interp(j0, soc0);
    let d = 0.01_f64.min(soc0 - lo).min(hi - soc0);
    let marginal = if d > 0.0 {
        -(grid.interp(j0, soc0 + d) - grid.interp(j0, soc0 - d)) / (2.0 * d)
    } else {
        f64::NAN
    };
    let e_per_soc = pt.battery.capacity * pt.battery.cells_series * pt.maps.battery.eval(soc0).0;
    let marginal_efficiency = e_per_soc / (marginal * 1e-3 * p.fuel_lhv);
    let economy = FuelEconomy::from_soc(
        pt,
        run.fuel_g,
        run.distance_m,
        soc0,
        run.soc_final,
        opts.equivalence_efficiency,
    );
    let unmet_steps = stages
        .iter()
        .zip(&steps.steps)
        .filter(|(s, st)| {
            matches!(
                s,
                Stage::Actions {
                    followed: false,
                    ..
                }
            ) || !st.brake_followable
        })
        .count()
        .max(run.unmet_steps);
    Ok(DpSolution {
        cycle: steps.name.clone(),
        time_s: steps.time_s.clone(),
        soc: run.soc.clone(),
        em_torque_nm: schedule,
        em_torque_total_nm: run.em_torque.clone(),
        engine_torque_nm: run.engine_torque.clone(),
        gear: run.gear.clone(),
        fuel_g_step: run.fuel_g_step.clone(),
        fuel_g: run.fuel_g,
        value_g,
        soc_init: soc0,
        soc_final: run.soc_final,
        distance_m: run.distance_m,
        economy,
        marginal_fuel_g_per_soc: marginal,
        marginal_efficiency,
        unmet_steps,
        soc_points: grid.n,
        evaluations,
        precompute_time_s,
        backward_time_s,
        forward_time_s,
        solve_time_s: t_start.elapsed().as_secs_f64(),
        threads,
        options: opts.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic stages whose SOC moves land on grid nodes: OCV 1 V, R = 0, Q = 1 C, dt = 1 s, so an action of power
    /// P moves SOC by exactly -P (node spacing 0.05, powers multiples of 0.05). The DP value must equal the minimum
    /// over all action sequences (exhaustive enumeration with the same terminal cost).
    #[test]
    fn dp_equals_brute_force_when_moves_land_on_nodes() {
        let grid = Grid {
            lo: 0.3,
            h: 0.05,
            n: 13,
        }; // 0.30 .. 0.90
        let nb = NodeBattery {
            dt: 1.0,
            ocv: vec![1.0; 13],
            ocv2: vec![1.0; 13],
            r4_dis: vec![0.0; 13],
            r4_chg: vec![0.0; 13],
            p_min: vec![-1e9; 13],
            p_max: vec![1e9; 13],
            scale: 1.0 / grid.h,
            // Sub-grid 0.3, 0.6, 0.9: nodes 0..6 in cell 0, 6..12 in cell 1.
            sub: SubGrid {
                ocv: vec![1.0; 3],
                ocv2: vec![1.0; 3],
                r4_dis: vec![0.0; 3],
                r4_chg: vec![0.0; 3],
                cell: (0..13).map(|i| if i < 6 { 0 } else { 1 }).collect(),
                w: (0..13)
                    .map(|i| {
                        if i < 6 {
                            i as f64 / 6.0
                        } else {
                            (i - 6) as f64 / 6.0
                        }
                    })
                    .collect(),
            },
        };
        // 7 steps x 4 actions: (power [SOC units], fuel [g]); charging costs fuel, discharging saves it, with
        // step-dependent prices so the optimum is not trivial.
        let k_steps = 7;
        let mut stages = Vec::new();
        let mut tables = Vec::new();
        for k in 0..k_steps {
            let kf = k as f64;
            let mut acts: Vec<(f64, f64)> = vec![
                (-0.10, 30.0 + 7.0 * (kf * 1.3).sin()),
                (0.0, 20.0 + 3.0 * (kf * 0.7).cos()),
                (0.05, 14.0 + 4.0 * (kf * 2.1).sin()),
                (0.10, 9.0 + 6.0 * (kf * 0.4).cos()),
            ];
            acts.sort_by(|a, b| a.0.total_cmp(&b.0));
            tables.push(acts.clone());
            stages.push(Stage::Actions {
                torque: (0..acts.len()).map(|i| i as f64).collect(),
                fuel_g: acts.iter().map(|a| a.1).collect(),
                power_w: acts.iter().map(|a| a.0).collect(),
                power2: acts.iter().map(|a| 2.0 * a.0).collect(),
                n_neg: acts.iter().filter(|a| a.0 < 0.0).count(),
                nb: 0,
                followed: true,
            });
        }
        let soc0 = 0.6;
        let (tol, pen) = (0.05, 1000.0);
        let terminal_cost = |s: f64| pen * ((s - soc0).abs() - tol).max(0.0);
        let terminal: Vec<f64> = (0..grid.n).map(|i| terminal_cost(grid.soc(i))).collect();
        let (j, _) = backward(
            &stages,
            std::slice::from_ref(&nb),
            &terminal,
            1,
            DeltaSoc::Exact,
        );
        let (j2, _) = backward(&stages, &[nb], &terminal, 1, DeltaSoc::Subgrid);
        assert_eq!(j, j2, "constant OCV and R: the sub-grid is exact");
        let dp = grid.interp(&j[..grid.n], soc0);

        // Exhaustive: 4^7 = 16384 sequences, SOC exact (leaving [0.3, 0.9] is infeasible).
        let mut best = f64::INFINITY;
        for code in 0..4usize.pow(k_steps as u32) {
            let (mut c, mut s, mut ok) = (code, soc0, true);
            let mut fuel = 0.0;
            for t in &tables {
                let (p, f) = t[c % 4];
                c /= 4;
                s -= p;
                fuel += f;
                if !(0.3 - 1e-9..=0.9 + 1e-9).contains(&s) {
                    ok = false;
                }
            }
            if ok {
                best = best.min(fuel + terminal_cost(s));
            }
        }
        assert!((dp - best).abs() < 1e-9, "DP {dp} vs exhaustive {best}");
    }

    #[test]
    fn interpolation_and_bounds() {
        let j = [0.0, 10.0, 30.0];
        assert_eq!(interp_at(&j, 0.5, 3), 5.0);
        assert_eq!(interp_at(&j, 2.0, 3), 30.0);
        assert_eq!(interp_at(&j, 1.75, 3), 25.0);
        assert!(interp_at(&j, 2.1, 3).is_infinite());
        assert!(interp_at(&j, -0.1, 3).is_infinite());
        assert!(interp_at(&j, f64::NAN, 3).is_infinite());
    }
}

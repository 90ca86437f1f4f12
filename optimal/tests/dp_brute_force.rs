//! DP against an exhaustive search over every control sequence, on the real powertrain (maps, limits, Rint
//! battery) over a short synthetic cycle.
//!
//! Same discretisation on both sides: the candidate torques of each step are the DP's own
//! ([`dp::candidate_torques`]: those of a list of 7 torques that follow the cycle, plus the exact electric torque); both
//! evaluate sequences with [`qss::apply`] (exact SOC, no grid) and the same terminal cost ([`dp::terminal_cost`]).
//! The only approximation left in the DP is the linear interpolation of its cost-to-go between SOC nodes.
//!
//! To make the steps interact, the plant's SOC window is narrowed to [0.5988, 0.6035] around 0.6 and stored charge
//! is priced at half its calibrated value (equivalence efficiency 0.6), so that spending it pays: every step moves
//! SOC by 1e-4..1e-3, the battery's window limits (no discharge below soc_min, no charge above soc_max within the
//! step) cut actions after a few steps, and which are cut depends on the earlier choices: the DP has to place the
//! little charge there is where electric torque saves the most fuel. The terminal window is left open
//! (tolerance 1) and the terminal cost is the SOC correction.
//!
//! Tolerance: the DP grid spans the window with 1001 nodes (h = 6.5e-6). Between nodes the true cost-to-go is the
//! minimum of functions that are linear in SOC up to the OCV slope (the correction's curvature is
//! Q * 250 * dOCV/dSOC / (eta LHV) ~ 3e2 g per SOC², so h²/8 of it is ~1e-9 g) and kinked where an action becomes
//! infeasible; a kink of slope jump m costs at most m * h / 4 per interpolation, with m at most the fuel value of
//! charge (~1.5e3 g per SOC): 2.5e-3 g per step. So the DP's result may exceed the exhaustive minimum by at most
//! ~0.02 g over 7 steps, and can never be below it. Measured: 5.8e-4 g above (1.2e-4 relative): a near-tie, the
//! DP spends the same charge on the first three steps in another order.

use hevsim_optimal::{dp, qss, ActionSet, CycleSteps, DpOptions, StepKind};
use hevsim_powertrain::{DriveCycle, Maps, PlantParams, Powertrain};

#[test]
fn dp_matches_exhaustive_search_on_the_real_powertrain() {
    let params = PlantParams {
        soc_min: 0.5988,
        soc_max: 0.6035,
        soc_init: 0.6,
        ..PlantParams::default()
    };
    let pt = Powertrain::try_new(params, Maps::embedded_arc()).unwrap();
    // 8 samples, 7 steps: moderate acceleration, cruise, a braking step, acceleration again.
    let cycle = DriveCycle::from_csv_str(
        "synthetic",
        "time_s,speed_mps\n0,8\n1,8.8\n2,9.6\n3,10.2\n4,10.5\n5,9.7\n6,10.3\n7,11.1\n",
    )
    .unwrap();
    let steps = CycleSteps::new(&pt, &cycle);
    let opts = DpOptions {
        soc_points: 1001,
        soc_final_tol: 1.0,
        actions: ActionSet::List(vec![-60.0, -40.0, -20.0, 0.0, 20.0, 40.0, 60.0]),
        exact_electric: true,
        threads: 1,
        // Stored charge priced cheaply (half the calibrated value): the DP wants to spend it, the SOC window
        // limits how much, so it must choose the steps where electric torque saves the most fuel.
        equivalence_efficiency: 0.6,
        ..DpOptions::default()
    };

    // The candidate sets, as the DP sees them.
    let sets: Vec<Vec<f64>> = steps
        .steps
        .iter()
        .map(|s| match s.kind {
            StepKind::Traction => {
                let (c, followed) = dp::candidate_torques(&pt, s, &opts);
                assert!(followed, "step at t = {} must be followable", s.t);
                c
            }
            _ => vec![0.0],
        })
        .collect();
    assert_eq!(
        steps.steps[4].kind,
        StepKind::Braking,
        "the cycle has a braking step"
    );
    let n_seq: usize = sets.iter().map(|s| s.len()).product();
    assert!(
        n_seq > 5_000,
        "a non-trivial search: {n_seq} sequences, sets {sets:?}"
    );

    // Exhaustive search, depth first (prefixes shared), exact SOC.
    #[allow(clippy::too_many_arguments)]
    fn search(
        pt: &Powertrain,
        steps: &CycleSteps,
        sets: &[Vec<f64>],
        opts: &DpOptions,
        k: usize,
        soc: f64,
        fuel: f64,
        seq: &mut Vec<f64>,
        best: &mut (f64, Vec<f64>),
        feasible_leaves: &mut usize,
    ) {
        if k == steps.len() {
            *feasible_leaves += 1;
            let cost = fuel + dp::terminal_cost(pt, opts, 0.6, soc);
            if cost < best.0 {
                *best = (cost, seq.clone());
            }
            return;
        }
        for &t in &sets[k] {
            let a = qss::apply(pt, &steps.steps[k], t, soc);
            if a.op.em_limited {
                continue;
            }
            seq.push(t);
            search(
                pt,
                steps,
                sets,
                opts,
                k + 1,
                a.soc_next,
                fuel + a.fuel_g,
                seq,
                best,
                feasible_leaves,
            );
            seq.pop();
        }
    }
    let mut best = (f64::INFINITY, Vec::new());
    let mut leaves = 0;
    search(
        &pt,
        &steps,
        &sets,
        &opts,
        0,
        0.6,
        0.0,
        &mut Vec::new(),
        &mut best,
        &mut leaves,
    );
    assert!(
        leaves < n_seq,
        "the SOC window must cut some sequences ({leaves} of {n_seq} feasible)"
    );
    assert!(best.0.is_finite());
    let distinct: std::collections::BTreeSet<i64> =
        best.1.iter().map(|t| (t * 1e6) as i64).collect();
    assert!(
        distinct.len() >= 3,
        "a non-trivial optimum mixes several torques: {:?}",
        best.1
    );

    let sol = dp::solve_steps(&pt, &steps, &opts).unwrap();
    let dp_cost = sol.objective_g(&pt);
    eprintln!(
        "exhaustive: {leaves} feasible of {n_seq} sequences, min {:.9} g {:?}; DP {:.9} g {:?} (value {:.6})",
        best.0, best.1, dp_cost, sol.em_torque_nm, sol.value_g
    );
    assert!(
        dp_cost >= best.0 - 1e-9,
        "DP {dp_cost} below the exhaustive minimum {}",
        best.0
    );
    assert!(
        dp_cost <= best.0 + 0.02,
        "DP {dp_cost} vs exhaustive {} (sequence {:?} vs {:?})",
        best.0,
        sol.em_torque_nm,
        best.1
    );
    // The replay of the DP's schedule is the DP's result, bit for bit.
    let replay = qss::run_schedule(&pt, &steps, 0.6, "dp", &sol.em_torque_schedule());
    assert_eq!(replay.fuel_g, sol.fuel_g);
    assert_eq!(replay.soc_final, sol.soc_final);
}

//! Figures of one run from its `timeseries.csv`: engine and EM operating points over their efficiency maps, and
//! the run's speed, SOC, fuel and torques over time.

use std::path::Path;
use std::sync::Arc;

use hevsim_powertrain::maps::Maps;
use hevsim_powertrain::units::RAD_S_TO_RPM;

use crate::columns::Columns;
use crate::figure_list::FigureList;
use crate::figures::{operating_points, time_series, Panel};

/// The engine's and the EM's operating points of the run over their efficiency maps (`maps`, and `lhv` the fuel's
/// lower heating value \[J/kg\] for the engine's efficiency), with each machine's torque envelope.
pub fn operating_point_figures(
    ts: &Columns,
    maps: &Arc<Maps>,
    lhv: f64,
    slug: &str,
    label: &str,
    o: &mut FigureList,
) -> Result<(), String> {
    let (w, t) = (ts.get("engine_speed"), ts.get("engine_torque"));
    let points: Vec<(f64, f64)> = w
        .iter()
        .zip(&t)
        .filter(|(_, t)| **t > 0.0)
        .map(|(w, t)| (w * RAD_S_TO_RPM, *t))
        .collect();
    let m = maps.clone();
    let eff = move |rpm: f64, tq: f64| {
        if tq > m.engine_max_torque.eval(rpm) {
            return f64::NAN;
        }
        let fuel = m.engine_fuel.eval(rpm, tq);
        tq * rpm / RAD_S_TO_RPM / (fuel * 1e-3 * lhv)
    };
    let rpm: Vec<f64> = (0..=52).map(|i| 800.0 + 100.0 * i as f64).collect();
    let envelope: Vec<(f64, f64)> = rpm
        .iter()
        .map(|&r| (r, maps.engine_max_torque.eval(r)))
        .collect();
    let p = o.path(
        &format!("ops_engine_{slug}.svg"),
        format!("{label}: engine operating points on UDDS over its efficiency map (Figs. 10-12)"),
    );
    operating_points(
        &p,
        &format!("Engine: {label}"),
        "engine speed [rpm]",
        "engine torque [N.m]",
        &[800.0, 6000.0],
        &[0.0, 120.0],
        &eff,
        &envelope,
        &points,
    )?;
    let (w, t) = (ts.get("em_speed"), ts.get("em_torque"));
    let points: Vec<(f64, f64)> = w
        .iter()
        .zip(&t)
        .filter(|(_, t)| t.abs() > 1e-9)
        .map(|(w, t)| (w * RAD_S_TO_RPM, *t))
        .collect();
    let m = maps.clone();
    let em_eff = move |rpm: f64, tq: f64| {
        if tq.abs() > m.em_peak_torque.eval(rpm) {
            return f64::NAN;
        }
        let p_mech = tq * rpm / RAD_S_TO_RPM;
        let loss = m.em_loss.eval(rpm, tq);
        if p_mech >= 0.0 {
            p_mech / (p_mech + loss)
        } else {
            (-p_mech - loss) / -p_mech
        }
    };
    let top = maps.em_peak_torque.max_value();
    let rpm: Vec<f64> = (0..=85).map(|i| 100.0 * i as f64).collect();
    let envelope: Vec<(f64, f64)> = rpm
        .iter()
        .map(|&r| (r, maps.em_peak_torque.eval(r)))
        .collect();
    let p = o.path(
        &format!("ops_em_{slug}.svg"),
        format!("{label}: EM operating points on UDDS over its efficiency map (Figs. 10-12)"),
    );
    operating_points(
        &p,
        &format!("EM: {label}"),
        "EM speed [rpm]",
        "EM torque [N.m]",
        &[0.0, 8500.0],
        &[-top, top],
        &em_eff,
        &envelope,
        &points,
    )
}

/// The run's speed (reference and vehicle), SOC, fuel rate, cumulative fuel and torques over time, written to
/// `path`.
pub fn time_series_figure(ts: &Columns, title: &str, path: &Path) -> Result<(), String> {
    let time = ts.get("time");
    let fuel = ts.get("fuel_mass");
    let panels = vec![
        Panel {
            y_label: "speed [m/s]".into(),
            lines: vec![
                ("reference".into(), ts.get("speed_ref")),
                ("vehicle".into(), ts.get("vehicle_speed")),
            ],
        },
        Panel {
            y_label: "SOC".into(),
            lines: vec![("SOC".into(), ts.get("soc"))],
        },
        Panel {
            y_label: "fuel rate [g/s]".into(),
            lines: vec![("fuel rate".into(), ts.get("fuel_rate"))],
        },
        Panel {
            y_label: "cumulative fuel [g]".into(),
            lines: vec![("fuel".into(), fuel)],
        },
        Panel {
            y_label: "torque [N.m]".into(),
            lines: vec![
                ("torque demand".into(), ts.get("torque_demand")),
                ("EM".into(), ts.get("em_torque")),
                ("engine".into(), ts.get("engine_torque")),
            ],
        },
    ];
    time_series(path, title, &time, &panels)
}

//! SVG figures: line charts with a spread band, annotated heatmaps, operating points over an efficiency map, and
//! stacked time series.

use plotters::prelude::*;
use std::path::Path;

type Res = Result<(), String>;

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// The spread of a series over seeds (drawn as a translucent band).
pub struct Band {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub band: Option<Band>,
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        let pad = lo.abs().max(1.0) * 0.05;
        return (lo - pad, hi + pad);
    }
    let pad = (hi - lo) * 0.05;
    (lo - pad, hi + pad)
}

/// An x tick's label: an integer axis prints integers (`500`, not `500.0`) and leaves ticks between integers
/// unlabelled; any other axis prints plotters' usual shortest form.
fn tick_label(x: f64, integer: bool) -> String {
    if !integer {
        return format!("{x}");
    }
    let r = x.round();
    if (x - r).abs() <= 1e-9 * r.abs().max(1.0) {
        format!("{}", r as i64)
    } else {
        String::new()
    }
}

/// Lines (one per series) with an optional min-max band each.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Res {
    let e = err(path);
    let root = SVGBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (x0, x1) = range(series.iter().flat_map(|s| s.x.iter().copied()));
    let (y0, y1) = range(series.iter().flat_map(|s| {
        let band = s
            .band
            .iter()
            .flat_map(|b| b.lo.iter().chain(b.hi.iter()).copied());
        s.y.iter().copied().chain(band)
    }));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    // Counts along x (iterations) are labelled as integers, and only at integer ticks.
    let integer_x = series
        .iter()
        .flat_map(|s| s.x.iter())
        .all(|x| x.fract() == 0.0);
    let x_tick = move |x: &f64| tick_label(*x, integer_x);
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&x_tick)
        .draw()
        .map_err(&e)?;
    for (k, s) in series.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        if let Some(b) = &s.band {
            let upper: Vec<(f64, f64)> = s.x.iter().copied().zip(b.hi.iter().copied()).collect();
            let lower: Vec<(f64, f64)> =
                s.x.iter()
                    .copied()
                    .zip(b.lo.iter().copied())
                    .rev()
                    .collect();
            let poly: Vec<(f64, f64)> = upper.into_iter().chain(lower).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    color.mix(0.18).filled(),
                )))
                .map_err(&e)?;
        }
        chart
            .draw_series(LineSeries::new(
                s.x.iter().copied().zip(s.y.iter().copied()),
                color.stroke_width(2),
            ))
            .map_err(&e)?
            .label(s.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// A grid of values (`values[row][col]`, rows along y) with tick labels and the value written in each cell.
pub struct Heatmap<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_ticks: Vec<String>,
    pub y_ticks: Vec<String>,
    pub values: Vec<Vec<f64>>,
    /// Decimals of the annotation; `None` writes no numbers.
    pub decimals: Option<usize>,
}

fn color_of(v: f64, lo: f64, hi: f64) -> RGBColor {
    if !v.is_finite() {
        return RGBColor(230, 230, 230);
    }
    let t = if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    // Blue (low) to yellow (high), readable in print.
    let lerp = |a: f64, b: f64| (a + (b - a) * t) as u8;
    RGBColor(lerp(40.0, 250.0), lerp(60.0, 220.0), lerp(150.0, 60.0))
}

/// Several heatmaps side by side in one figure (e.g. one per torque-demand bin).
pub fn heatmap(path: &Path, suptitle: &str, maps: &[Heatmap]) -> Res {
    let e = err(path);
    let w = 420 * maps.len().max(1) as u32;
    let root = SVGBackend::new(path, (w, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (lo, hi) = range(maps.iter().flat_map(|m| m.values.iter().flatten().copied()));
    let title = format!("{suptitle}   (colour: {lo:.3} blue .. {hi:.3} yellow)");
    let root = root.titled(&title, ("sans-serif", 20)).map_err(&e)?;
    for (area, m) in root.split_evenly((1, maps.len().max(1))).iter().zip(maps) {
        let (nx, ny) = (m.x_ticks.len(), m.y_ticks.len());
        let mut chart = ChartBuilder::on(area)
            .caption(m.title, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(-0.5f64..nx as f64 - 0.5, -0.5f64..ny as f64 - 0.5)
            .map_err(&e)?;
        let (xt, yt) = (m.x_ticks.clone(), m.y_ticks.clone());
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(m.x_label)
            .y_desc(m.y_label)
            .x_labels(nx.min(12))
            .y_labels(ny.min(20))
            .x_label_formatter(&move |x| label_at(&xt, *x))
            .y_label_formatter(&move |y| label_at(&yt, *y))
            .draw()
            .map_err(&e)?;
        for (j, row) in m.values.iter().enumerate() {
            for (i, &v) in row.iter().enumerate() {
                let (x, y) = (i as f64, j as f64);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.5, y - 0.5), (x + 0.5, y + 0.5)],
                        color_of(v, lo, hi).filled(),
                    )))
                    .map_err(&e)?;
                if let Some(d) = m.decimals {
                    let text = format!("{v:.d$}");
                    chart
                        .draw_series(std::iter::once(Text::new(
                            text,
                            (x - 0.35, y + 0.1),
                            ("sans-serif", 10),
                        )))
                        .map_err(&e)?;
                }
            }
        }
    }
    root.present().map_err(&e)
}

/// Cell `i` spans [i - 0.5, i + 0.5]: a tick at an integer position is the label of that cell.
fn label_at(ticks: &[String], x: f64) -> String {
    let i = x.round();
    if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < ticks.len() {
        ticks[i as usize].clone()
    } else {
        String::new()
    }
}

/// Operating points (x, y) over a map `z[ix][iy]` on axes `xs`, `ys`, with an optional envelope line.
#[allow(clippy::too_many_arguments)]
pub fn operating_points(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    xs: &[f64],
    ys: &[f64],
    z: &dyn Fn(f64, f64) -> f64,
    envelope: &[(f64, f64)],
    points: &[(f64, f64)],
) -> Res {
    let e = err(path);
    let root = SVGBackend::new(path, (820, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let (x0, x1) = (xs[0], *xs.last().unwrap_or(&1.0));
    let (y0, y1) = (ys[0], *ys.last().unwrap_or(&1.0));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(&e)?;
    // The map as a fine raster of cells coloured by value.
    let (nx, ny) = (60usize, 40usize);
    let mut cells = Vec::with_capacity(nx * ny);
    let mut vals = Vec::with_capacity(nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            let (xa, xb) = (
                x0 + (x1 - x0) * i as f64 / nx as f64,
                x0 + (x1 - x0) * (i + 1) as f64 / nx as f64,
            );
            let (ya, yb) = (
                y0 + (y1 - y0) * j as f64 / ny as f64,
                y0 + (y1 - y0) * (j + 1) as f64 / ny as f64,
            );
            let v = z(0.5 * (xa + xb), 0.5 * (ya + yb));
            vals.push(v);
            cells.push(((xa, ya), (xb, yb), v));
        }
    }
    let (lo, hi) = range(vals.into_iter());
    chart
        .draw_series(
            cells
                .into_iter()
                .map(|(a, b, v)| Rectangle::new([a, b], color_of(v, lo, hi).mix(0.75).filled())),
        )
        .map_err(&e)?;
    if !envelope.is_empty() {
        chart
            .draw_series(LineSeries::new(
                envelope.iter().copied(),
                BLACK.stroke_width(2),
            ))
            .map_err(&e)?;
    }
    chart
        .draw_series(
            points
                .iter()
                .map(|&(x, y)| Circle::new((x, y), 2, RGBColor(200, 0, 0).filled())),
        )
        .map_err(&e)?;
    chart
        .draw_series(std::iter::once(Text::new(
            format!("colour: {lo:.2} (blue) .. {hi:.2} (yellow)"),
            (x0 + 0.02 * (x1 - x0), y1 - 0.05 * (y1 - y0)),
            ("sans-serif", 12),
        )))
        .map_err(&e)?;
    root.present().map_err(&e)
}

/// One panel of a stacked time-series figure.
pub struct Panel {
    pub y_label: String,
    pub lines: Vec<(String, Vec<f64>)>,
}

/// Panels stacked vertically over a shared time axis.
pub fn time_series(path: &Path, title: &str, time: &[f64], panels: &[Panel]) -> Res {
    let e = err(path);
    let h = 200 * panels.len().max(1) as u32 + 40;
    let root = SVGBackend::new(path, (1000, h)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(&e)?;
    let (t0, t1) = range(time.iter().copied());
    for (area, p) in root
        .split_evenly((panels.len().max(1), 1))
        .iter()
        .zip(panels)
    {
        let (y0, y1) = range(p.lines.iter().flat_map(|l| l.1.iter().copied()));
        let mut chart = ChartBuilder::on(area)
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(64)
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(p.y_label.as_str())
            .draw()
            .map_err(&e)?;
        for (k, (name, ys)) in p.lines.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    time.iter().copied().zip(ys.iter().copied()),
                    color.stroke_width(1),
                ))
                .map_err(&e)?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        if p.lines.len() > 1 {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(&e)?;
        }
    }
    root.present().map_err(&e)
}

/// Mean and min-max over seeds of the finite values at each iteration; an iteration with none (every seed's
/// greedy evaluations in the window left out for not following the trace) is not drawn.
pub fn finite_series(name: String, x: &[f64], rows: &[Vec<f64>]) -> Series {
    let (mut xs, mut m, mut lo, mut hi) = (vec![], vec![], vec![], vec![]);
    for (i, &xi) in x.iter().enumerate() {
        let v: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.get(i).copied())
            .filter(|v| v.is_finite())
            .collect();
        if v.is_empty() {
            continue;
        }
        xs.push(xi);
        m.push(v.iter().sum::<f64>() / v.len() as f64);
        lo.push(v.iter().copied().fold(f64::INFINITY, f64::min));
        hi.push(v.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    }
    Series {
        name,
        x: xs,
        y: m,
        band: Some(Band { lo, hi }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finite_series_leaves_out_iterations_without_a_finite_value() {
        let rows = vec![vec![1.0, f64::NAN, 3.0], vec![3.0, f64::NAN, f64::NAN]];
        let s = finite_series("a".into(), &[1.0, 2.0, 3.0], &rows);
        assert_eq!(s.x, vec![1.0, 3.0]);
        assert_eq!(s.y, vec![2.0, 3.0]);
        let band = s.band.unwrap();
        assert_eq!((band.lo, band.hi), (vec![1.0, 3.0], vec![3.0, 3.0]));
    }

    /// The text of every `<text>` element of an SVG.
    fn svg_texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|s| {
                Some(
                    s.split_once('>')?
                        .1
                        .split_once("</text>")?
                        .0
                        .trim()
                        .to_string(),
                )
            })
            .collect()
    }

    #[test]
    fn iteration_axes_are_labelled_with_integers() {
        let dir = tempfile::tempdir().unwrap();
        for n in [5000usize, 200, 7] {
            let x: Vec<f64> = (1..=n).map(|i| i as f64).collect();
            let y: Vec<f64> = x.iter().map(|v| -1000.0 - v.ln()).collect();
            let p = dir.path().join(format!("curve{n}.svg"));
            line_chart(
                &p,
                "t",
                "iteration",
                "y",
                &[Series {
                    name: "s".into(),
                    x,
                    y,
                    band: None,
                }],
            )
            .unwrap();
            let texts = svg_texts(&std::fs::read_to_string(&p).unwrap());
            let ticks: Vec<&String> = texts
                .iter()
                .filter(|t| !t.is_empty() && t.chars().all(|c| c.is_ascii_digit() || c == '.'))
                .collect();
            // The y ticks are negative (a '-'), so the unsigned numbers are the x ticks.
            let x_ticks: Vec<&&String> = ticks.iter().collect();
            assert!(
                x_ticks.iter().all(|t| !t.contains('.')),
                "n = {n}: x ticks {ticks:?}"
            );
            assert!(x_ticks.len() >= 3, "n = {n}: x ticks {ticks:?}");
            if n == 5000 {
                assert!(texts.iter().any(|t| t == "1000"), "{texts:?}");
                assert!(
                    !texts.iter().any(|t| t == "1000.0" || t == "500.0"),
                    "{texts:?}"
                );
            }
            for t in &x_ticks {
                let v: u64 = t.parse().unwrap();
                assert!(v <= n as u64 + 1, "n = {n}: tick {v}");
            }
        }
        assert_eq!(tick_label(500.0, true), "500");
        assert_eq!(tick_label(2.5, true), "");
        assert_eq!(tick_label(2.5, false), "2.5");
    }

    #[test]
    fn every_figure_kind_writes_a_non_empty_svg() {
        let dir = std::env::temp_dir().join(format!("hevsim-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let x: Vec<f64> = (0..50).map(|i| i as f64).collect();
        let y: Vec<f64> = x.iter().map(|v| v.sqrt()).collect();
        let band = Band {
            lo: y.iter().map(|v| v - 0.2).collect(),
            hi: y.iter().map(|v| v + 0.2).collect(),
        };
        let p1 = dir.join("lines.svg");
        line_chart(
            &p1,
            "t",
            "x",
            "y",
            &[Series {
                name: "s".into(),
                x: x.clone(),
                y: y.clone(),
                band: Some(band),
            }],
        )
        .unwrap();
        let p2 = dir.join("heat.svg");
        let hm = Heatmap {
            title: "h",
            x_label: "x",
            y_label: "y",
            x_ticks: vec!["a".into(), "b".into()],
            y_ticks: vec!["c".into(), "d".into(), "e".into()],
            values: vec![vec![1.0, 2.0], vec![3.0, f64::NAN], vec![5.0, 6.0]],
            decimals: Some(1),
        };
        heatmap(&p2, "sup", &[hm]).unwrap();
        let p3 = dir.join("ops.svg");
        operating_points(
            &p3,
            "o",
            "x",
            "y",
            &[0.0, 1.0],
            &[0.0, 1.0],
            &|a, b| a * b,
            &[(0.0, 1.0), (1.0, 0.5)],
            &[(0.5, 0.5)],
        )
        .unwrap();
        let p4 = dir.join("ts.svg");
        time_series(
            &p4,
            "ts",
            &x,
            &[Panel {
                y_label: "v".into(),
                lines: vec![("a".into(), y.clone()), ("b".into(), y)],
            }],
        )
        .unwrap();
        for p in [p1, p2, p3, p4] {
            let text = std::fs::read_to_string(&p).unwrap();
            assert!(
                text.starts_with("<svg") && text.len() > 1000,
                "{}",
                p.display()
            );
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}

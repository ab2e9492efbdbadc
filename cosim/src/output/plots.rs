//! The plots of a run, as PNG and SVG (plotters), in the look of the
//! paper's figures: time in hours, temperatures in °C, legends, axis labels
//! with units.
//!
//! * `temperatures`: every building's T_b (solid) against its set-point
//!   (dashed, same colour; one black dashed line when all share one).
//! * `user_flows`: every building's user flow ṁ_U, as the steps it is held
//!   over (ṁ_U(t_k+1) is the flow over [t_k, t_k+1): inputs are held).
//! * `producer`: the delivered supply temperature (above) and the
//!   producer flow, as steps (below).
//! * `admm` (DMPC runs, [`draw_admm`]): the paper's Fig. 6 — the
//!   shared-variable mismatch, the final primal residual ‖r‖₂ of each class
//!   at every step on a log scale (above), and the ADMM iterations per step
//!   against i_max (below).
//!
//! Text is drawn with DejaVu Sans, embedded in the binary and registered
//! with plotters' `ab_glyph` renderer, so no system font is needed.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use super::OutputError;

/// DejaVu Sans (license in `cosim/assets/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// The family the plots ask for.
const FAMILY: &str = "sans-serif";
/// Size of every figure [px].
const SIZE: (u32, u32) = (1000, 600);
/// Size of the two-panel producer figure [px].
const PRODUCER_SIZE: (u32, u32) = (1000, 800);
/// Line colours (MATLAB's default order, as in the paper's figures).
const COLOURS: [RGBColor; 7] = [
    RGBColor(0, 114, 189),
    RGBColor(217, 83, 25),
    RGBColor(237, 177, 32),
    RGBColor(126, 47, 142),
    RGBColor(119, 172, 48),
    RGBColor(77, 190, 238),
    RGBColor(162, 20, 47),
];

/// One building's series at t_0..t_n (SI).
#[derive(Debug, Clone, Copy)]
pub struct BuildingTrace<'a> {
    /// The building's name.
    pub name: &'a str,
    /// T_b [K].
    pub temp_k: &'a [f64],
    /// T_set [K].
    pub setpoint_k: &'a [f64],
    /// ṁ_U [kg/s].
    pub user_flow_kg_s: &'a [f64],
}

/// What the plots show (SI, sampled at t_0..t_n).
#[derive(Debug, Clone)]
pub struct PlotData<'a> {
    /// t_k [s].
    pub time_s: &'a [f64],
    /// The scenario's duration [s] (the time axis' end).
    pub duration_s: f64,
    /// Every building.
    pub buildings: Vec<BuildingTrace<'a>>,
    /// HP.T_supply [K].
    pub supply_temp_k: &'a [f64],
    /// HP.m_flow [kg/s].
    pub producer_flow_kg_s: &'a [f64],
}

/// The ADMM convergence of a DMPC run, one value per decision t_0..t_n−1.
#[derive(Debug, Clone)]
pub struct AdmmPlotData<'a> {
    /// t_k [s].
    pub time_s: &'a [f64],
    /// The scenario's duration [s] (the time axis' end).
    pub duration_s: f64,
    /// Final ‖r_T‖₂ [K].
    pub primal_temp_k: &'a [f64],
    /// Final ‖r_ṁ‖₂ [kg/s].
    pub primal_flow_kg_s: &'a [f64],
    /// ADMM iterations.
    pub iterations: &'a [f64],
    /// The iteration limit i_max.
    pub max_iterations: usize,
}

/// Draws `admm.png` and `admm.svg` into `dir`; returns the files written.
pub fn draw_admm(dir: &Path, data: &AdmmPlotData<'_>) -> Result<Vec<PathBuf>, OutputError> {
    register()?;
    let hours: Vec<f64> = data.time_s.iter().map(|t| t / 3600.0).collect();
    let positive = |y: &[f64]| -> Vec<(f64, f64)> {
        hours
            .iter()
            .zip(y)
            .filter(|(_, v)| v.is_finite() && **v > 0.0)
            .map(|(t, v)| (*t, *v))
            .collect()
    };
    // Iterations over [t_k, t_k+1), the last one to the end of the run.
    let mut ends = hours.clone();
    ends.push(data.duration_s / 3600.0);
    let mut iterations = data.iterations.to_vec();
    if let Some(last) = iterations.last().copied() {
        iterations.push(last);
    }
    // Iteration limits are small: the conversion is exact.
    let limit = data.max_iterations as f64;
    let figure = Figure {
        panels: vec![
            Panel {
                title: "Shared-variable mismatch (final primal residual per step)".to_owned(),
                y_label: "‖r‖₂ [K], [kg/s]".to_owned(),
                traces: vec![
                    Trace::line(
                        "r_T [K]".to_owned(),
                        positive(data.primal_temp_k),
                        COLOURS[0],
                    ),
                    Trace::line(
                        "r_ṁ [kg/s]".to_owned(),
                        positive(data.primal_flow_kg_s),
                        COLOURS[1],
                    ),
                ],
                log_y: true,
            },
            Panel {
                title: "ADMM iterations per step".to_owned(),
                y_label: "Iterations".to_owned(),
                traces: vec![
                    Trace::line(
                        "iterations".to_owned(),
                        stairs_from_start(&ends, &iterations, |v| v),
                        COLOURS[0],
                    ),
                    Trace {
                        dashed: true,
                        ..Trace::line(
                            "i_max".to_owned(),
                            vec![(0.0, limit), (data.duration_s / 3600.0, limit)],
                            BLACK,
                        )
                    },
                ],
                log_y: false,
            },
        ],
        x_max_h: data.duration_s / 3600.0,
    };
    figure.save(dir, "admm", PRODUCER_SIZE)
}

/// Draws every plot into `dir`; returns the files written.
pub fn draw(dir: &Path, data: &PlotData<'_>) -> Result<Vec<PathBuf>, OutputError> {
    register()?;
    let hours: Vec<f64> = data.time_s.iter().map(|t| t / 3600.0).collect();
    let x_max_h = data.duration_s / 3600.0;
    let colour = |i: usize| COLOURS[i % COLOURS.len()];

    let mut temps = Vec::new();
    for (i, b) in data.buildings.iter().enumerate() {
        temps.push(Trace::line(
            format!("T_b {}", b.name),
            points(&hours, b.temp_k, celsius),
            colour(i),
        ));
    }
    let shared_setpoint = data
        .buildings
        .windows(2)
        .all(|w| w[0].setpoint_k == w[1].setpoint_k);
    match data.buildings.first() {
        Some(first) if shared_setpoint => temps.push(Trace {
            dashed: true,
            ..Trace::line(
                "T_set".to_owned(),
                stairs_from_start(&hours, first.setpoint_k, celsius),
                BLACK,
            )
        }),
        _ => {
            for (i, b) in data.buildings.iter().enumerate() {
                temps.push(Trace {
                    dashed: true,
                    ..Trace::line(
                        format!("T_set {}", b.name),
                        stairs_from_start(&hours, b.setpoint_k, celsius),
                        colour(i),
                    )
                });
            }
        }
    }
    let flows = data
        .buildings
        .iter()
        .enumerate()
        .map(|(i, b)| {
            Trace::line(
                format!("ṁ_U {}", b.name),
                stairs_from_end(&hours, b.user_flow_kg_s),
                colour(i),
            )
        })
        .collect();

    let mut written = Vec::new();
    let temperatures = Figure {
        panels: vec![Panel {
            title: "Building temperatures".to_owned(),
            y_label: "Temperature [°C]".to_owned(),
            traces: temps,
            log_y: false,
        }],
        x_max_h,
    };
    written.extend(temperatures.save(dir, "temperatures", SIZE)?);
    let user_flows = Figure {
        panels: vec![Panel {
            title: "User flows".to_owned(),
            y_label: "Flow [kg/s]".to_owned(),
            traces: flows,
            log_y: false,
        }],
        x_max_h,
    };
    written.extend(user_flows.save(dir, "user_flows", SIZE)?);
    let producer = Figure {
        panels: vec![
            Panel {
                title: "Producer supply temperature".to_owned(),
                y_label: "Temperature [°C]".to_owned(),
                traces: vec![Trace::line(
                    "T_HP".to_owned(),
                    points(&hours, data.supply_temp_k, celsius),
                    colour(0),
                )],
                log_y: false,
            },
            Panel {
                title: "Producer flow".to_owned(),
                y_label: "Flow [kg/s]".to_owned(),
                traces: vec![Trace::line(
                    "ṁ_HP".to_owned(),
                    stairs_from_end(&hours, data.producer_flow_kg_s),
                    colour(1),
                )],
                log_y: false,
            },
        ],
        x_max_h,
    };
    written.extend(producer.save(dir, "producer", PRODUCER_SIZE)?);
    Ok(written)
}

fn register() -> Result<(), OutputError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(OutputError::Plot(
            "the embedded font DejaVuSans.ttf cannot be read".to_owned(),
        ))
    }
}

fn celsius(k: f64) -> f64 {
    models::kelvin_to_celsius(k)
}

/// (t_k, f(y_k)).
fn points(hours: &[f64], y: &[f64], f: fn(f64) -> f64) -> Vec<(f64, f64)> {
    hours.iter().zip(y).map(|(t, v)| (*t, f(*v))).collect()
}

/// Steps holding y_k over [t_k, t_k+1) (a piecewise-constant signal
/// sampled at the start of each interval); the last sample is a point.
fn stairs_from_start(hours: &[f64], y: &[f64], f: fn(f64) -> f64) -> Vec<(f64, f64)> {
    let n = hours.len().min(y.len());
    let mut out = Vec::with_capacity(2 * n);
    for k in 0..n {
        out.push((hours[k], f(y[k])));
        if k + 1 < n {
            out.push((hours[k + 1], f(y[k])));
        }
    }
    out
}

/// Steps holding y_k+1 over [t_k, t_k+1) (a held input read at the end of
/// its interval).
fn stairs_from_end(hours: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = hours.len().min(y.len());
    let mut out = Vec::with_capacity(2 * n);
    for k in 1..n {
        out.push((hours[k - 1], y[k]));
        out.push((hours[k], y[k]));
    }
    out
}

#[derive(Debug, Clone)]
struct Trace {
    label: String,
    points: Vec<(f64, f64)>,
    colour: RGBColor,
    dashed: bool,
}

impl Trace {
    fn line(label: String, points: Vec<(f64, f64)>, colour: RGBColor) -> Trace {
        Trace {
            label,
            points,
            colour,
            dashed: false,
        }
    }
}

#[derive(Debug, Clone)]
struct Panel {
    title: String,
    y_label: String,
    traces: Vec<Trace>,
    /// A logarithmic y axis (non-positive values must be left out).
    log_y: bool,
}

#[derive(Debug, Clone)]
struct Figure {
    panels: Vec<Panel>,
    x_max_h: f64,
}

impl Figure {
    /// Writes `<stem>.png` and `<stem>.svg`.
    fn save(&self, dir: &Path, stem: &str, size: (u32, u32)) -> Result<Vec<PathBuf>, OutputError> {
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        let plot = |path: &Path, e: String| OutputError::Plot(format!("{}: {e}", path.display()));
        {
            let root = BitMapBackend::new(&png, size).into_drawing_area();
            self.draw(&root).map_err(|e| plot(&png, e))?;
            root.present().map_err(|e| plot(&png, e.to_string()))?;
        }
        {
            let root = SVGBackend::new(&svg, size).into_drawing_area();
            self.draw(&root).map_err(|e| plot(&svg, e))?;
            root.present().map_err(|e| plot(&svg, e.to_string()))?;
        }
        Ok(vec![png, svg])
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((self.panels.len().max(1), 1));
        for (panel, area) in self.panels.iter().zip(&areas) {
            if panel.log_y {
                draw_log_panel(area, panel, self.x_max_h).map_err(|e| e.to_string())?;
            } else {
                draw_panel(area, panel, self.x_max_h).map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }
}

/// The y range of the traces with a margin (a flat signal gets ±1).
fn y_range(traces: &[Trace]) -> (f64, f64) {
    let (lo, hi) = traces
        .iter()
        .flat_map(|t| t.points.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span < 1e-9 {
        (lo - 1.0, hi + 1.0)
    } else {
        (lo - 0.08 * span, hi + 0.08 * span)
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x_max_h: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (y0, y1) = y_range(&panel.traces);
    let x_max = if x_max_h > 0.0 { x_max_h } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(0.0..x_max, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("Time [h]")
        .y_desc(panel.y_label.as_str())
        .x_labels(13)
        .y_labels(8)
        .x_label_formatter(&|x| format!("{x}"))
        .y_label_formatter(&|y| format!("{y:.1}"))
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;
    for trace in &panel.traces {
        let style = trace.colour.stroke_width(2);
        let colour = trace.colour;
        if trace.dashed {
            chart
                .draw_series(DashedLineSeries::new(trace.points.clone(), 8, 5, style))?
                .label(trace.label.as_str())
                .legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 3, colour.stroke_width(2))
                });
        } else {
            chart
                .draw_series(LineSeries::new(trace.points.clone(), style))?
                .label(trace.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FAMILY, 15))
        .draw()?;
    Ok(())
}

/// The y range of positive traces on a log axis: whole decades around
/// the data.
fn log_y_range(traces: &[Trace]) -> (f64, f64) {
    let (lo, hi) = traces
        .iter()
        .flat_map(|t| t.points.iter().map(|p| p.1))
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    let (lo, hi) = (
        10f64.powf(lo.log10().floor()),
        10f64.powf(hi.log10().ceil()),
    );
    if hi <= lo {
        (lo / 10.0, hi * 10.0)
    } else {
        (lo, hi)
    }
}

fn draw_log_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    x_max_h: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (y0, y1) = log_y_range(&panel.traces);
    let x_max = if x_max_h > 0.0 { x_max_h } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(0.0..x_max, (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("Time [h]")
        .y_desc(panel.y_label.as_str())
        .x_labels(13)
        .y_labels(8)
        .x_label_formatter(&|x| format!("{x}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;
    for trace in &panel.traces {
        let colour = trace.colour;
        chart
            .draw_series(LineSeries::new(
                trace.points.clone(),
                colour.stroke_width(2),
            ))?
            .label(trace.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
            });
        chart.draw_series(
            trace
                .points
                .iter()
                .map(|p| Circle::new(*p, 2, colour.filled())),
        )?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FAMILY, 15))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_inputs_are_drawn_over_the_interval_they_applied_to() {
        let hours = [0.0, 0.25, 0.5];
        // ṁ read at t_1 applied over [t_0, t_1).
        assert_eq!(
            stairs_from_end(&hours, &[9.0, 1.0, 2.0]),
            vec![(0.0, 1.0), (0.25, 1.0), (0.25, 2.0), (0.5, 2.0)]
        );
        assert_eq!(
            stairs_from_start(&hours, &[1.0, 2.0, 3.0], |v| v),
            vec![(0.0, 1.0), (0.25, 1.0), (0.25, 2.0), (0.5, 2.0), (0.5, 3.0)]
        );
    }

    #[test]
    fn plots_render_with_the_embedded_font() {
        let dir = tempfile::tempdir().expect("temp dir");
        let t = [0.0, 900.0, 1800.0];
        let temp = [289.15, 290.0, 291.0];
        let set = [291.15, 291.15, 296.15];
        let flow = [0.0, 4.0, 5.0];
        let data = PlotData {
            time_s: &t,
            duration_s: 1800.0,
            buildings: vec![BuildingTrace {
                name: "A",
                temp_k: &temp,
                setpoint_k: &set,
                user_flow_kg_s: &flow,
            }],
            supply_temp_k: &temp,
            producer_flow_kg_s: &flow,
        };
        let mut files = draw(dir.path(), &data).expect("plots");
        assert_eq!(files.len(), 6);
        let admm = AdmmPlotData {
            time_s: &t[..2],
            duration_s: 1800.0,
            primal_temp_k: &[0.5, 0.02],
            primal_flow_kg_s: &[0.0, 1e-3],
            iterations: &[24.0, 9.0],
            max_iterations: 30,
        };
        files.extend(draw_admm(dir.path(), &admm).expect("admm plot"));
        assert_eq!(files.len(), 8);
        for f in files {
            let bytes = std::fs::read(&f).expect("plot file");
            assert!(
                bytes.len() > 1000,
                "{} is {} bytes",
                f.display(),
                bytes.len()
            );
        }
    }
}

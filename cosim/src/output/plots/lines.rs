//! Line figures: one or more panels over time \[h\], each with traces
//! (solid or dashed lines, or a shaded band between two curves) and a
//! legend; a panel's y axis is linear or logarithmic.

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{tidy, Drawable, FAMILY};

/// How a trace is drawn.
#[derive(Debug, Clone)]
pub(super) enum Style {
    /// A solid line.
    Solid,
    /// A dashed line.
    Dashed,
    /// A shaded band from the trace's points (the lower edge) up to these
    /// (the upper edge, at the same times).
    Band(Vec<(f64, f64)>),
}

/// One series of a panel, with its legend entry.
#[derive(Debug, Clone)]
pub(super) struct Trace {
    pub(super) label: String,
    pub(super) points: Vec<(f64, f64)>,
    pub(super) colour: RGBColor,
    pub(super) style: Style,
}

impl Trace {
    /// A solid line.
    pub(super) fn line(label: String, points: Vec<(f64, f64)>, colour: RGBColor) -> Trace {
        Trace {
            label,
            points,
            colour,
            style: Style::Solid,
        }
    }

    /// A dashed line.
    pub(super) fn dashed(label: String, points: Vec<(f64, f64)>, colour: RGBColor) -> Trace {
        Trace {
            style: Style::Dashed,
            ..Trace::line(label, points, colour)
        }
    }

    /// A band between `lower` and `upper` (same times), shaded in a light
    /// tint of `colour`.
    pub(super) fn band(
        label: String,
        lower: Vec<(f64, f64)>,
        upper: Vec<(f64, f64)>,
        colour: RGBColor,
    ) -> Trace {
        Trace {
            style: Style::Band(upper),
            ..Trace::line(label, lower, colour)
        }
    }

    /// Every y value the trace draws.
    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        let upper = match &self.style {
            Style::Band(upper) => upper.as_slice(),
            _ => &[],
        };
        self.points.iter().chain(upper).map(|p| p.1)
    }
}

/// One chart: a title, a y axis and its traces.
#[derive(Debug, Clone)]
pub(super) struct Panel {
    pub(super) title: String,
    pub(super) y_label: String,
    pub(super) traces: Vec<Trace>,
    /// A logarithmic y axis (non-positive values must be left out).
    pub(super) log_y: bool,
}

/// Panels stacked from top to bottom over a shared time span.
#[derive(Debug, Clone)]
pub(super) struct Figure {
    pub(super) panels: Vec<Panel>,
    pub(super) x_max_h: f64,
}

impl Drawable for Figure {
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

/// A panel's chart: its title, margins and label areas.
fn chart<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    panel: &'b Panel,
) -> ChartBuilder<'a, 'b, DB> {
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(&panel.title, (FAMILY, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(65);
    builder
}

/// The end of the time axis \[h\] (1 h for an empty run).
pub(super) fn time_axis_h(x_max_h: f64) -> f64 {
    if x_max_h > 0.0 {
        x_max_h
    } else {
        1.0
    }
}

/// The grid, the axes and their labels: time \[h\] along x, the panel's
/// quantity along y, labelled by `y_format`.
fn draw_mesh<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    panel: &Panel,
    y_format: &dyn Fn(&f64) -> String,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc("Time [h]")
        .y_desc(panel.y_label.as_str())
        .x_labels(13)
        .y_labels(8)
        .x_label_formatter(&|x| tidy(*x))
        .y_label_formatter(y_format)
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
}

/// The legend of the labelled series, upper right.
fn draw_legend<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64>,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FAMILY, 15))
        .draw()
}

/// The y range of the traces with a margin (a flat signal gets ±1).
fn y_range(traces: &[Trace]) -> (f64, f64) {
    let (lo, hi) = traces
        .iter()
        .flat_map(Trace::values)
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
    let mut chart = chart(area, panel).build_cartesian_2d(0.0..time_axis_h(x_max_h), y0..y1)?;
    draw_mesh(&mut chart, panel, &|y| format!("{y:.1}"))?;
    for trace in &panel.traces {
        let style = trace.colour.stroke_width(2);
        let colour = trace.colour;
        match &trace.style {
            Style::Dashed => {
                chart
                    .draw_series(DashedLineSeries::new(trace.points.clone(), 8, 5, style))?
                    .label(trace.label.as_str())
                    .legend(move |(x, y)| {
                        DashedPathElement::new(
                            vec![(x, y), (x + 24, y)],
                            6,
                            3,
                            colour.stroke_width(2),
                        )
                    });
            }
            Style::Solid => {
                chart
                    .draw_series(LineSeries::new(trace.points.clone(), style))?
                    .label(trace.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(2))
                    });
            }
            Style::Band(upper) => {
                let outline: Vec<(f64, f64)> = trace
                    .points
                    .iter()
                    .chain(upper.iter().rev())
                    .copied()
                    .collect();
                let fill = colour.mix(0.25).filled();
                chart
                    .draw_series(std::iter::once(Polygon::new(outline, fill)))?
                    .label(trace.label.as_str())
                    .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], fill));
                // Thin edges: the extreme buildings stay visible where the
                // band is narrow.
                for edge in [&trace.points, upper] {
                    chart.draw_series(LineSeries::new(edge.clone(), colour.mix(0.6)))?;
                }
            }
        }
    }
    draw_legend(&mut chart)
}

/// The y range of positive traces on a log axis: whole decades around
/// the data.
fn log_y_range(traces: &[Trace]) -> (f64, f64) {
    let (lo, hi) = traces
        .iter()
        .flat_map(Trace::values)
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
    let mut chart =
        chart(area, panel).build_cartesian_2d(0.0..time_axis_h(x_max_h), (y0..y1).log_scale())?;
    draw_mesh(&mut chart, panel, &|y| format!("{y:.0e}"))?;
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
    draw_legend(&mut chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_y_range_covers_both_edges_of_a_band() {
        let band = Trace::band(
            "band".to_owned(),
            vec![(0.0, 1.0), (1.0, 2.0)],
            vec![(0.0, 3.0), (1.0, 11.0)],
            BLACK,
        );
        // 1 … 11 with 8 % of the span either side.
        let (lo, hi) = y_range(&[band]);
        assert!(
            (lo - 0.2).abs() < 1e-12 && (hi - 11.8).abs() < 1e-12,
            "{lo} {hi}"
        );
    }
}

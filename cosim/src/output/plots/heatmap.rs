//! Heat maps: one row per building (network order, the first at the top),
//! one column per interval [t_k, t_k+1), the colour of a cell its value,
//! with a colour bar on the right.
//!
//! * [`Scale::Diverging`] (T_b − T_set): blue below 0, white at 0, red
//!   above, on a range symmetric about 0 (ColorBrewer's RdBu), so the sign
//!   reads at a glance and equal colours mean equal |values|.
//! * [`Scale::Sequential`] (flows): white at 0 to dark blue at the largest
//!   value (ColorBrewer's Blues).
//!
//! The range is rounded up to 1, 1.5, 2, 2.5, 3, 4, 5, 6 or 8 × 10ᵏ (fine
//! enough that the colours keep their contrast). Values outside it take the
//! end colours, non-finite ones grey. With many buildings the row labels are
//! thinned to every 1st, 2nd, 5th, 10th, … building so that they stay at
//! least [`MIN_LABEL_SPACING_PX`] apart, always starting from the first.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::lines::time_axis_h;
use super::{tidy, Drawable, FAMILY};

/// Width of the colour bar's area, labels included \[px\].
const BAR_AREA_PX: u32 = 140;
/// Height of the plot's title \[px\].
const TITLE_FONT_PX: u32 = 22;
/// Size of the row labels \[px\].
const LABEL_FONT_PX: u32 = 13;
/// Closest spacing of two row labels \[px\].
pub(super) const MIN_LABEL_SPACING_PX: f64 = 16.0;
/// Steps between labelled rows, the smallest that fits is used.
const LABEL_STEPS: [usize; 10] = [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000];
/// Mantissas of a colour range's end.
const NICE: [f64; 10] = [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0];
/// Cells whose value is not a number.
const MISSING: RGBColor = RGBColor(190, 190, 190);
/// ColorBrewer RdBu (11 classes), from the most negative (blue) to the most
/// positive (red).
const DIVERGING: [RGBColor; 11] = [
    RGBColor(5, 48, 97),
    RGBColor(33, 102, 172),
    RGBColor(67, 147, 195),
    RGBColor(146, 197, 222),
    RGBColor(209, 229, 240),
    RGBColor(247, 247, 247),
    RGBColor(253, 219, 199),
    RGBColor(244, 165, 130),
    RGBColor(214, 96, 77),
    RGBColor(178, 24, 43),
    RGBColor(103, 0, 31),
];
/// ColorBrewer Blues (9 classes), from 0 (white) up.
const SEQUENTIAL: [RGBColor; 9] = [
    RGBColor(247, 251, 255),
    RGBColor(222, 235, 247),
    RGBColor(198, 219, 239),
    RGBColor(158, 202, 225),
    RGBColor(107, 174, 214),
    RGBColor(66, 146, 198),
    RGBColor(33, 113, 181),
    RGBColor(8, 81, 156),
    RGBColor(8, 48, 107),
];

/// How values map to colours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Scale {
    /// Centred at 0, symmetric: [−r, r].
    Diverging,
    /// From 0 up: [0, r].
    Sequential,
}

impl Scale {
    /// The colour range [lo, hi] for these values.
    pub(super) fn range(self, values: impl Iterator<Item = f64>) -> (f64, f64) {
        let finite = values.filter(|v| v.is_finite());
        match self {
            Scale::Diverging => {
                let r = nice_ceil(finite.map(f64::abs).fold(0.0, f64::max));
                (-r, r)
            }
            Scale::Sequential => (0.0, nice_ceil(finite.fold(0.0, f64::max))),
        }
    }

    /// The colour of `value` on the range [lo, hi].
    pub(super) fn colour(self, value: f64, (lo, hi): (f64, f64)) -> RGBColor {
        if !value.is_finite() {
            return MISSING;
        }
        let palette: &[RGBColor] = match self {
            Scale::Diverging => &DIVERGING,
            Scale::Sequential => &SEQUENTIAL,
        };
        let s = ((value - lo) / (hi - lo)).clamp(0.0, 1.0);
        let x = s * (palette.len() - 1) as f64;
        // 0 ≤ x ≤ len − 1: the floor is a valid index.
        let i = (x.floor() as usize).min(palette.len() - 2);
        let f = x - i as f64;
        let (a, b) = (palette[i], palette[i + 1]);
        let mix = |p: u8, q: u8| (f64::from(p) + f * (f64::from(q) - f64::from(p))).round() as u8;
        RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
    }
}

/// The smallest of [`NICE`] × 10ᵏ at or above `x` (1 for x ≤ 0).
fn nice_ceil(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let decade = 10f64.powf(x.log10().floor());
    NICE.iter()
        .map(|m| m * decade)
        .find(|v| *v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * decade)
}

/// Every how many rows a label fits when rows are `row_px` high.
pub(super) fn label_step(row_px: f64) -> usize {
    LABEL_STEPS
        .iter()
        .copied()
        .find(|&s| row_px * s as f64 >= MIN_LABEL_SPACING_PX)
        .unwrap_or(LABEL_STEPS[LABEL_STEPS.len() - 1])
}

/// A heat map of one value per building and interval.
#[derive(Debug, Clone)]
pub(super) struct HeatMap {
    pub(super) title: String,
    /// The colour bar's label, with the unit.
    pub(super) value_label: String,
    /// The buildings' names, in network order (top to bottom).
    pub(super) rows: Vec<String>,
    /// Interval edges t_0 … t_n \[h\].
    pub(super) edges_h: Vec<f64>,
    /// `values[row][k]`: the value over [t_k, t_k+1).
    pub(super) values: Vec<Vec<f64>>,
    pub(super) scale: Scale,
    pub(super) x_max_h: f64,
}

impl Drawable for HeatMap {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        self.draw_on(root).map_err(|e| e.to_string())
    }
}

impl HeatMap {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let area = root.titled(&self.title, (FAMILY, TITLE_FONT_PX))?;
        let (width, _) = area.dim_in_pixel();
        let (main, bar) = area.split_horizontally(width.saturating_sub(BAR_AREA_PX));
        let range = self
            .scale
            .range(self.values.iter().flat_map(|r| r.iter().copied()));
        let n = self.rows.len().max(1) as f64;

        let mut chart = ChartBuilder::on(&main)
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..time_axis_h(self.x_max_h), 0.0..n)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("Time [h]")
            .y_desc("Building (network order)")
            .x_labels(13)
            .y_labels(0)
            .x_label_formatter(&|x| tidy(*x))
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 17))
            .draw()?;
        // Row r (from 0 at the top) covers y ∈ [n − r − 1, n − r].
        let top = |r: usize| n - r as f64;
        for (r, row) in self.values.iter().enumerate() {
            chart.draw_series(row.iter().zip(self.edges_h.windows(2)).map(|(v, t)| {
                Rectangle::new(
                    [(t[0], top(r)), (t[1], top(r) - 1.0)],
                    self.scale.colour(*v, range).filled(),
                )
            }))?;
        }
        let (_, plot_height) = chart.plotting_area().dim_in_pixel();
        let step = label_step(f64::from(plot_height) / n);
        let base = main.get_base_pixel();
        let label = TextStyle::from((FAMILY, LABEL_FONT_PX).into_font())
            .pos(Pos::new(HPos::Right, VPos::Center));
        for (r, name) in self.rows.iter().enumerate().step_by(step) {
            let (x, y) = chart.backend_coord(&(0.0, top(r) - 0.5));
            let (x, y) = (x - base.0, y - base.1);
            main.draw(&PathElement::new(vec![(x - 5, y), (x, y)], BLACK))?;
            main.draw(&Text::new(name.clone(), (x - 8, y), label.clone()))?;
        }

        let mut legend = ChartBuilder::on(&bar)
            .margin(12)
            .margin_left(8)
            .x_label_area_size(45)
            .right_y_label_area_size(80)
            .build_cartesian_2d(0.0..1.0, range.0..range.1)?;
        let signed = self.scale == Scale::Diverging;
        legend
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(9)
            .set_tick_mark_size(LabelAreaPosition::Right, 5)
            .y_desc(self.value_label.as_str())
            .y_label_formatter(&|v| {
                let v = tidy(*v);
                if signed && v != "0" && !v.starts_with('-') {
                    format!("+{v}")
                } else {
                    v
                }
            })
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 15))
            .draw()?;
        const STRIPS: usize = 120;
        let strip = (range.1 - range.0) / STRIPS as f64;
        legend.draw_series((0..STRIPS).map(|i| {
            let lo = range.0 + i as f64 * strip;
            Rectangle::new(
                [(0.0, lo), (1.0, lo + strip)],
                self.scale.colour(lo + strip / 2.0, range).filled(),
            )
        }))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_round_up_and_the_diverging_one_is_symmetric() {
        assert_eq!(Scale::Diverging.range([-0.7, 0.3].into_iter()), (-0.8, 0.8));
        assert_eq!(Scale::Diverging.range([0.1, -5.2].into_iter()), (-6.0, 6.0));
        assert_eq!(
            Scale::Sequential.range([0.0, 7.9, f64::NAN].into_iter()),
            (0.0, 8.0)
        );
        assert_eq!(Scale::Sequential.range([0.0, 0.0].into_iter()), (0.0, 1.0));
        assert_eq!(nice_ceil(2.0), 2.0);
        assert_eq!(nice_ceil(0.012), 0.015);
        assert_eq!(nice_ceil(9.0), 10.0);
    }

    #[test]
    fn the_diverging_scale_is_white_at_zero_blue_below_and_red_above() {
        let range = (-2.0, 2.0);
        assert_eq!(Scale::Diverging.colour(0.0, range), RGBColor(247, 247, 247));
        assert_eq!(Scale::Diverging.colour(-2.0, range), DIVERGING[0]);
        assert_eq!(Scale::Diverging.colour(-9.0, range), DIVERGING[0]);
        assert_eq!(Scale::Diverging.colour(2.0, range), DIVERGING[10]);
        let cold = Scale::Diverging.colour(-1.0, range);
        let warm = Scale::Diverging.colour(1.0, range);
        assert!(cold.2 > cold.0 && warm.0 > warm.2, "{cold:?} {warm:?}");
        assert_eq!(Scale::Diverging.colour(f64::NAN, range), MISSING);
        assert_eq!(Scale::Sequential.colour(0.0, (0.0, 8.0)), SEQUENTIAL[0]);
        assert_eq!(Scale::Sequential.colour(8.0, (0.0, 8.0)), SEQUENTIAL[8]);
    }

    #[test]
    fn labels_thin_to_stay_readable() {
        assert_eq!(label_step(20.0), 1);
        assert_eq!(label_step(16.0), 1);
        // 30 buildings on ≈ 470 px.
        assert_eq!(label_step(470.0 / 30.0), 2);
        // 100 buildings: every 5th (A, F, K, …).
        assert_eq!(label_step(4.7), 5);
        assert_eq!(label_step(0.001), 1000);
    }
}

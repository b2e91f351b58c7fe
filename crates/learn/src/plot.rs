//! Line plots of learning curves as PNG files, drawn without a display.

use std::path::Path;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// The font for titles, labels and legends, shipped with the program (DejaVu Sans).
const FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// One line of a plot, with an optional band (e.g. the spread over seeds).
#[derive(Clone, Debug, Default)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Line colour, RGB.
    pub color: [u8; 3],
    /// Points (x, y) in order of x.
    pub points: Vec<[f64; 2]>,
    /// Band around the line: (x, low, high); empty for none.
    pub band: Vec<[f64; 3]>,
    /// Drawn dashed (e.g. a reference curve).
    pub dashed: bool,
}

/// Text and axes of a plot.
#[derive(Clone, Debug)]
pub struct PlotSpec<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// Label of the x axis.
    pub x_label: &'a str,
    /// Label of the y axis.
    pub y_label: &'a str,
    /// Image size in pixels.
    pub size: (u32, u32),
}

/// Colours for agents in order (poacher red, ranger blue, UAV green, then others).
pub const AGENT_COLORS: [[u8; 3]; 4] =
    [[200, 60, 60], [60, 60, 200], [40, 160, 40], [120, 120, 120]];

/// A plot that could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw plot {path}: {message}")]
pub struct PlotError {
    /// The file being written.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Registration fails only on a malformed font, which the tests would catch.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Draws `series` into a PNG at `path`, with the legend in a strip below the plot, where
/// it covers no curve whatever the data.
pub fn plot_png(path: &Path, spec: &PlotSpec<'_>, series: &[Series]) -> Result<(), PlotError> {
    let err = |m: String| PlotError {
        path: path.display().to_string(),
        message: m,
    };
    register_font();
    let xs = series.iter().flat_map(|s| {
        s.points
            .iter()
            .map(|p| p[0])
            .chain(s.band.iter().map(|b| b[0]))
    });
    let ys = series.iter().flat_map(|s| {
        s.points
            .iter()
            .map(|p| p[1])
            .chain(s.band.iter().flat_map(|b| [b[1], b[2]]))
    });
    let (x0, x1) = bounds(xs).ok_or_else(|| err("no finite points to plot".into()))?;
    let (y0, y1) = bounds(ys).ok_or_else(|| err("no finite points to plot".into()))?;
    // Padding on both axes keeps the first and last points (and their tick labels) off
    // the frame; a single episode count gets a range around it instead of [x, x + 1].
    let (x_lo, x_hi) = padded(x0, x1, 0.04);
    let (y_lo, y_hi) = padded(y0, y1, 0.08);
    // Episode counts are whole numbers: their ticks are too.
    let x_ticks = Ticks::new(x_lo, x_hi, 7, true);
    let y_ticks = Ticks::new(y_lo, y_hi, 8, false);
    // Drawn beside the target and renamed, so a crash never leaves half a picture.
    let tmp = path.with_file_name(format!(
        ".{}.{}.png",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("plot"),
        std::process::id()
    ));
    {
        let root = BitMapBackend::new(&tmp, spec.size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let legend = Legend::layout(&root, series, spec.size.0).map_err(|e| err(e.to_string()))?;
        let (upper, lower) = root.split_vertically(spec.size.1.saturating_sub(legend.height));
        let mut chart = ChartBuilder::on(&upper)
            .caption(spec.title, ("sans-serif", 22))
            .margin(12)
            .margin_right(24)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(
                TickAxis::new(x_lo, x_hi, x_ticks.clone()),
                TickAxis::new(y_lo, y_hi, y_ticks.clone()),
            )
            .map_err(|e| err(e.to_string()))?;
        let x_label = |v: &f64| x_ticks.label(*v);
        let y_label = |v: &f64| y_ticks.label(*v);
        chart
            .configure_mesh()
            .x_desc(spec.x_label)
            .y_desc(spec.y_label)
            .x_label_formatter(&x_label)
            .y_label_formatter(&y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for s in series {
            let c = RGBColor(s.color[0], s.color[1], s.color[2]);
            if !s.band.is_empty() {
                let mut poly: Vec<(f64, f64)> = s.band.iter().map(|b| (b[0], b[2])).collect();
                poly.extend(s.band.iter().rev().map(|b| (b[0], b[1])));
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled())))
                    .map_err(|e| err(e.to_string()))?;
            }
            let pts: Vec<(f64, f64)> = s.points.iter().map(|p| (p[0], p[1])).collect();
            let style = ShapeStyle::from(&c).stroke_width(2);
            if s.dashed {
                chart.draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))
            } else {
                chart.draw_series(LineSeries::new(pts.clone(), style))
            }
            .map_err(|e| err(e.to_string()))?;
            chart
                .draw_series(pts.iter().map(|&(x, y)| Circle::new((x, y), 3, c.filled())))
                .map_err(|e| err(e.to_string()))?;
        }
        legend.draw(&lower).map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
}

/// `[lo, hi]` widened by `share` of its span on each side; an empty span is widened
/// around its value.
fn padded(lo: f64, hi: f64, share: f64) -> (f64, f64) {
    let pad = if hi > lo {
        (hi - lo) * share
    } else {
        (lo.abs() * 0.2).max(1.0)
    };
    (lo - pad, hi + pad)
}

/// An axis's tick values, multiples of a 1, 2 or 5 step, and the decimals that step needs.
#[derive(Clone, Debug, PartialEq)]
struct Ticks {
    values: Vec<f64>,
    step: f64,
    decimals: usize,
    /// The axis range the ticks lie in.
    range: (f64, f64),
}

impl Ticks {
    /// About `target` ticks inside `[lo, hi]`; with `integer`, a whole-number step.
    fn new(lo: f64, hi: f64, target: usize, integer: bool) -> Self {
        let raw = ((hi - lo) / target.max(1) as f64).max(f64::MIN_POSITIVE);
        let magnitude = 10f64.powf(raw.log10().floor());
        // The nice number nearest the raw step: 1, 2 or 5 times a power of ten.
        let mut step = magnitude
            * match raw / magnitude {
                r if r < 1.5 => 1.0,
                r if r < 3.0 => 2.0,
                r if r < 7.0 => 5.0,
                _ => 10.0,
            };
        if integer {
            step = step.max(1.0).round();
        }
        let decimals = if step >= 1.0 {
            0
        } else {
            // The nudge keeps a step of 0.1 whose log is -1.0000000001 at one decimal.
            (-(step.log10() + 1e-9).floor()).clamp(0.0, 12.0) as usize
        };
        // Each tick is k * step with an integer k, so zero is exactly 0 (never -0.0 or
        // -1e-17) and every label is what the grid line means.
        let first = (lo / step).ceil() as i64;
        let last = (hi / step).floor() as i64;
        let values = (first..=last).map(|k| k as f64 * step).collect();
        Self {
            values,
            step,
            decimals,
            range: (lo, hi),
        }
    }

    /// The points half way between ticks (and beyond the outer ones, inside the axis),
    /// for the light grid lines.
    fn halves(&self) -> Vec<f64> {
        let (lo, hi) = self.range;
        let last = self.values.last().map(|v| v + self.step / 2.0);
        self.values
            .iter()
            .map(|v| v - self.step / 2.0)
            .chain(last)
            .filter(|v| (lo..=hi).contains(v))
            .collect()
    }

    /// A tick's text: its decimals only, and never a negative zero.
    fn label(&self, v: f64) -> String {
        let text = format!("{v:.*}", self.decimals);
        match text.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
            _ => text,
        }
    }
}

/// An axis over `[lo, hi]` whose grid lines are exactly `ticks` (bold) and the points
/// half way between them (light), instead of plotters' own choice.
struct TickAxis {
    inner: RangedCoordf64,
    ticks: Ticks,
}

impl TickAxis {
    fn new(lo: f64, hi: f64, ticks: Ticks) -> Self {
        Self {
            inner: (lo..hi).into(),
            ticks,
        }
    }
}

impl Ranged for TickAxis {
    // Labels come from `Ticks::label` through the mesh's formatters; this only satisfies
    // the mesh's bound.
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.ticks.halves()
        } else {
            self.ticks.values.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// The legend: one entry per labelled series, in rows centred under the plot.
struct Legend<'a> {
    /// Each row's entries: the series and its x offset in the strip.
    rows: Vec<Vec<(&'a Series, i32)>>,
    /// Each row's width, for centring.
    widths: Vec<i32>,
    /// The strip's height in pixels (0 with no labels).
    height: u32,
    /// The image's width.
    width: u32,
}

/// Legend text size, the length of an entry's line sample and the gaps around entries.
const LEGEND_FONT: u32 = 14;
const LEGEND_SAMPLE: i32 = 28;
const LEGEND_ROW: i32 = 22;
const LEGEND_GAP: i32 = 26;

impl<'a> Legend<'a> {
    /// Lays the entries out in rows no wider than `width` (less the margins).
    fn layout<DB: DrawingBackend>(
        area: &DrawingArea<DB, plotters::coord::Shift>,
        series: &'a [Series],
        width: u32,
    ) -> Result<Self, DrawingAreaErrorKind<DB::ErrorType>> {
        let style = TextStyle::from(("sans-serif", LEGEND_FONT).into_font());
        let room = width as i32 - 24;
        let mut rows: Vec<Vec<(&Series, i32)>> = Vec::new();
        let mut widths: Vec<i32> = Vec::new();
        for s in series.iter().filter(|s| !s.label.is_empty()) {
            let (text_w, _) = area.estimate_text_size(&s.label, &style)?;
            let entry = LEGEND_SAMPLE + 6 + text_w as i32;
            match (rows.last_mut(), widths.last_mut()) {
                (Some(row), Some(w)) if *w + LEGEND_GAP + entry <= room => {
                    row.push((s, *w + LEGEND_GAP));
                    *w += LEGEND_GAP + entry;
                }
                _ => {
                    rows.push(vec![(s, 0)]);
                    widths.push(entry);
                }
            }
        }
        let height = if rows.is_empty() {
            0
        } else {
            (rows.len() as i32 * LEGEND_ROW + 10) as u32
        };
        Ok(Self {
            rows,
            widths,
            height,
            width,
        })
    }

    /// Draws the entries into the strip `area` below the plot.
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let text = ("sans-serif", LEGEND_FONT)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center));
        for (r, (row, w)) in self.rows.iter().zip(&self.widths).enumerate() {
            let left = ((self.width as i32 - w) / 2).max(0);
            let y = 4 + r as i32 * LEGEND_ROW + LEGEND_ROW / 2;
            for &(s, offset) in row {
                let x = left + offset;
                let c = RGBColor(s.color[0], s.color[1], s.color[2]);
                if !s.band.is_empty() {
                    area.draw(&Rectangle::new(
                        [(x, y - 6), (x + LEGEND_SAMPLE, y + 6)],
                        c.mix(0.18).filled(),
                    ))?;
                }
                let line = ShapeStyle::from(&c).stroke_width(2);
                // A dashed series gets dashes in its sample: 8 on, 5 off, as on the plot.
                let dashes: Vec<(i32, i32)> = if s.dashed {
                    (0..LEGEND_SAMPLE)
                        .step_by(13)
                        .map(|a| (a, (a + 8).min(LEGEND_SAMPLE)))
                        .collect()
                } else {
                    vec![(0, LEGEND_SAMPLE)]
                };
                for (a, b) in dashes {
                    area.draw(&PathElement::new(vec![(x + a, y), (x + b, y)], line))?;
                }
                area.draw(&Circle::new((x + LEGEND_SAMPLE / 2, y), 3, c.filled()))?;
                area.draw(&Text::new(
                    s.label.as_str(),
                    (x + LEGEND_SAMPLE + 6, y),
                    text.clone(),
                ))?;
            }
        }
        Ok(())
    }
}

fn bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_png_with_lines_and_a_band() {
        let dir = std::env::temp_dir().join(format!("plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("curve.png");
        let line = Series {
            label: "agent_0".into(),
            color: AGENT_COLORS[0],
            points: vec![[1000.0, -36.0], [2000.0, -28.0], [3000.0, -6.5]],
            band: vec![
                [1000.0, -38.0, -34.0],
                [2000.0, -30.0, -26.0],
                [3000.0, -7.0, -6.0],
            ],
            dashed: false,
        };
        let reference = Series {
            label: "original".into(),
            color: [0, 0, 0],
            points: vec![[1000.0, -35.0], [3000.0, -6.4]],
            dashed: true,
            ..Default::default()
        };
        let spec = PlotSpec {
            title: "simple",
            x_label: "episodes",
            y_label: "mean episode reward",
            size: (800, 500),
        };
        plot_png(&p, &spec, &[line, reference]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let img = tiny_skia_free_png_size(&bytes);
        assert_eq!(img, (800, 500));
        let empty = plot_png(&dir.join("e.png"), &spec, &[]).unwrap_err();
        assert!(empty.to_string().contains("e.png"), "{empty}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn episode_ticks_are_whole_numbers_inside_the_padded_axis() {
        let (lo, hi) = padded(500.0, 3000.0, 0.04);
        assert!(lo < 500.0 && hi > 3000.0, "the last point is off the frame");
        let t = Ticks::new(lo, hi, 7, true);
        assert_eq!(t.values, [500.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0]);
        let labels: Vec<String> = t.values.iter().map(|v| t.label(*v)).collect();
        assert_eq!(labels, ["500", "1000", "1500", "2000", "2500", "3000"]);
        // One block: a range around it, still whole numbers, not 500.0 .. 501.0.
        let (lo, hi) = padded(500.0, 500.0, 0.04);
        let t = Ticks::new(lo, hi, 7, true);
        assert!(t.values.contains(&500.0), "{t:?}");
        for v in &t.values {
            assert_eq!(v.fract(), 0.0, "{t:?}");
            assert!(!t.label(*v).contains('.'), "{}", t.label(*v));
        }
        // A tiny episode range cannot get fractional ticks either.
        let t = Ticks::new(0.5, 3.5, 7, true);
        assert_eq!(t.values, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn value_ticks_have_one_precision_and_no_negative_zero() {
        let t = Ticks::new(-0.09, 0.09, 8, false);
        assert_eq!(t.step, 0.02);
        let labels: Vec<String> = t.values.iter().map(|v| t.label(*v)).collect();
        assert_eq!(
            labels,
            [
                "-0.08", "-0.06", "-0.04", "-0.02", "0.00", "0.02", "0.04", "0.06", "0.08"
            ]
        );
        assert_eq!(t.label(-1e-17), "0.00");
        assert_eq!(t.label(-0.0), "0.00");
        let t = Ticks::new(-37.0, -5.0, 8, false);
        assert_eq!(t.step, 5.0);
        assert_eq!(t.label(-35.0), "-35");
        let t = Ticks::new(0.0, 1.0, 8, false);
        assert_eq!((t.step, t.label(0.1)), (0.1, "0.1".to_string()));
        assert!(t.halves().iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn the_legend_gets_a_strip_of_its_own_and_wraps_into_rows() {
        let mut buf = vec![0u8; 800 * 500 * 3];
        let area = BitMapBackend::with_buffer(&mut buf, (800, 500)).into_drawing_area();
        register_font();
        let series: Vec<Series> = (0..6)
            .map(|i| Series {
                label: format!("agent {i}: mean of 3 seeds, band min-max"),
                points: vec![[0.0, 0.0]],
                ..Default::default()
            })
            .chain(std::iter::once(Series {
                points: vec![[0.0, 0.0]],
                ..Default::default()
            }))
            .collect();
        let legend = Legend::layout(&area, &series, 800).unwrap();
        assert!(legend.rows.len() >= 2, "long labels wrap");
        assert_eq!(legend.rows.iter().map(Vec::len).sum::<usize>(), 6);
        assert!(legend.widths.iter().all(|w| *w <= 800 - 24));
        assert_eq!(legend.height, legend.rows.len() as u32 * 22 + 10);
        let unlabelled = Legend::layout(&area, &series[6..], 800).unwrap();
        assert_eq!(unlabelled.height, 0, "no labels, no strip");
    }

    /// Width and height from a PNG's IHDR chunk.
    fn tiny_skia_free_png_size(png: &[u8]) -> (u32, u32) {
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        (w, h)
    }
}

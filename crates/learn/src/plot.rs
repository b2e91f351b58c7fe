//! Line plots of learning curves as PNG files, drawn without a display.

use std::path::Path;

use plotters::prelude::*;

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

/// Draws `series` into a PNG at `path`.
pub fn plot_png(path: &Path, spec: &PlotSpec<'_>, series: &[Series]) -> Result<(), PlotError> {
    plot_png_with_legend(path, spec, series, LegendPosition::LowerRight)
}

/// Where the legend box sits inside the plot area.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LegendPosition {
    /// Top right corner.
    UpperRight,
    /// Right edge, half way up.
    MiddleRight,
    /// Bottom right corner.
    #[default]
    LowerRight,
}

/// [`plot_png`] with the legend at `legend`, for plots whose lower right corner holds data.
pub fn plot_png_with_legend(
    path: &Path,
    spec: &PlotSpec<'_>,
    series: &[Series],
    legend: LegendPosition,
) -> Result<(), PlotError> {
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
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    // Drawn beside the target and renamed, so a crash never leaves half a picture.
    let tmp = path.with_file_name(format!(
        ".{}.{}.png",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("plot"),
        std::process::id()
    ));
    {
        let root = BitMapBackend::new(&tmp, spec.size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(spec.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1.max(x0 + 1.0), (y0 - pad)..(y1 + pad))
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(spec.x_label)
            .y_desc(spec.y_label)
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
            let drawn = if s.dashed {
                chart.draw_series(DashedLineSeries::new(pts.clone(), 8, 5, style))
            } else {
                chart.draw_series(LineSeries::new(pts.clone(), style))
            }
            .map_err(|e| err(e.to_string()))?;
            drawn
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            chart
                .draw_series(pts.iter().map(|&(x, y)| Circle::new((x, y), 3, c.filled())))
                .map_err(|e| err(e.to_string()))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(match legend {
                LegendPosition::UpperRight => SeriesLabelPosition::UpperRight,
                LegendPosition::MiddleRight => SeriesLabelPosition::MiddleRight,
                LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
            })
            .draw()
            .map_err(|e| err(e.to_string()))?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))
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
            label: "agent 0".into(),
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

    /// Width and height from a PNG's IHDR chunk.
    fn tiny_skia_free_png_size(png: &[u8]) -> (u32, u32) {
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        (w, h)
    }
}

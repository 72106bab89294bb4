//! Small PNG line plots for reports (plotters' bitmap backend, 800 × 600).
//!
//! Text (title, axis labels, tick labels, legend) needs a TrueType/OpenType font, which plotters'
//! `ab_glyph` backend does not bring along. The first plot looks for one, in this order:
//! 1. the file named by the `POROUS_SPH_FONT` environment variable;
//! 2. common sans-serif files (DejaVu, Liberation, Noto, FreeFont) under `/usr/share/fonts`;
//! 3. any other `.ttf`/`.otf` file under the usual font directories, regular sans faces first.
//!
//! It registers the first one that parses as plotters' `"sans-serif"`. Without a usable font, or
//! if drawing text fails for any other reason, the plot is drawn again without any text (lines,
//! markers, axes and grid only) instead of failing.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::Context;
use plotters::coord::combinators::{LogCoord, WithKeyPoints};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Image size in pixels.
const SIZE: (u32, u32) = (800, 600);
/// Font family name under which the found font is registered.
const FONT_FAMILY: &str = "sans-serif";
/// Environment variable naming a font file to use.
const FONT_ENV: &str = "POROUS_SPH_FONT";
/// Fraction of the data range added on each side of an axis.
const MARGIN: f64 = 0.05;
/// Most font files tried (each parsed font stays in memory for the process lifetime).
const MAX_FONT_ATTEMPTS: usize = 8;
/// Line colours, cycled over the series (Tableau 10).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One line of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry (an empty label gets no legend entry).
    pub label: String,
    /// Points `(x, y)` in drawing order. Non-finite points, and points that are not positive on
    /// a logarithmic axis, are left out.
    pub points: Vec<(f64, f64)>,
}

/// Draws `series` as lines with point markers into an 800 × 600 PNG at `path` (replacing it).
///
/// Axis ranges cover all drawable points with a 5 % margin (in decades on logarithmic axes); a
/// single value gets a range around it, and no drawable points at all give 0..1 (1..10 on a
/// logarithmic axis). Text is drawn when a font is available (see the module doc), otherwise the
/// plot has no text.
///
/// # Errors
/// When the PNG cannot be written (for example, the directory does not exist).
pub fn plot_xy(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_x: bool,
    log_y: bool,
) -> anyhow::Result<()> {
    let plot = Plot {
        title,
        x_label,
        y_label,
        series,
        log_x,
        log_y,
    };
    if ensure_font() && plot.draw(path, Some(FONT_FAMILY)).is_ok() {
        return Ok(());
    }
    plot.draw(path, None)
        .with_context(|| format!("writing plot {}", path.display()))
}

/// Everything [`plot_xy`] draws, so that it can be drawn twice (with and without text).
struct Plot<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    series: &'a [Series],
    log_x: bool,
    log_y: bool,
}

impl Plot<'_> {
    /// Points of series `s` that can be drawn on the chosen axes.
    fn drawable(&self, s: &Series) -> Vec<(f64, f64)> {
        s.points
            .iter()
            .copied()
            .filter(|&(x, y)| {
                x.is_finite()
                    && y.is_finite()
                    && (!self.log_x || x > 0.0)
                    && (!self.log_y || y > 0.0)
            })
            .collect()
    }

    /// Draws the plot with text in `font`, or without any text when `font` is `None`.
    fn draw(&self, path: &Path, font: Option<&str>) -> anyhow::Result<()> {
        let points: Vec<Vec<(f64, f64)>> = self.series.iter().map(|s| self.drawable(s)).collect();
        let x = axis_range(points.iter().flatten().map(|p| p.0), self.log_x);
        let y = axis_range(points.iter().flatten().map(|p| p.1), self.log_y);

        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        match (self.log_x, self.log_y) {
            (false, false) => self.chart(&root, font, &points, x, y)?,
            (true, false) => self.chart(&root, font, &points, log_axis(x), y)?,
            (false, true) => self.chart(&root, font, &points, x, log_axis(y))?,
            (true, true) => self.chart(&root, font, &points, log_axis(x), log_axis(y))?,
        }
        root.present()?;
        Ok(())
    }

    fn chart<X, Y>(
        &self,
        root: &DrawingArea<BitMapBackend<'_>, Shift>,
        font: Option<&str>,
        points: &[Vec<(f64, f64)>],
        x_spec: X,
        y_spec: Y,
    ) -> anyhow::Result<()>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: ValueFormatter<f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        let mut builder = ChartBuilder::on(root);
        builder.margin(20);
        if let Some(font) = font {
            builder
                .caption(self.title, (font, 24))
                .x_label_area_size(50)
                .y_label_area_size(80);
        }
        let mut chart = builder.build_cartesian_2d(x_spec, y_spec)?;

        let mut mesh = chart.configure_mesh();
        mesh.x_labels(8)
            .y_labels(8)
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(205, 205, 205));
        if let Some(font) = font {
            mesh.x_desc(self.x_label)
                .y_desc(self.y_label)
                .label_style((font, 15))
                .axis_desc_style((font, 17))
                .x_label_formatter(&|v| format_tick(*v))
                .y_label_formatter(&|v| format_tick(*v));
        }
        mesh.draw()?;

        let mut legend = false;
        for (i, (s, pts)) in self.series.iter().zip(points).enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let line =
                chart.draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?;
            if font.is_some() && !s.label.is_empty() {
                legend = true;
                line.label(s.label.as_str()).legend(move |(x, y)| {
                    EmptyElement::at((x + 10, y))
                        + PathElement::new(vec![(-10, 0), (10, 0)], color.stroke_width(2))
                        + Circle::new((0, 0), 3, color.filled())
                });
            }
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        if let (Some(font), true) = (font, legend) {
            chart
                .configure_series_labels()
                .label_font((font, 15))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()?;
        }
        Ok(())
    }
}

/// Range of an axis over `values` with margins; see [`plot_xy`].
fn axis_range(values: impl Iterator<Item = f64>, log: bool) -> Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo > hi {
        return if log { 1.0..10.0 } else { 0.0..1.0 };
    }
    if log {
        let padded = padded(lo.log10(), hi.log10(), 0.5);
        10f64.powf(padded.start)..10f64.powf(padded.end)
    } else {
        let half = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        padded(lo, hi, half)
    }
}

/// A logarithmic axis over `range` (positive) with readable ticks: plotters' own log ticks label
/// every minor tick (labels collide) and give none when the range holds no power of ten.
fn log_axis(range: Range<f64>) -> WithKeyPoints<LogCoord<f64>> {
    let (bold, light) = log_ticks(range.start, range.end);
    range
        .log_scale()
        .with_key_points(bold)
        .with_light_points(light)
}

/// Labelled and minor tick values of a logarithmic axis over `lo..hi` (0 < lo < hi):
/// every k-th power of ten over many decades, 1-2-5 over a few, 1…9 within one, and
/// linear ticks when even that gives fewer than two labels.
fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let decades = (hi / lo).log10();
    let first = lo.log10().floor() as i32;
    let last = hi.log10().ceil() as i32;
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let values = |mantissas: &[f64], step: usize| -> Vec<f64> {
        (first..=last)
            .step_by(step)
            .flat_map(|e| mantissas.iter().map(move |m| m * 10f64.powi(e)))
            .filter(inside)
            .collect()
    };
    const ALL: [f64; 9] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
    if decades > 4.0 {
        let step = (decades / 8.0).ceil().max(1.0) as usize;
        let light = if step == 1 {
            values(&ALL, 1)
        } else {
            values(&[1.0], 1)
        };
        return (values(&[1.0], step), light);
    }
    let bold = if decades > 0.7 {
        values(&[1.0, 2.0, 5.0], 1)
    } else {
        values(&ALL, 1)
    };
    if bold.len() >= 2 {
        return (bold, values(&ALL, 1));
    }
    (linear_ticks(lo, hi), Vec::new())
}

/// About five evenly spaced ticks at 1-2-5 steps inside `lo..hi`.
fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let raw = (hi - lo) / 5.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let start = (lo / step).ceil() as i64;
    let end = (hi / step).floor() as i64;
    (start..=end).map(|k| k as f64 * step).collect()
}

/// `lo..hi` widened by [`MARGIN`] of its length on each side, or by `half_width` around a
/// single value.
fn padded(lo: f64, hi: f64, half_width: f64) -> Range<f64> {
    let span = hi - lo;
    if span > 1e-12 * lo.abs().max(hi.abs()) && span.is_finite() {
        lo - MARGIN * span..hi + MARGIN * span
    } else {
        lo - half_width..hi + half_width
    }
}

/// Tick label: up to 4 significant digits, exponent notation for very small or large values.
fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".to_owned()
    } else if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.2e}");
        // 1.00e-5 → 1e-5, 2.50e3 → 2.5e3
        match s.split_once('e') {
            Some((mantissa, exp)) if mantissa.contains('.') => {
                let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
                format!("{mantissa}e{exp}")
            }
            _ => s,
        }
    } else {
        let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_owned()
        } else {
            s
        }
    }
}

/// Finds and registers a font once per process; whether text can be drawn.
fn ensure_font() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        font_candidates()
            .into_iter()
            .filter_map(|path| std::fs::read(path).ok())
            .take(MAX_FONT_ATTEMPTS)
            .any(|bytes| {
                // plotters keeps fonts for the process lifetime and needs 'static bytes.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, bytes).is_ok()
            })
    })
}

/// Font files to try, best first (see the module doc).
fn font_candidates() -> Vec<PathBuf> {
    const PREFERRED: [&str; 6] = [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
        "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    ];
    let mut candidates: Vec<PathBuf> = std::env::var_os(FONT_ENV)
        .map(PathBuf::from)
        .into_iter()
        .collect();
    candidates.extend(PREFERRED.iter().map(PathBuf::from).filter(|p| p.is_file()));

    let mut dirs = vec![
        PathBuf::from("/usr/share/fonts"),
        PathBuf::from("/usr/local/share/fonts"),
    ];
    if let Some(home) = std::env::var_os("HOME") {
        dirs.push(Path::new(&home).join(".local/share/fonts"));
        dirs.push(Path::new(&home).join(".fonts"));
    }
    let mut found = Vec::new();
    for dir in dirs {
        collect_fonts(&dir, 4, &mut found);
    }
    // Regular sans faces first, then by path, so the choice is the same on every run.
    found.sort_by_key(|p| {
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        let styled = [
            "bold",
            "italic",
            "oblique",
            "mono",
            "condensed",
            "light",
            "serif",
        ]
        .iter()
        .any(|s| name.contains(s));
        (styled, !name.contains("sans"), p.clone())
    });
    candidates.extend(found);
    candidates
}

/// Appends `.ttf` and `.otf` files under `dir` (at most `depth` levels deep) to `out`.
fn collect_fonts(dir: &Path, depth: u32, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            if depth > 0 {
                collect_fonts(&path, depth - 1, out);
            }
        } else if path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("ttf") || e.eq_ignore_ascii_case("otf"))
        {
            out.push(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> Self {
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            let dir = std::env::temp_dir().join(format!(
                "porous_sph_plot_{name}_{}_{nanos}",
                std::process::id()
            ));
            std::fs::create_dir_all(&dir).unwrap();
            Self(dir)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn decode_png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap());
        (be(&bytes[16..20]), be(&bytes[20..24]))
    }

    fn series() -> Vec<Series> {
        vec![
            Series {
                label: "error".into(),
                points: (1..=20)
                    .map(|i| (i as f64 * 1e-4, 1.0 / i as f64))
                    .collect(),
            },
            Series {
                label: "single".into(),
                points: vec![(5e-4, 0.3)],
            },
            Series {
                label: String::new(),
                points: vec![(f64::NAN, 1.0), (0.0, -1.0), (1e-3, 0.05)],
            },
        ]
    }

    #[test]
    fn plot_xy_writes_800_by_600_png_for_every_axis_kind() {
        let dir = TempDir::new("axes");
        for (log_x, log_y) in [(false, false), (true, false), (false, true), (true, true)] {
            let path = dir.0.join(format!("plot_{log_x}_{log_y}.png"));
            plot_xy(
                &path,
                "Convergence",
                "dt [s]",
                "error",
                &series(),
                log_x,
                log_y,
            )
            .unwrap();
            assert_eq!(decode_png_size(&path), SIZE);
        }
    }

    #[test]
    fn plot_xy_handles_single_points_and_empty_input() {
        let dir = TempDir::new("degenerate");
        let one = [Series {
            label: "one".into(),
            points: vec![(2.0, 3.0)],
        }];
        let zero = [Series {
            label: "zero".into(),
            points: vec![(0.0, 0.0)],
        }];
        for (name, s) in [("one", &one[..]), ("zero", &zero[..]), ("none", &[][..])] {
            for log in [false, true] {
                let path = dir.0.join(format!("{name}_{log}.png"));
                plot_xy(&path, name, "x", "y", s, log, log).unwrap();
                assert_eq!(decode_png_size(&path), SIZE);
            }
        }
    }

    #[test]
    fn plot_without_text_draws_and_a_missing_font_is_an_error_not_a_panic() {
        let dir = TempDir::new("fonts");
        let plot = Plot {
            title: "t",
            x_label: "x",
            y_label: "y",
            series: &series(),
            log_x: true,
            log_y: false,
        };
        let path = dir.0.join("no_text.png");
        plot.draw(&path, None).unwrap();
        assert_eq!(decode_png_size(&path), SIZE);
        assert!(plot
            .draw(&dir.0.join("bad.png"), Some("no-such-font-family"))
            .is_err());
    }

    #[test]
    fn plot_into_a_missing_directory_is_an_error() {
        let dir = TempDir::new("missing");
        let path = dir.0.join("no/such/dir/plot.png");
        assert!(plot_xy(&path, "t", "x", "y", &series(), false, false).is_err());
    }

    #[test]
    fn ranges_have_margins_and_survive_degenerate_data() {
        let r = axis_range([0.0, 10.0].into_iter(), false);
        assert!((r.start + 0.5).abs() < 1e-12 && (r.end - 10.5).abs() < 1e-12);
        assert_eq!(axis_range([3.0].into_iter(), false), 2.7..3.3);
        assert_eq!(axis_range([0.0].into_iter(), false), -1.0..1.0);
        assert_eq!(axis_range(std::iter::empty(), true), 1.0..10.0);
        let r = axis_range([1e-3, 1e1].into_iter(), true);
        assert!((r.start.log10() + 3.2).abs() < 1e-9 && (r.end.log10() - 1.2).abs() < 1e-9);
        let r = axis_range([100.0].into_iter(), true);
        assert!((r.start.log10() - 1.5).abs() < 1e-9 && (r.end.log10() - 2.5).abs() < 1e-9);
    }

    #[test]
    fn log_ticks_are_few_and_inside_the_range() {
        let (bold, light) = log_ticks(1e-4 * 0.85, 2e-3 * 1.2);
        assert_eq!(bold.len(), 5, "{bold:?}"); // 1e-4 2e-4 5e-4 1e-3 2e-3
        assert!(light.len() > bold.len());
        let (bold, _) = log_ticks(1e-9, 1e3);
        assert!(bold.len() <= 9, "{bold:?}");
        let (bold, _) = log_ticks(2.1, 2.9);
        assert!(
            bold.len() >= 2 && bold.iter().all(|v| (2.1..=2.9).contains(v)),
            "{bold:?}"
        );
        let (bold, _) = log_ticks(3.0, 30.0);
        assert!(bold.contains(&10.0) && bold.contains(&5.0), "{bold:?}");
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(format_tick(0.0), "0");
        assert_eq!(format_tick(0.25), "0.25");
        assert_eq!(format_tick(1.0 / 3.0), "0.3333");
        assert_eq!(format_tick(1500.0), "1500");
        assert_eq!(format_tick(1e-5), "1e-5");
        assert_eq!(format_tick(2.5e6), "2.5e6");
        assert_eq!(format_tick(-0.5), "-0.5");
    }
}

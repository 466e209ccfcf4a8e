//! PNG plots of an evaluation, drawn with plotters into memory and encoded with `png`, so
//! the caller can write them atomically and nothing is left half-written on error.
//!
//! Text is rendered with ab_glyph from a DejaVu Sans Mono font compiled into the binary
//! (`fonts/`, Bitstream Vera licence): no system fonts or fontconfig are needed, on CI or
//! anywhere else.

use std::sync::Once;

use anyhow::anyhow;
use plotters::coord::ranged1d::AsRangedCoord;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;
use rlsysid_core::uncertainty::calibration::z_for;
use rlsysid_core::Episode;

use super::{EvalReport, NamedModel, PredictedRollout};

static FONT: &[u8] = include_bytes!("fonts/DejaVuSansMono.ttf");
static REGISTER: Once = Once::new();
pub(crate) const FONT_NAME: &str = "sans-serif";

pub(crate) fn font() {
    REGISTER.call_once(|| {
        // the bytes are a valid TrueType font compiled in; a failure would only leave
        // text undrawn, which the PNG tests would not catch, so panic loudly instead
        plotters::style::register_font(FONT_NAME, FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the bundled font does not parse"));
    });
}

/// Line colours, one per model (colour-blind-safe Okabe–Ito palette).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
];

/// Trivial predictors' colours (greys, so they read as references, not as models), drawn
/// dashed.
pub const TRIVIAL_PALETTE: [RGBColor; 2] = [RGBColor(60, 60, 60), RGBColor(150, 150, 150)];

fn colour(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing the plot: {e}")
}

/// Encodes an RGB8 buffer as PNG.
pub fn encode_png(rgb: &[u8], w: u32, h: u32) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header()?;
        wr.write_image_data(rgb)?;
        wr.finish()?;
    }
    Ok(out)
}

/// What plotters fails with on the bitmap backend.
pub(crate) type BitMapError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Draws on a white `w` × `h` canvas and encodes it as PNG: the one place a plot's font,
/// bitmap and encoding are set up. `err` names the plot in plotters' own errors.
pub(crate) fn canvas(
    (w, h): (u32, u32),
    err: fn(BitMapError) -> anyhow::Error,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<Vec<u8>> {
    font();
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)?;
    }
    encode_png(&buf, w, h)
}

/// A chart on the x range `X` and y range `Y`.
type Chart<'a, DB, X, Y> =
    ChartContext<'a, DB, Cartesian2d<<X as AsRangedCoord>::CoordDescType, <Y as AsRangedCoord>::CoordDescType>>;

/// A chart with a caption above it, in the plots' margins, on the x range `x` and y range
/// `y`; `y_area` is the width of the y labels' area.
fn captioned<'a, DB: DrawingBackend, X: AsRangedCoord, Y: AsRangedCoord>(
    root: &'a DrawingArea<DB, Shift>,
    caption: String,
    y_area: u32,
    x: X,
    y: Y,
) -> DrawResult<Chart<'a, DB, X, Y>, DB> {
    ChartBuilder::on(root)
        .caption(caption, (FONT_NAME, 22))
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(y_area)
        .build_cartesian_2d(x, y)
}

/// The legend of every plot: the series' labels at `position`, on a light box with a black
/// border, in the font at `size`.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    size: u32,
) -> DrawResult<(), DB> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT_NAME, size))
        .draw()
}

/// A legend entry: a short line of style `s`.
fn legend_line(s: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], s)
}

/// A legend entry: a short dashed line of style `s`.
fn legend_dashed(s: ShapeStyle) -> impl Fn((i32, i32)) -> DashedPathElement<std::vec::IntoIter<(i32, i32)>, i32> {
    move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, s)
}

/// The y axis of an RMSE-vs-h plot: linear from 0, or logarithmic (log10 plotted, labels
/// in RMSE) where the means spread over more than a factor of 20, so that a model that
/// diverges does not flatten every other curve; on the log axis, values are floored at
/// half the smallest mean.
#[derive(Clone, Copy, Debug)]
pub(crate) struct YAxis {
    /// The largest mean + std of a banded line and mean of a plain one (at least 1e-6).
    pub top: f64,
    log: bool,
    floor: f64,
}

impl YAxis {
    /// The axis for lines with a band (`banded`: mean and std) and without (`plain`:
    /// means); only positive finite means count towards the spread.
    pub fn fit<B, P>(banded: B, plain: P) -> YAxis
    where
        B: Iterator<Item = (f64, f64)> + Clone,
        P: Iterator<Item = f64> + Clone,
    {
        let top = banded
            .clone()
            .map(|(m, s)| m + s)
            .chain(plain.clone())
            .fold(0.0f64, f64::max)
            .max(1e-6);
        let means = || {
            banded
                .clone()
                .map(|(m, _)| m)
                .chain(plain.clone())
                .filter(|v| *v > 0.0 && v.is_finite())
        };
        let bottom = means().fold(f64::INFINITY, f64::min).min(top);
        let log = means().fold(0.0f64, f64::max) / bottom > 20.0;
        YAxis {
            top,
            log,
            floor: bottom / 2.0,
        }
    }

    /// Where `v` is plotted.
    fn at(self, v: f64) -> f64 {
        if self.log {
            v.max(self.floor).log10()
        } else {
            v
        }
    }

    fn range(self) -> std::ops::Range<f64> {
        if self.log {
            self.floor.log10()..self.top.log10() + 0.05
        } else {
            0.0..self.top * 1.08
        }
    }

    fn label(self, v: f64) -> String {
        if self.log {
            format!("{:.3}", 10f64.powf(v))
        } else {
            format!("{v:.2}")
        }
    }
}

/// A line of an RMSE-vs-h plot with a band of ± one standard deviation (clipped at 0):
/// (h, mean, std) per point.
pub(crate) struct BandedLine {
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
}

impl BandedLine {
    /// The line of the (mean, std) `at` each of `horizons` where it has one.
    pub fn over(label: String, horizons: &[usize], at: impl Fn(usize) -> Option<(f64, f64)>) -> BandedLine {
        let points = horizons
            .iter()
            .filter_map(|&h| at(h).map(|(m, s)| (h as f64, m, s)))
            .collect();
        BandedLine { label, points }
    }
}

/// A trivial predictor's dashed grey line of an RMSE-vs-h plot: (h, mean) per point.
pub(crate) struct DashedLine {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

impl DashedLine {
    /// The trivial predictor `name`'s line of the mean `at` each of `horizons` where it
    /// has one, labelled `NAME (trivial)`.
    pub fn trivial(name: &str, horizons: &[usize], at: impl Fn(usize) -> Option<f64>) -> DashedLine {
        let points = horizons.iter().filter_map(|&h| at(h).map(|m| (h as f64, m))).collect();
        DashedLine {
            label: format!("{name} (trivial)"),
            points,
        }
    }
}

/// An RMSE-vs-h plot: the banded lines in the palette's colours, the dashed ones in
/// greys, on a log x axis over `horizons` and the y axis `y` ([`YAxis::fit`] on the same
/// values).
pub(crate) struct RmseVsH<'a> {
    pub caption: String,
    pub horizons: &'a [usize],
    pub y: YAxis,
    /// The y axis's description where it is logarithmic.
    pub log_y_desc: &'static str,
    /// The opacity of the bands.
    pub band_alpha: f64,
    pub lines: Vec<BandedLine>,
    pub dashed: Vec<DashedLine>,
    /// Whether the dashed lines' points are marked with crosses.
    pub dashed_marks: bool,
}

/// Draws an [`RmseVsH`] (960 × 600); `err` names the plot in plotters' own errors.
pub(crate) fn rmse_vs_h(p: &RmseVsH, err: fn(BitMapError) -> anyhow::Error) -> anyhow::Result<Vec<u8>> {
    canvas((960, 600), err, |root| {
        let hmin = *p.horizons.iter().min().unwrap_or(&1) as f64;
        let hmax = *p.horizons.iter().max().unwrap_or(&1) as f64;
        let (x0, x1) = if hmax > hmin {
            (hmin / 1.1, hmax * 1.1)
        } else {
            (hmin / 2.0, hmin * 2.0)
        };
        let y = p.y;
        let mut chart = captioned(root, p.caption.clone(), 70, (x0..x1).log_scale(), y.range()).map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("rollout length h (log scale)")
            .y_desc(if y.log { p.log_y_desc } else { "RMSE (scaled targets)" })
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| y.label(*v))
            .label_style((FONT_NAME, 15))
            .draw()
            .map_err(err)?;
        for (k, l) in p.lines.iter().enumerate() {
            let c = colour(k);
            let mut band: Vec<(f64, f64)> = l.points.iter().map(|&(h, m, s)| (h, y.at(m + s))).collect();
            band.extend(l.points.iter().rev().map(|&(h, m, s)| (h, y.at((m - s).max(0.0)))));
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(p.band_alpha))))
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    l.points.iter().map(|&(h, m, _)| (h, y.at(m))),
                    c.stroke_width(3),
                ))
                .map_err(err)?
                .label(l.label.as_str())
                .legend(legend_line(c.stroke_width(3)));
            chart
                .draw_series(
                    l.points
                        .iter()
                        .map(|&(h, m, _)| Circle::new((h, y.at(m)), 4, c.filled())),
                )
                .map_err(err)?;
        }
        for (k, l) in p.dashed.iter().enumerate() {
            let c = TRIVIAL_PALETTE[k % TRIVIAL_PALETTE.len()];
            let pts: Vec<(f64, f64)> = l.points.iter().map(|&(h, m)| (h, y.at(m))).collect();
            chart
                .draw_series(DashedLineSeries::new(pts.clone(), 12, 7, c.stroke_width(3)))
                .map_err(err)?
                .label(l.label.as_str())
                .legend(legend_dashed(c.stroke_width(3)));
            if p.dashed_marks {
                chart
                    .draw_series(pts.iter().map(|&p| Cross::new(p, 5, c.stroke_width(2))))
                    .map_err(err)?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft, 16).map_err(err)?;
        Ok(())
    })
}

/// RMSE (mean over episodes) against h on a log x axis, one line per model with a band of
/// ± one standard deviation over episodes (clipped at 0), and one dashed grey line (no
/// band) per trivial predictor; the y axis turns logarithmic when the means spread over
/// more than a factor of 20.
pub fn error_vs_h(r: &EvalReport) -> anyhow::Result<Vec<u8>> {
    let y = YAxis::fit(
        r.entries.iter().map(|e| (e.rmse.mean, e.rmse.std)),
        r.trivial.iter().map(|e| e.rmse.mean),
    );
    // plotters' axis loop never ends on a range of NaN or infinity (it spun for ever on
    // a qpos of 3e38); the rollouts are checked before, this is the plot's own guard
    anyhow::ensure!(
        y.top.is_finite(),
        "drawing error_vs_h.png: an RMSE is not finite (the rollouts were checked; this is a bug)"
    );
    let lines = r
        .models
        .iter()
        .map(|m| {
            BandedLine::over(format!("{} ({})", m.label, m.algorithm), &r.horizons, |h| {
                r.entry(&m.label, h).map(|e| (e.rmse.mean, e.rmse.std))
            })
        })
        .collect();
    let dashed = r
        .trivial_names()
        .iter()
        .map(|name| DashedLine::trivial(name, &r.horizons, |h| r.any_entry(name, h).map(|e| e.rmse.mean)))
        .collect();
    let plot = RmseVsH {
        caption: format!("{}: rollout RMSE vs rollout length h", r.env),
        horizons: &r.horizons,
        y,
        log_y_desc: "RMSE (scaled targets, log scale)",
        band_alpha: 0.18,
        lines,
        dashed,
        dashed_marks: true,
    };
    rmse_vs_h(&plot, err)
}

/// The nominal level of the band drawn around a prediction in the trajectory plots.
pub const TRAJECTORY_BAND_LEVEL: f64 = 0.9;

/// True (black) and predicted (one colour per model) positions of every target variable
/// of `ep` at horizon `h`; grey vertical lines and dots on the truth mark the rows where
/// each rollout restarts from the truth. A predictor with a band gets its 90 % band
/// (± z_0.9·σ) shaded in its colour. The y range of each panel is the true range widened
/// by at most one true span on each side (predictions and bands beyond are clipped).
pub fn trajectories(
    models: &[NamedModel],
    ep: &Episode,
    predicted: &[PredictedRollout],
    names: &[String],
    h: usize,
) -> anyhow::Result<Vec<u8>> {
    let rollouts: Vec<&rlsysid_core::Rollout> = predicted.iter().map(|p| &p.rollout).collect();
    let z = z_for(TRAJECTORY_BAND_LEVEL);
    let nq = ep.nq;
    let panel = 190u32;
    canvas((1280, 60 + panel * nq as u32), err, |root| {
        let banded = predicted.iter().any(|p| p.band.is_some());
        let title = format!(
            "episode {} ({} rows), h = {h}: true (black) vs {}{} (y clipped at ±1 true span)",
            ep.name,
            ep.len(),
            models.iter().map(|m| m.label.as_str()).collect::<Vec<_>>().join(", "),
            if banded { "; shaded: 90 % band" } else { "" }
        );
        let root = root.titled(&title, (FONT_NAME, 17)).map_err(err)?;
        let panels = root.split_evenly((nq, 1));
        let t = ep.len();
        let resets: &[usize] = rollouts.first().map(|r| r.resets.as_slice()).unwrap_or(&[]);
        for (j, area) in panels.iter().enumerate() {
            let truth: Vec<f64> = (0..t).map(|r| ep.qpos_row(r)[j] as f64).collect();
            let t_lo = truth.iter().copied().fold(f64::INFINITY, f64::min);
            let t_hi = truth.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            // predictions may leave the true range; beyond one true span above and below,
            // they are clipped, so that a diverging model does not flatten the truth
            let span = (t_hi - t_lo).max(1e-3);
            let (mut lo, mut hi) = (t_lo, t_hi);
            for r in &rollouts {
                for row in 0..t {
                    let v = r.qpos[row * nq + j] as f64;
                    if v.is_finite() {
                        lo = lo.min(v.max(t_lo - span));
                        hi = hi.max(v.min(t_hi + span));
                    }
                }
            }
            let pad = ((hi - lo) * 0.05).max(1e-3);
            let (lo, hi) = (lo - pad, hi + pad);
            let name = names.get(j).map(String::as_str).unwrap_or("?");
            let mut chart = ChartBuilder::on(area)
                .margin(6)
                .x_label_area_size(if j + 1 == nq { 34 } else { 18 })
                .y_label_area_size(70)
                .build_cartesian_2d(0f64..(t - 1).max(1) as f64, lo..hi)
                .map_err(err)?;
            chart
                .configure_mesh()
                .y_desc(name)
                .x_desc(if j + 1 == nq { "row t" } else { "" })
                .label_style((FONT_NAME, 13))
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_labels(4)
                .draw()
                .map_err(err)?;
            chart
                .draw_series(resets.iter().map(|&r| {
                    PathElement::new(
                        vec![(r as f64, lo), (r as f64, hi)],
                        RGBColor(190, 190, 190).stroke_width(1),
                    )
                }))
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(
                    truth.iter().enumerate().map(|(r, &v)| (r as f64, v)),
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?;
            let clip = |v: f64| v.clamp(lo, hi);
            for (k, p) in predicted.iter().enumerate() {
                let Some(band) = &p.band else { continue };
                let c = colour(k);
                let r = &p.rollout;
                let mut starts = r.resets.clone();
                starts.push(t - 1);
                for s in starts.windows(2) {
                    let (a, b) = (s[0], s[1]);
                    let at = |row: usize| {
                        let (v, sd) = if row == a {
                            (truth[a], 0.0)
                        } else {
                            (r.qpos[row * nq + j] as f64, band.sigma[row * nq + j] as f64)
                        };
                        (v - z * sd, v + z * sd)
                    };
                    let mut poly: Vec<(f64, f64)> = (a..=b).map(|row| (row as f64, clip(at(row).1))).collect();
                    poly.extend((a..=b).rev().map(|row| (row as f64, clip(at(row).0))));
                    chart
                        .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2))))
                        .map_err(err)?;
                }
            }
            for (k, r) in rollouts.iter().enumerate() {
                let c = colour(k);
                // one line per rollout segment, so the jump back to the truth is not drawn
                let mut starts = r.resets.clone();
                starts.push(t - 1);
                for s in starts.windows(2) {
                    let (a, b) = (s[0], s[1]);
                    let seg: Vec<(f64, f64)> = (a..=b)
                        .map(|row| {
                            (
                                row as f64,
                                if row == a {
                                    truth[a]
                                } else {
                                    r.qpos[row * nq + j] as f64
                                },
                            )
                        })
                        .collect();
                    chart
                        .draw_series(LineSeries::new(seg, c.stroke_width(2)))
                        .map_err(err)?;
                }
            }
            chart
                .draw_series(
                    resets
                        .iter()
                        .map(|&r| Circle::new((r as f64, truth[r]), 3, BLACK.filled())),
                )
                .map_err(err)?;
            if j == 0 {
                // legend: the truth and the models
                let mut chart = chart;
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(0.0, lo), (0.0, lo)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(err)?
                    .label("true")
                    .legend(legend_line(BLACK.stroke_width(2)));
                for (k, m) in models.iter().enumerate() {
                    let c = colour(k);
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(0.0, lo), (0.0, lo)],
                            c.stroke_width(2),
                        )))
                        .map_err(err)?
                        .label(format!("{} ({})", m.label, m.predictor.algorithm()))
                        .legend(legend_line(c.stroke_width(2)));
                }
                legend(&mut chart, SeriesLabelPosition::UpperRight, 13).map_err(err)?;
            }
        }
        Ok(())
    })
}

/// `c` blended towards white by `f` ∈ [0, 1] (0: `c` itself), to tell a predictor's
/// horizons apart while keeping its colour.
fn lighter(c: RGBColor, f: f64) -> RGBColor {
    let m = |x: u8| (x as f64 + (255.0 - x as f64) * f).round() as u8;
    RGBColor(m(c.0), m(c.1), m(c.2))
}

/// Reliability diagram: the observed coverage of each predictor's central band against
/// its nominal level (10 %, …, 90 %), one line per predictor (its colour in the other
/// plots) and horizon (lighter for longer h), and the dashed diagonal where an honest band
/// lies; the grey area is ±10 points around it, the tolerance of "honest". A line below
/// the diagonal is a band too narrow (overconfident), above it too wide.
pub fn reliability(r: &EvalReport) -> anyhow::Result<Vec<u8>> {
    canvas((900, 760), err, |root| {
        let mut chart = captioned(
            root,
            format!("{}: band coverage vs nominal level (reliability)", r.env),
            60,
            0f64..1f64,
            0f64..1f64,
        )
        .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("nominal level of the central band")
            .y_desc("observed coverage (fraction of true points inside)")
            .x_label_formatter(&|v| format!("{v:.1}"))
            .y_label_formatter(&|v| format!("{v:.1}"))
            .label_style((FONT_NAME, 15))
            .draw()
            .map_err(err)?;
        let tol = super::calibration::HONEST_TOLERANCE;
        chart
            .draw_series(std::iter::once(Polygon::new(
                vec![(0.0, 0.0), (1.0 - tol, 1.0), (1.0, 1.0), (1.0, 1.0 - tol), (tol, 0.0)],
                RGBColor(120, 120, 120).mix(0.12),
            )))
            .map_err(err)?;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, 0.0), (1.0, 1.0)],
                10,
                6,
                BLACK.stroke_width(2),
            ))
            .map_err(err)?
            .label("honest (coverage = level; grey ±10 points)")
            .legend(legend_dashed(BLACK.stroke_width(2)));
        let steps = r.horizons.len().saturating_sub(1).max(1) as f64;
        for (k, m) in r.models.iter().enumerate() {
            for (i, &hz) in r.horizons.iter().enumerate() {
                let Some(cal) = r.entry(&m.label, hz).and_then(|e| e.calibration.as_ref()) else {
                    continue;
                };
                let c = lighter(colour(k), 0.65 * i as f64 / steps);
                let pts: Vec<(f64, f64)> = cal
                    .reliability
                    .levels
                    .iter()
                    .copied()
                    .zip(cal.reliability.coverage.iter().copied())
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(3)))
                    .map_err(err)?
                    .label(format!("{} ({}), h = {hz}", m.label, cal.source.name()))
                    .legend(legend_line(c.stroke_width(3)));
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                    .map_err(err)?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft, 15).map_err(err)?;
        Ok(())
    })
}

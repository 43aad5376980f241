//! SVG plots shared by the ground tools (plotters, SVG backend only: no
//! system fonts needed).
//!
//! * [`line_plot`] / [`line_plots`]: curves over a common x axis (one
//!   panel or several side by side), with an optional horizontal line (the
//!   margin `S0`) and its safe side shaded, shaded x intervals (e.g.
//!   feasible initial attitudes, or the times spent stopping), numbered
//!   vertical lines at instants (a fault, a replan) and marked points; the
//!   legend sits in a column right of the data, never over it.
//! * [`heat_map`]: a scalar field on a regular grid, with contour curves at
//!   chosen levels ([`contour_segments`], marching squares) and a colour bar.
//!
//! Colours of the heat map are diverging about zero (blue negative, white
//! zero, red positive), scaled by the largest `|z|`, so the sign of `S` can
//! be read at a glance.

use std::fmt;
use std::path::Path;

use plotters::prelude::*;

/// A colour `[r, g, b]`.
pub type Rgb = [u8; 3];

/// Distinguishable series colours.
pub const PALETTE: [Rgb; 6] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
    [23, 190, 207],
];

/// SI unit of `S = det(D) det(J*)` for a spatial arm (6 joints).
///
/// `D` is the 3 x 3 rotational inertia of the whole system about its centre
/// of mass seen from the base (kg m² per entry), so `det D` is kg³ m⁶. `J*`
/// is 6 x 6 and maps joint rates (rad/s) to the end-effector twist: its
/// three linear rows are in m/rad, its three angular rows are dimensionless
/// (rad/s per rad/s), so `det J*` is m³ (radians are dimensionless). Hence
/// `S` is kg³ m⁶ · m³ = kg³ m⁹.
pub const S_UNIT_SPATIAL: &str = "kg³ m⁹";

/// SI unit of `S` for a planar arm (3 joints about z).
///
/// The planar reduction keeps the scalar `D_zz` (kg m²) and the 3 x 3 `J*p`
/// with rows `vx`, `vy` (m/rad) and `wz` (dimensionless), so `det J*p` is m²
/// and `S = D_zz det J*p` is kg m² · m² = kg m⁴.
pub const S_UNIT_PLANAR: &str = "kg m⁴";

/// Tick-label and legend text size (px).
const LABEL_PX: u32 = 14;
/// Axis-title text size (px).
const AXIS_PX: u32 = 16;

/// Plot errors (file or drawing).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlotError(pub String);

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "plot: {}", self.0)
    }
}

impl std::error::Error for PlotError {}

fn err<E: fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// One curve of a line plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Points `(x, y)`, drawn in order.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: Rgb,
}

/// A horizontal reference line.
#[derive(Clone, Debug, PartialEq)]
pub struct HLine {
    /// Its y value.
    pub y: f64,
    /// Legend text (e.g. `S0`).
    pub label: String,
}

/// Which side of the horizontal line is the safe one (shaded when set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Side {
    /// No side shaded.
    #[default]
    None,
    /// Above the line (`S0 > 0`: the guard keeps `S > S0`).
    Above,
    /// Below the line (`S0 < 0`: the guard keeps `S < S0`).
    Below,
}

impl Side {
    /// The safe side of the margin `s0`: above for a positive margin, below
    /// for a negative one.
    pub fn of_margin(s0: f64) -> Side {
        if s0 > 0.0 {
            Side::Above
        } else if s0 < 0.0 {
            Side::Below
        } else {
            Side::None
        }
    }
}

/// A vertical line marking an instant (a fault, a stop, a replan).
#[derive(Clone, Debug, PartialEq)]
pub struct VLine {
    /// Its x value.
    pub x: f64,
    /// Legend text; the line carries its number in the legend.
    pub label: String,
    /// Colour.
    pub color: Rgb,
}

/// A single marked point (a start, an end, the point where a run failed).
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// Position.
    pub at: (f64, f64),
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: Rgb,
}

/// A line plot.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Optional horizontal line.
    pub hline: Option<HLine>,
    /// Shaded x intervals `[x0, x1]`.
    pub shaded: Vec<(f64, f64)>,
    /// Legend text for the shaded intervals.
    pub shaded_label: String,
    /// Colour of the shaded intervals (`None`: green).
    pub shaded_color: Option<Rgb>,
    /// The safe side of [`LinePlot::hline`], shaded.
    pub safe: Side,
    /// Legend text of the safe side.
    pub safe_label: String,
    /// Marked instants.
    pub vlines: Vec<VLine>,
    /// Marked points.
    pub markers: Vec<Marker>,
    /// Same scale on both axes (paths in metres).
    pub equal_axes: bool,
}

/// `[lo, hi]` padded by 5 %, never empty.
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span <= 0.0 {
        let d = lo.abs().max(1.0) * 0.05;
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// A tick label for `v` on an axis spanning `[lo, hi]`: scientific notation
/// (`-2.5e6`) when the axis reaches 10^4 or stays below 10^-2, else as many
/// decimals as the span needs; a value that rounds to zero prints as `0`
/// (never `-0.0`).
pub fn tick_label(v: f64, lo: f64, hi: f64) -> String {
    let span = (hi - lo).abs();
    let mag = lo.abs().max(hi.abs());
    if !v.is_finite() {
        return format!("{v}");
    }
    if span > 0.0 && v.abs() < 1e-9 * span {
        return "0".into();
    }
    if mag >= 1e4 || (mag > 0.0 && mag < 1e-2) {
        // digits after the point: enough to tell ticks 1/10 of the span apart
        let exp = v.abs().log10().floor();
        let rel = if span > 0.0 {
            span / 10f64.powf(exp)
        } else {
            1.0
        };
        let d = (1.0 - rel.log10().floor()).clamp(0.0, 4.0) as usize;
        return format!("{v:.d$e}");
    }
    let d = if span > 0.0 {
        (1.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        2
    };
    let t = format!("{v:.d$}");
    if t.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".into()
    } else {
        t
    }
}

/// What a legend entry shows next to its text.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Swatch {
    /// A solid line.
    Line(Rgb),
    /// A dashed line.
    Dashed(Rgb),
    /// A filled box of this opacity.
    Area(Rgb, f64),
    /// A filled dot.
    Dot(Rgb),
    /// A cross.
    Cross(Rgb),
    /// A ring.
    Ring(Rgb),
}

/// Width (px) of the legend column right of the data.
pub(crate) const LEGEND_W: u32 = 260;

/// Splits `text` into lines of at most `width` characters at spaces.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![String::new()];
    for w in text.split(' ') {
        let cur = lines.last().map_or(0, String::len);
        if cur > 0 && cur + 1 + w.len() > width {
            lines.push(String::new());
        }
        if let Some(l) = lines.last_mut() {
            if !l.is_empty() {
                l.push(' ');
            }
            l.push_str(w);
        }
    }
    lines
}

/// Draws the legend entries top-down into `area` (outside the data).
pub(crate) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[(Swatch, String)],
) -> Result<(), PlotError> {
    let font = ("sans-serif", LABEL_PX).into_font().color(&BLACK);
    let mut y = 48i32;
    for (sw, text) in entries {
        let (x, yc) = (8i32, y + 7);
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError(e.to_string());
        match *sw {
            Swatch::Line(c) => area
                .draw(&PathElement::new(
                    vec![(x, yc), (x + 22, yc)],
                    rgb(c).stroke_width(2),
                ))
                .map_err(e)?,
            Swatch::Dashed(c) => {
                for k in 0..3 {
                    area.draw(&PathElement::new(
                        vec![(x + 8 * k, yc), (x + 8 * k + 5, yc)],
                        rgb(c).stroke_width(2),
                    ))
                    .map_err(e)?;
                }
            }
            Swatch::Area(c, a) => area
                .draw(&Rectangle::new(
                    [(x, yc - 6), (x + 22, yc + 6)],
                    rgb(c).mix(a).filled(),
                ))
                .map_err(e)?,
            Swatch::Dot(c) => area
                .draw(&Circle::new((x + 11, yc), 5, rgb(c).filled()))
                .map_err(e)?,
            Swatch::Cross(c) => area
                .draw(&Cross::new((x + 11, yc), 5, rgb(c).stroke_width(2)))
                .map_err(e)?,
            Swatch::Ring(c) => area
                .draw(&Circle::new((x + 11, yc), 5, rgb(c).stroke_width(1)))
                .map_err(e)?,
        }
        for l in wrap(text, 30) {
            area.draw(&Text::new(l, (x + 30, y), font.clone()))
                .map_err(e)?;
            y += i32::try_from(LABEL_PX).unwrap_or(14) + 4;
        }
        y += 6;
    }
    Ok(())
}

/// Colour of the safe-side band.
const SAFE: Rgb = [120, 170, 230];
/// Colour of shaded intervals unless a plot sets its own.
const SHADE: Rgb = [120, 200, 120];

/// Draws `plot` as an SVG file of `size` pixels, its legend right of the data.
///
/// # Errors
/// [`PlotError`] when the file cannot be written or a plot has no points.
pub fn line_plot(path: &Path, plot: &LinePlot, size: (u32, u32)) -> Result<(), PlotError> {
    line_plots(path, "", std::slice::from_ref(plot), size)
}

/// Draws `plots` side by side as one SVG file (e.g. two projections of one
/// path) under the common `title`, with one legend (the entries of every
/// panel, each label once) right of the data.
///
/// # Errors
/// [`PlotError`] when the file cannot be written or a panel has no points.
pub fn line_plots(
    path: &Path,
    title: &str,
    plots: &[LinePlot],
    size: (u32, u32),
) -> Result<(), PlotError> {
    if plots.is_empty() {
        return Err(PlotError("no panels".into()));
    }
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = if title.is_empty() {
        root
    } else {
        root.titled(title, ("sans-serif", 20)).map_err(err)?
    };
    let (data, legend) = root.split_horizontally(size.0.saturating_sub(LEGEND_W));
    let panels = data.split_evenly((1, plots.len()));
    let mut entries: Vec<(Swatch, String)> = Vec::new();
    for (plot, area) in plots.iter().zip(panels.iter()) {
        for e in draw_panel(area, plot)? {
            if !entries.iter().any(|x| x.1 == e.1) {
                entries.push(e);
            }
        }
    }
    draw_legend(&legend, &entries)?;
    root.present().map_err(err)
}

/// The x and y ranges of the finite points, `None` without one.
fn bounds(pts: impl Iterator<Item = (f64, f64)>) -> Option<((f64, f64), (f64, f64))> {
    let mut b: Option<((f64, f64), (f64, f64))> = None;
    for (x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        b = Some(match b {
            None => ((x, x), (y, y)),
            Some(((x0, x1), (y0, y1))) => ((x0.min(x), x1.max(x)), (y0.min(y), y1.max(y))),
        });
    }
    b
}

/// Both axes of a chart with plain f64 coordinates.
type Axes2d =
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>;

/// A titled chart on `area` over `xr` x `yr` with its axes drawn: axis
/// titles `labels`, tick labels by [`tick_label`], `y_area` px for the
/// y tick labels.
fn axes<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    labels: (&str, &str),
    xr: (f64, f64),
    yr: (f64, f64),
    y_area: u32,
) -> Result<ChartContext<'a, DB, Axes2d>, PlotError> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError(e.to_string());
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(y_area)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(e)?;
    let xf = |v: &f64| tick_label(*v, xr.0, xr.1);
    let yf = |v: &f64| tick_label(*v, yr.0, yr.1);
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .x_labels(8)
        .y_labels(8)
        .label_style(("sans-serif", LABEL_PX))
        .axis_desc_style(("sans-serif", AXIS_PX))
        .draw()
        .map_err(e)?;
    Ok(chart)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    plot: &LinePlot,
) -> Result<Vec<(Swatch, String)>, PlotError> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError(e.to_string());
    let pts = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .chain(plot.markers.iter().map(|m| m.at));
    let ((x0, x1), (mut y0, mut y1)) =
        bounds(pts).ok_or_else(|| PlotError("line plot without finite points".into()))?;
    if let Some(h) = &plot.hline {
        y0 = y0.min(h.y);
        y1 = y1.max(h.y);
    }
    let (mut xr, mut yr) = (padded(x0, x1), padded(y0, y1));
    if plot.equal_axes {
        // widen the shorter span about its centre (panel aspect ignored:
        // equal spans read as equal lengths on near-square panels)
        let span = (xr.1 - xr.0).max(yr.1 - yr.0);
        let c = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
        xr = (c.0 - 0.5 * span, c.0 + 0.5 * span);
        yr = (c.1 - 0.5 * span, c.1 + 0.5 * span);
    }
    let mut chart = axes(
        area,
        &plot.title,
        (&plot.x_label, &plot.y_label),
        xr,
        yr,
        84,
    )?;
    let mut legend = Vec::new();
    if let (Some(h), Side::Above | Side::Below) = (&plot.hline, plot.safe) {
        let (a, b) = if plot.safe == Side::Above {
            (h.y, yr.1)
        } else {
            (yr.0, h.y)
        };
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(xr.0, a), (xr.1, b)],
                rgb(SAFE).mix(0.18).filled(),
            )))
            .map_err(e)?;
        let label = if plot.safe_label.is_empty() {
            "safe side".to_string()
        } else {
            plot.safe_label.clone()
        };
        legend.push((Swatch::Area(SAFE, 0.3), label));
    }
    let shade = plot.shaded_color.unwrap_or(SHADE);
    for &(a, b) in &plot.shaded {
        let a = a.max(xr.0);
        let b = b.min(xr.1);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, yr.0), (b, yr.1)],
                rgb(shade).mix(0.25).filled(),
            )))
            .map_err(e)?;
    }
    if !plot.shaded.is_empty() && !plot.shaded_label.is_empty() {
        legend.push((Swatch::Area(shade, 0.4), plot.shaded_label.clone()));
    }
    for s in &plot.series {
        let c = rgb(s.color);
        if s.points.len() == 1 {
            chart
                .draw_series(std::iter::once(Circle::new(s.points[0], 4, c.filled())))
                .map_err(e)?;
        } else {
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(e)?;
        }
        legend.push((Swatch::Line(s.color), s.label.clone()));
    }
    if let Some(h) = &plot.hline {
        chart
            .draw_series(DashedLineSeries::new(
                [(xr.0, h.y), (xr.1, h.y)],
                8,
                5,
                BLACK.stroke_width(1),
            ))
            .map_err(e)?;
        legend.push((Swatch::Dashed([0, 0, 0]), h.label.clone()));
    }
    for (k, v) in plot.vlines.iter().enumerate() {
        if !(v.x.is_finite() && v.x >= xr.0 && v.x <= xr.1) {
            continue;
        }
        let c = rgb(v.color);
        chart
            .draw_series(DashedLineSeries::new(
                [(v.x, yr.0), (v.x, yr.1)],
                6,
                4,
                c.stroke_width(2),
            ))
            .map_err(e)?;
        // the number at the top, staggered so that close instants stay legible
        let dy = (yr.1 - yr.0) * (0.04 + 0.05 * (k % 3) as f64);
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{}", k + 1),
                (v.x, yr.1 - dy),
                ("sans-serif", LABEL_PX).into_font().color(&c),
            )))
            .map_err(e)?;
        legend.push((Swatch::Line(v.color), format!("{}: {}", k + 1, v.label)));
    }
    for m in &plot.markers {
        let c = rgb(m.color);
        chart
            .draw_series([
                Circle::new(m.at, 7, c.filled()),
                Circle::new(m.at, 7, BLACK.stroke_width(1)),
            ])
            .map_err(e)?;
        legend.push((Swatch::Dot(m.color), m.label.clone()));
    }
    Ok(legend)
}

/// A scalar field on a regular grid: `z[j * x.len() + i]` at `(x[i], y[j])`.
#[derive(Clone, Debug, PartialEq)]
pub struct GridField {
    /// Increasing x coordinates of the nodes.
    pub x: Vec<f64>,
    /// Increasing y coordinates of the nodes.
    pub y: Vec<f64>,
    /// Values, row by row (y major).
    pub z: Vec<f64>,
}

impl GridField {
    fn at(&self, i: usize, j: usize) -> f64 {
        self.z
            .get(j * self.x.len() + i)
            .copied()
            .unwrap_or(f64::NAN)
    }
    fn valid(&self) -> bool {
        self.x.len() >= 2 && self.y.len() >= 2 && self.z.len() == self.x.len() * self.y.len()
    }
}

/// A contour curve to draw.
#[derive(Clone, Debug, PartialEq)]
pub struct Contour {
    /// The level.
    pub level: f64,
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: Rgb,
}

/// Line segments of the level curve `z = level` (marching squares with
/// linear interpolation on each cell edge; saddle cells are split by the
/// cell-centre value).
pub fn contour_segments(field: &GridField, level: f64) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    if !field.valid() {
        return out;
    }
    let (nx, ny) = (field.x.len(), field.y.len());
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            let (xa, xb, ya, yb) = (field.x[i], field.x[i + 1], field.y[j], field.y[j + 1]);
            // Corners counter-clockwise from (i, j).
            let c = [
                ((xa, ya), field.at(i, j) - level),
                ((xb, ya), field.at(i + 1, j) - level),
                ((xb, yb), field.at(i + 1, j + 1) - level),
                ((xa, yb), field.at(i, j + 1) - level),
            ];
            if c.iter().any(|(_, v)| !v.is_finite()) {
                continue;
            }
            // Crossing on each edge k (corner k to corner k+1).
            let mut cross: [Option<(f64, f64)>; 4] = [None; 4];
            for k in 0..4 {
                let (pa, va) = c[k];
                let (pb, vb) = c[(k + 1) % 4];
                if (va >= 0.0) != (vb >= 0.0) {
                    let t = va / (va - vb);
                    cross[k] = Some((pa.0 + t * (pb.0 - pa.0), pa.1 + t * (pb.1 - pa.1)));
                }
            }
            let hits: Vec<(usize, (f64, f64))> = cross
                .iter()
                .enumerate()
                .filter_map(|(k, p)| p.map(|p| (k, p)))
                .collect();
            match hits.as_slice() {
                [(_, a), (_, b)] => out.push([*a, *b]),
                [(_, e0), (_, e1), (_, e2), (_, e3)] => {
                    let centre = 0.25 * c.iter().map(|(_, v)| v).sum::<f64>();
                    if (centre >= 0.0) == (c[0].1 >= 0.0) {
                        out.push([*e0, *e1]);
                        out.push([*e2, *e3]);
                    } else {
                        out.push([*e3, *e0]);
                        out.push([*e1, *e2]);
                    }
                }
                _ => {}
            }
        }
    }
    out
}

/// Diverging colour of `v` in `[-1, 1]`: blue, white, red.
fn diverging(v: f64) -> RGBColor {
    let t = v.clamp(-1.0, 1.0);
    let (end, s) = if t < 0.0 {
        ([33.0, 102.0, 172.0], -t)
    } else {
        ([178.0, 24.0, 43.0], t)
    };
    let mix = |e: f64| (255.0 + (e - 255.0) * s).round().clamp(0.0, 255.0) as u8;
    RGBColor(mix(end[0]), mix(end[1]), mix(end[2]))
}

/// A heat map.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// Colour-bar label.
    pub z_label: String,
    /// The field drawn as cells.
    pub cells: GridField,
    /// The field the contours are traced on (may be finer than `cells`).
    pub contour_field: GridField,
    /// Contours.
    pub contours: Vec<Contour>,
}

/// Draws a heat map with contours and a colour bar as an SVG file.
///
/// # Errors
/// [`PlotError`] for an invalid field or a file that cannot be written.
pub fn heat_map(path: &Path, map: &HeatMap, size: (u32, u32)) -> Result<(), PlotError> {
    let f = &map.cells;
    if !f.valid() || !map.contour_field.valid() {
        return Err(PlotError("heat map: field sizes do not match".into()));
    }
    let zmax =
        f.z.iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()))
            .max(f64::MIN_POSITIVE);
    let (x0, x1) = (f.x[0], f.x[f.x.len() - 1]);
    let (y0, y1) = (f.y[0], f.y[f.y.len() - 1]);
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (main, bar) = root.split_horizontally(size.0.saturating_sub(BAR_W));
    let mut chart = ChartBuilder::on(&main)
        .caption(&map.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    let xf = |v: &f64| tick_label(*v, x0, x1);
    let yf = |v: &f64| tick_label(*v, y0, y1);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .x_desc(map.x_label.as_str())
        .y_desc(map.y_label.as_str())
        .label_style(("sans-serif", LABEL_PX))
        .axis_desc_style(("sans-serif", AXIS_PX))
        .draw()
        .map_err(err)?;
    // Cells centred on the nodes, clipped to the plotted range.
    let half = |v: &[f64], k: usize| -> (f64, f64) {
        let lo = if k == 0 {
            v[0]
        } else {
            0.5 * (v[k - 1] + v[k])
        };
        let hi = if k + 1 == v.len() {
            v[k]
        } else {
            0.5 * (v[k] + v[k + 1])
        };
        (lo, hi)
    };
    let mut cells = Vec::with_capacity(f.z.len());
    for j in 0..f.y.len() {
        let (ya, yb) = half(&f.y, j);
        for i in 0..f.x.len() {
            let (xa, xb) = half(&f.x, i);
            let c = diverging(f.at(i, j) / zmax);
            cells.push(Rectangle::new([(xa, ya), (xb, yb)], c.filled()));
        }
    }
    chart.draw_series(cells).map_err(err)?;
    for c in &map.contours {
        let col = rgb(c.color);
        let segs = contour_segments(&map.contour_field, c.level);
        chart
            .draw_series(
                segs.into_iter()
                    .map(move |s| PathElement::new(vec![s[0], s[1]], col.stroke_width(2))),
            )
            .map_err(err)?
            .label(c.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", LABEL_PX))
        .draw()
        .map_err(err)?;

    colour_bar(&bar, &map.z_label, zmax)?;
    root.present().map_err(err)
}

/// Width (px) of a colour bar with its labels.
const BAR_W: u32 = 150;

/// A vertical colour bar for values in `[-zmax, zmax]` (diverging colours),
/// `label` along its axis (rotated, so a long label is never clipped).
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    label: &str,
    zmax: f64,
) -> Result<(), PlotError> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError(e.to_string());
    let mut cb = ChartBuilder::on(area)
        .margin_top(48)
        .margin_bottom(56)
        .margin_right(16)
        .y_label_area_size(100)
        .build_cartesian_2d(0.0..1.0, -zmax..zmax)
        .map_err(e)?;
    let f = |v: &f64| tick_label(*v, -zmax, zmax);
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_label_formatter(&f)
        .label_style(("sans-serif", LABEL_PX))
        .axis_desc_style(("sans-serif", AXIS_PX))
        .draw()
        .map_err(e)?;
    let steps = 100;
    cb.draw_series((0..steps).map(|k| {
        let a = -zmax + 2.0 * zmax * k as f64 / steps as f64;
        let b = -zmax + 2.0 * zmax * (k + 1) as f64 / steps as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            diverging(0.5 * (a + b) / zmax).filled(),
        )
    }))
    .map_err(e)?;
    Ok(())
}

/// One panel of a [`ScatterMap`]: points `(x, y, value)`; a non-finite
/// value is a point without one (drawn as a grey cross).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ScatterPanel {
    /// Panel title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// The points.
    pub points: Vec<(f64, f64, f64)>,
    /// Marked points.
    pub markers: Vec<Marker>,
}

/// Points coloured by a signed value (diverging about zero), in one or more
/// panels side by side (e.g. two projections of a rotation vector coloured
/// by the margin).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ScatterMap {
    /// Title.
    pub title: String,
    /// Colour-bar label.
    pub z_label: String,
    /// Legend text of the positive and negative values and of points
    /// without a value.
    pub legend: [String; 3],
    /// The panels.
    pub panels: Vec<ScatterPanel>,
}

/// Draws a [`ScatterMap`] as an SVG file: panels, colour bar, legend. The
/// colours saturate at the 95th percentile of `|value|`, so a few extreme
/// points do not wash the others out.
///
/// # Errors
/// [`PlotError`] when the file cannot be written or a panel has no points.
pub fn scatter_map(path: &Path, map: &ScatterMap, size: (u32, u32)) -> Result<(), PlotError> {
    let mut mags: Vec<f64> = map
        .panels
        .iter()
        .flat_map(|p| p.points.iter().map(|q| q.2.abs()))
        .filter(|v| v.is_finite())
        .collect();
    mags.sort_by(f64::total_cmp);
    let zmax = mags
        .get(mags.len().saturating_sub(1) * 95 / 100)
        .copied()
        .unwrap_or(1.0)
        .max(f64::MIN_POSITIVE);
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(&map.title, ("sans-serif", 20)).map_err(err)?;
    let (data, right) = root.split_horizontally(size.0.saturating_sub(LEGEND_W + BAR_W));
    let (bar, legend) = right.split_horizontally(BAR_W);
    let panels = data.split_evenly((1, map.panels.len().max(1)));
    let grey = RGBColor(150, 150, 150);
    let mut entries = vec![
        (Swatch::Dot([178, 24, 43]), map.legend[0].clone()),
        (Swatch::Dot([33, 102, 172]), map.legend[1].clone()),
        (Swatch::Cross([150, 150, 150]), map.legend[2].clone()),
    ];
    for (p, area) in map.panels.iter().zip(panels.iter()) {
        let ((x0, x1), (y0, y1)) = bounds(p.points.iter().map(|q| (q.0, q.1)))
            .ok_or_else(|| PlotError("scatter map panel without points".into()))?;
        let (xr, yr) = (padded(x0, x1), padded(y0, y1));
        let mut chart = axes(area, &p.title, (&p.x_label, &p.y_label), xr, yr, 70)?;
        // points without a value first, then negative, then positive on top
        // (the feasible region stays visible where the projections overlap)
        chart
            .draw_series(
                p.points
                    .iter()
                    .filter(|q| !q.2.is_finite())
                    .map(|q| Cross::new((q.0, q.1), 2, grey.stroke_width(1))),
            )
            .map_err(err)?;
        for positive in [false, true] {
            chart
                .draw_series(
                    p.points
                        .iter()
                        .filter(|q| q.2.is_finite() && (q.2 > 0.0) == positive)
                        .map(|q| Circle::new((q.0, q.1), 2, diverging(q.2 / zmax).filled())),
                )
                .map_err(err)?;
        }
        for m in &p.markers {
            let c = rgb(m.color);
            chart
                .draw_series([
                    Circle::new(m.at, 7, c.filled()),
                    Circle::new(m.at, 7, BLACK.stroke_width(1)),
                ])
                .map_err(err)?;
            if !entries.iter().any(|x| x.1 == m.label) {
                entries.push((Swatch::Dot(m.color), m.label.clone()));
            }
        }
    }
    colour_bar(&bar, &map.z_label, zmax)?;
    draw_legend(&legend, &entries)?;
    root.present().map_err(err)
}

/// One panel of a [`ProbabilityMap`]: points `(x, y, probability, nominal)`,
/// `nominal` when the nominal system's motion stays clear there.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ProbabilityPanel {
    /// Panel title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// The points.
    pub points: Vec<(f64, f64, f64, bool)>,
}

/// Points coloured by a probability in `[0, 1]` (sequential: pale at 0,
/// dark green at 1), those at or above `confidence` drawn larger and the
/// nominally clear ones ringed in black, in panels side by side (e.g. two
/// projections of the initial attitudes' rotation vectors).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ProbabilityMap {
    /// Title.
    pub title: String,
    /// The robust set's confidence (marked on the colour bar).
    pub confidence: f64,
    /// The panels.
    pub panels: Vec<ProbabilityPanel>,
}

/// Sequential colour of a probability `p` (clamped to `[0, 1]`): from pale
/// yellow at 0 to dark green at 1 (the pale end still visible on white).
fn sequential(p: f64) -> RGBColor {
    let t = if p.is_finite() {
        p.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (a, b) = ([250.0, 228.0, 130.0], [0.0, 90.0, 50.0]);
    let mix = |k: usize| (a[k] + (b[k] - a[k]) * t).round().clamp(0.0, 255.0) as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

/// Draws a [`ProbabilityMap`] as an SVG file: panels (lower probabilities
/// first, so the robust points stay on top), a colour bar over `[0, 1]`
/// with the confidence dashed, and the legend.
///
/// # Errors
/// [`PlotError`] when the file cannot be written or a panel has no points.
pub fn probability_map(
    path: &Path,
    map: &ProbabilityMap,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(&map.title, ("sans-serif", 18)).map_err(err)?;
    let (data, right) = root.split_horizontally(size.0.saturating_sub(LEGEND_W + BAR_W));
    let (bar, legend) = right.split_horizontally(BAR_W);
    let panels = data.split_evenly((1, map.panels.len().max(1)));
    for (p, area) in map.panels.iter().zip(panels.iter()) {
        let ((x0, x1), (y0, y1)) = bounds(p.points.iter().map(|q| (q.0, q.1)))
            .ok_or_else(|| PlotError("probability map panel without points".into()))?;
        let mut chart = axes(
            area,
            &p.title,
            (&p.x_label, &p.y_label),
            padded(x0, x1),
            padded(y0, y1),
            70,
        )?;
        let mut order: Vec<&(f64, f64, f64, bool)> = p.points.iter().collect();
        order.sort_by(|a, b| a.2.total_cmp(&b.2));
        for q in order {
            let robust = q.2 >= map.confidence;
            let r = if robust { 4 } else { 3 };
            chart
                .draw_series(std::iter::once(Circle::new(
                    (q.0, q.1),
                    r,
                    sequential(q.2).filled(),
                )))
                .map_err(err)?;
            if q.3 {
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (q.0, q.1),
                        r + 1,
                        BLACK.stroke_width(1),
                    )))
                    .map_err(err)?;
            }
        }
    }
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(48)
        .margin_bottom(56)
        .margin_right(16)
        .y_label_area_size(100)
        .build_cartesian_2d(0.0..1.0, 0.0..1.0)
        .map_err(err)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("probability the motion stays clear")
        .label_style(("sans-serif", LABEL_PX))
        .axis_desc_style(("sans-serif", AXIS_PX))
        .draw()
        .map_err(err)?;
    let steps = 100;
    cb.draw_series((0..steps).map(|k| {
        let a = f64::from(k) / f64::from(steps);
        let b = f64::from(k + 1) / f64::from(steps);
        Rectangle::new([(0.0, a), (1.0, b)], sequential(0.5 * (a + b)).filled())
    }))
    .map_err(err)?;
    cb.draw_series(DashedLineSeries::new(
        [(0.0, map.confidence), (1.0, map.confidence)],
        6,
        4,
        BLACK.stroke_width(2),
    ))
    .map_err(err)?;
    draw_legend(
        &legend,
        &[
            (
                Swatch::Dot([0, 90, 50]),
                format!("P >= {} (robust set, larger dots)", map.confidence),
            ),
            (
                Swatch::Dot([250, 228, 130]),
                "P = 0: no sampled system stays clear".into(),
            ),
            (
                Swatch::Ring([0, 0, 0]),
                "ringed: clear for the nominal system".into(),
            ),
            (
                Swatch::Dashed([0, 0, 0]),
                format!("confidence {} (colour bar)", map.confidence),
            ),
        ],
    )?;
    root.present().map_err(err)
}

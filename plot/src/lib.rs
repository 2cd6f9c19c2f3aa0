//! Figures as data, drawn twice: a [`Figure`] is a grid of [`Panel`]s of line [`Series`],
//! written as PNG (rasterised by plotters, encoded by `png`) and as SVG from the same code.
//!
//! Text needs a font. plotters' default `ttf` feature looks fonts up through fontconfig,
//! which a fresh CI machine may not have; here the `ab_glyph` feature draws with DejaVu Sans,
//! compiled into the binary from the `dejavu` crate, so the figures look the same on every
//! machine and need no system package. The SVG keeps text as `<text>` elements.
//!
//! The demo report builds the paper's figures from this (`experiments::plots::paper`);
//! `cosim plot` builds time series of a result file ([`time_series`]).

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PlotError {
    #[error("the built-in font could not be registered")]
    Font,
    #[error("figure '{figure}': {message}")]
    Draw { figure: String, message: String },
    #[error("cannot write {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot encode {}: {message}", path.display())]
    Png { path: PathBuf, message: String },
}

/// How an axis maps values to positions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Base 10; points with a non-positive coordinate on this axis are left out.
    Log,
}

/// How a series is stroked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stroke {
    Solid,
    Dashed,
    /// A thin solid line with a dot at every point: measured values, not a curve.
    Markers,
}

/// Where a panel's legend sits, so that it can be kept off the data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Corner {
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
}

/// One curve: `points` are (x, y) in the panel's units.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text; empty for no legend entry.
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Index into the figure palette, so the same variant has the same colour everywhere.
    pub color: usize,
    pub stroke: Stroke,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Series {
        Series {
            label: label.into(),
            points,
            color,
            stroke: Stroke::Solid,
        }
    }

    pub fn with_stroke(mut self, stroke: Stroke) -> Series {
        self.stroke = stroke;
        self
    }
}

/// One chart of a figure.
#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_scale: Scale,
    pub y_scale: Scale,
    /// Shown x interval; `None` for the extent of the data.
    pub x_range: Option<(f64, f64)>,
    /// Shown y interval; `None` for the extent of the data inside the x interval. A range
    /// narrower than the data clips the curves at its edges (they leave and re-enter).
    pub y_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
    pub legend: Corner,
    /// x positions marked by a dashed vertical line each (events of a result).
    pub events: Vec<f64>,
}

impl Panel {
    /// A linear panel with its ranges taken from the data.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Panel {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_scale: Scale::Linear,
            y_scale: Scale::Linear,
            x_range: None,
            y_range: None,
            series: Vec::new(),
            legend: Corner::UpperRight,
            events: Vec::new(),
        }
    }

    pub fn with(mut self, series: Series) -> Panel {
        self.series.push(series);
        self
    }

    pub fn x_range(mut self, from: f64, to: f64) -> Panel {
        self.x_range = Some((from, to));
        self
    }

    pub fn y_range(mut self, from: f64, to: f64) -> Panel {
        self.y_range = Some((from, to));
        self
    }

    pub fn scales(mut self, x: Scale, y: Scale) -> Panel {
        self.x_scale = x;
        self.y_scale = y;
        self
    }

    pub fn legend(mut self, corner: Corner) -> Panel {
        self.legend = corner;
        self
    }

    pub fn events(mut self, at: Vec<f64>) -> Panel {
        self.events = at;
        self
    }
}

/// A titled grid of panels, filled row by row.
#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    pub columns: usize,
    pub panels: Vec<Panel>,
    /// Width of the PNG in pixels; the SVG has the same size in user units.
    pub width: u32,
    /// Height of one row of panels in pixels.
    pub row_height: u32,
    /// Every point of a solid curve in the SVG, not only those that move it to another
    /// pixel: for a page that zooms in, and for a file that says what the data was.
    pub every_point: bool,
}

impl Figure {
    pub fn new(title: impl Into<String>, columns: usize) -> Figure {
        Figure {
            title: title.into(),
            columns: columns.max(1),
            panels: Vec::new(),
            width: 1400,
            row_height: 330,
            every_point: false,
        }
    }

    pub fn with(mut self, panel: Panel) -> Figure {
        self.panels.push(panel);
        self
    }

    fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.columns).max(1)
    }

    fn size(&self) -> (u32, u32) {
        let rows = u32::try_from(self.rows()).unwrap_or(u32::MAX);
        (
            self.width,
            TITLE_HEIGHT.saturating_add(rows.saturating_mul(self.row_height)),
        )
    }

    /// Writes `dir/stem.png` and `dir/stem.svg`.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<Written, PlotError> {
        fs::create_dir_all(dir).map_err(|source| PlotError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| PlotError::Io { path, source }
        };
        fs::write(&png, self.png(&png)?).map_err(io(&png))?;
        fs::write(&svg, self.svg()?).map_err(io(&svg))?;
        Ok(Written { png, svg })
    }

    /// The figure as a PNG file's bytes; `path` names it in an encoding error.
    pub fn png(&self, path: &Path) -> Result<Vec<u8>, PlotError> {
        register_font()?;
        let (w, h) = self.size();
        let mut pixels = vec![0u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
            self.draw(&root, true, &mut Vec::new())?;
            root.present().map_err(|e| self.draw_error(e))?;
        }
        let png_error = |e: png::EncodingError| PlotError::Png {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, w, h);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header().map_err(png_error)?;
            writer.write_image_data(&pixels).map_err(png_error)?;
            writer.finish().map_err(png_error)?;
        }
        Ok(bytes)
    }

    /// The figure as an SVG document.
    pub fn svg(&self) -> Result<String, PlotError> {
        Ok(self.svg_with_frames()?.0)
    }

    fn svg_with_frames(&self) -> Result<(String, Vec<Frame>), PlotError> {
        register_font()?;
        let mut text = String::new();
        let mut frames = Vec::new();
        {
            let root = SVGBackend::with_string(&mut text, self.size()).into_drawing_area();
            self.draw(&root, false, &mut frames)?;
            root.present().map_err(|e| self.draw_error(e))?;
        }
        Ok((text, frames))
    }

    /// The figure as one self-contained HTML page: the SVG inline and a few lines of
    /// script of its own (no other file, no network) that read the coordinates under the
    /// pointer, zoom with the wheel, pan by dragging and reset on a double click.
    pub fn html(&self) -> Result<String, PlotError> {
        let (svg, frames) = self.svg_with_frames()?;
        let frames_json: Vec<String> = frames
            .iter()
            .map(|f| {
                format!(
                    "[{},{},{},{},{},{},{},{}]",
                    f.pixels.0,
                    f.pixels.1,
                    f.pixels.2,
                    f.pixels.3,
                    js(f.x.0),
                    js(f.x.1),
                    js(f.y.0),
                    js(f.y.1)
                )
            })
            .collect();
        Ok(format!(
            "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{title}</title>\n\
             <style>body{{font-family:sans-serif;margin:1em}}#plot svg{{width:100%;height:auto;\
             border:1px solid #ccc;cursor:crosshair}}#readout{{height:1.4em;color:#333}}</style>\n\
             </head><body>\n<p id=\"readout\">wheel: zoom, drag: pan, double click: reset</p>\n\
             <div id=\"plot\">{svg}</div>\n<script>\n\
             const frames=[{frames}];\n{HTML_SCRIPT}</script>\n</body></html>\n",
            title = escape_html(&self.title),
            frames = frames_json.join(","),
        ))
    }
    /// `raster`: the backend is a bitmap (see the note on wide lines in `draw_in`).
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        raster: bool,
        frames: &mut Vec<Frame>,
    ) -> Result<(), PlotError> {
        root.fill(&WHITE).map_err(|e| self.draw_error(e))?;
        let body = root
            .titled(
                &self.title,
                ("sans-serif", 26).into_font().style(FontStyle::Bold),
            )
            .map_err(|e| self.draw_error(e))?;
        let cells = body.split_evenly((self.rows(), self.columns));
        for (panel, cell) in self.panels.iter().zip(cells.iter()) {
            let every_point = self.every_point && !raster;
            draw_panel(cell, panel, raster, every_point, frames).map_err(|message| {
                PlotError::Draw {
                    figure: self.title.clone(),
                    message: format!("panel '{}': {message}", panel.title),
                }
            })?;
        }
        Ok(())
    }

    fn draw_error<E: std::fmt::Display>(&self, e: E) -> PlotError {
        PlotError::Draw {
            figure: self.title.clone(),
            message: e.to_string(),
        }
    }
}

/// The two files a figure was written to.
#[derive(Clone, Debug)]
pub struct Written {
    pub png: PathBuf,
    pub svg: PathBuf,
}

const TITLE_HEIGHT: u32 = 50;

/// Colour-blind-safe (Okabe-Ito) colours, then black.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(0, 0, 0),
];

pub fn color(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

fn register_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        // plotters looks fonts up by family name; "sans-serif" is the family of every style
        // it builds by default (axis labels, legends), so one registration covers them.
        let regular = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let bold =
            plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
        regular.is_ok() && bold.is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// Where a panel's plotting area is in pixels (left, top, right, bottom) and what data
/// interval it shows, for the page's script.
struct Frame {
    pixels: (i32, i32, i32, i32),
    x: (f64, f64),
    y: (f64, f64),
}

/// A number as JavaScript reads it back.
fn js(x: f64) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else {
        "null".into()
    }
}

fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page's own script: the coordinates under the pointer from the panels' frames (a
/// linear axis each), and zoom and pan by changing the SVG's viewBox.
const HTML_SCRIPT: &str = r#"const svg=document.querySelector('#plot svg');
const out=document.getElementById('readout');
const [W,H]=[svg.width.baseVal.value,svg.height.baseVal.value];
let box=[0,0,W,H];
svg.setAttribute('viewBox',box.join(' '));
const at=e=>{const p=svg.createSVGPoint();p.x=e.clientX;p.y=e.clientY;
  return p.matrixTransform(svg.getScreenCTM().inverse());};
const show=()=>svg.setAttribute('viewBox',box.join(' '));
svg.addEventListener('mousemove',e=>{const p=at(e);
  if(drag){box[0]-=p.x-drag.x;box[1]-=p.y-drag.y;show();return;}
  for(const [l,t,r,b,x0,x1,y0,y1] of frames){
    if(p.x>=l&&p.x<=r&&p.y>=t&&p.y<=b){
      const x=x0+(p.x-l)/(r-l)*(x1-x0),y=y1-(p.y-t)/(b-t)*(y1-y0);
      out.textContent='t = '+x.toPrecision(6)+', y = '+y.toPrecision(6);return;}}
  out.textContent='';});
let drag=null;
svg.addEventListener('mousedown',e=>{drag=at(e);});
window.addEventListener('mouseup',()=>{drag=null;});
svg.addEventListener('wheel',e=>{e.preventDefault();const p=at(e);
  const k=e.deltaY<0?0.8:1.25;
  box=[p.x-(p.x-box[0])*k,p.y-(p.y-box[1])*k,box[2]*k,box[3]*k];show();});
svg.addEventListener('dblclick',()=>{box=[0,0,W,H];show();});
"#;

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    raster: bool,
    every_point: bool,
    frames: &mut Vec<Frame>,
) -> Result<(), String> {
    let (x0, x1) = x_extent(panel)?;
    let (y0, y1) = y_extent(panel, (x0, x1))?;
    match (panel.x_scale, panel.y_scale) {
        (Scale::Linear, Scale::Linear) => {
            let frame = draw_in(
                area,
                panel,
                raster,
                every_point,
                x0..x1,
                y0..y1,
                (x0, x1, y0, y1),
            )?;
            frames.push(Frame {
                pixels: frame,
                x: (x0, x1),
                y: (y0, y1),
            });
            Ok(())
        }
        (Scale::Linear, Scale::Log) => draw_in(
            area,
            panel,
            raster,
            every_point,
            x0..x1,
            (y0..y1).log_scale(),
            (x0, x1, y0, y1),
        )
        .map(|_| ()),
        (Scale::Log, Scale::Linear) => draw_in(
            area,
            panel,
            raster,
            every_point,
            (x0..x1).log_scale(),
            y0..y1,
            (x0, x1, y0, y1),
        )
        .map(|_| ()),
        (Scale::Log, Scale::Log) => draw_in(
            area,
            panel,
            raster,
            every_point,
            (x0..x1).log_scale(),
            (y0..y1).log_scale(),
            (x0, x1, y0, y1),
        )
        .map(|_| ()),
    }
}

/// Draws `panel` and returns where its plotting area is in pixels.
fn draw_in<DB, X, Y>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    raster: bool,
    every_point: bool,
    x_spec: X,
    y_spec: Y,
    window: (f64, f64, f64, f64),
) -> Result<(i32, i32, i32, i32), String>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(x_spec, y_spec)
        .map_err(|e| e.to_string())?;
    let (x0, x1, y0, y1) = window;
    let log_ticks = |v: &f64| format!("{v:.0e}");
    let x_ticks = |v: &f64| linear_tick(*v, x1 - x0);
    let y_ticks = |v: &f64| linear_tick(*v, y1 - y0);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .axis_desc_style(("sans-serif", 15))
        .label_style(("sans-serif", 13))
        .light_line_style(RGBColor(0, 0, 0).mix(0.05));
    match panel.x_scale {
        Scale::Linear => mesh.x_label_formatter(&x_ticks),
        Scale::Log => mesh.x_label_formatter(&log_ticks),
    };
    match panel.y_scale {
        Scale::Linear => mesh.y_label_formatter(&y_ticks),
        Scale::Log => mesh.y_label_formatter(&log_ticks),
    };
    mesh.draw().map_err(|e| e.to_string())?;

    let mut labelled = false;
    let event_style = ShapeStyle::from(RGBColor(110, 110, 110)).stroke_width(1);
    let events: Vec<f64> = panel
        .events
        .iter()
        .copied()
        .filter(|t| *t >= x0 && *t <= x1)
        .collect();
    if !events.is_empty() {
        chart
            .draw_series(
                events
                    .iter()
                    .map(|&t| DashedPathElement::new(vec![(t, y0), (t, y1)], 4, 4, event_style)),
            )
            .map_err(|e| e.to_string())?
            .label(if events.len() == 1 { "event" } else { "events" })
            .legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], 4, 4, event_style)
            });
        labelled = true;
    }
    for series in &panel.series {
        let style = ShapeStyle::from(color(series.color)).stroke_width(match series.stroke {
            Stroke::Markers => 1,
            Stroke::Solid | Stroke::Dashed => 2,
        });
        let visible: Vec<(f64, f64)> = series
            .points
            .iter()
            .copied()
            .filter(|&(x, y)| {
                x.is_finite()
                    && y.is_finite()
                    && (panel.x_scale == Scale::Linear || x > 0.0)
                    && (panel.y_scale == Scale::Linear || y > 0.0)
            })
            .collect();
        let pieces = clip_polyline(&visible, (x0, x1), (y0, y1), panel.x_scale, panel.y_scale);
        let mut first = true;
        for piece in pieces {
            let piece = if series.stroke == Stroke::Markers || every_point {
                piece
            } else {
                distinct_pixels(&piece, |p| chart.backend_coord(p))
            };
            let drawn = match series.stroke {
                // plotters joins a wide polyline with mitres and does not limit them on the
                // inner side of a reversal, so a chattering torque grows spikes hundreds of
                // pixels long; separate segments have no joins.
                Stroke::Solid if raster => chart.draw_series(
                    piece
                        .windows(2)
                        .map(|w| PathElement::new(vec![w[0], w[1]], style)),
                ),
                Stroke::Solid => chart.draw_series(LineSeries::new(piece.iter().copied(), style)),
                Stroke::Dashed => {
                    chart.draw_series(DashedLineSeries::new(piece.iter().copied(), 8, 5, style))
                }
                Stroke::Markers => {
                    chart
                        .draw_series(LineSeries::new(piece.iter().copied(), style))
                        .map_err(|e| e.to_string())?;
                    chart.draw_series(
                        piece
                            .iter()
                            .map(|&p| Circle::new(p, 4, style.filled().stroke_width(1))),
                    )
                }
            }
            .map_err(|e| e.to_string())?;
            if first && !series.label.is_empty() {
                let stroke = series.stroke;
                drawn
                    .label(series.label.as_str())
                    .legend(move |(x, y)| match stroke {
                        Stroke::Dashed => {
                            DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, style)
                                .into_dyn()
                        }
                        Stroke::Solid => {
                            PathElement::new(vec![(x, y), (x + 24, y)], style).into_dyn()
                        }
                        Stroke::Markers => Circle::new((x + 12, y), 4, style.filled()).into_dyn(),
                    });
                labelled = true;
            }
            first = false;
        }
        if first && !series.label.is_empty() {
            // Nothing of it is in the window (or on a log axis): keep its legend entry,
            // whose text says why.
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(|e| e.to_string())?
                .label(series.label.as_str())
                .legend(|(x, y)| Circle::new((x + 12, y), 4, RGBColor(160, 160, 160).filled()));
            labelled = true;
        }
    }
    if labelled {
        chart
            .configure_series_labels()
            .position(match panel.legend {
                Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
                Corner::UpperRight => SeriesLabelPosition::UpperRight,
                Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
                Corner::LowerRight => SeriesLabelPosition::LowerRight,
            })
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(0, 0, 0).mix(0.5))
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    let (left, top) = chart.backend_coord(&(x0, y1));
    let (right, bottom) = chart.backend_coord(&(x1, y0));
    Ok((left, top, right, bottom))
}

/// A tick label with as many decimals as ticks about a tenth of `span` apart need, and
/// no "-0".
fn linear_tick(value: f64, span: f64) -> String {
    let step = span / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 9.0) as usize
    } else {
        0
    };
    let text = format!("{value:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

fn x_extent(panel: &Panel) -> Result<(f64, f64), String> {
    if let Some(range) = panel.x_range {
        return checked(range, panel.x_scale);
    }
    let xs = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0));
    // Time axes start and end with the data; a log axis of step sizes gets room for markers.
    let fraction = match panel.x_scale {
        Scale::Linear => 0.0,
        Scale::Log => 0.08,
    };
    padded(extent(xs, panel.x_scale), panel.x_scale, fraction)
}

fn y_extent(panel: &Panel, (x0, x1): (f64, f64)) -> Result<(f64, f64), String> {
    if let Some(range) = panel.y_range {
        return checked(range, panel.y_scale);
    }
    let ys = panel.series.iter().flat_map(|s| {
        s.points
            .iter()
            .filter(move |p| p.0 >= x0 && p.0 <= x1)
            .map(|p| p.1)
    });
    padded(extent(ys, panel.y_scale), panel.y_scale, 0.05)
}

fn checked((a, b): (f64, f64), scale: Scale) -> Result<(f64, f64), String> {
    let positive = scale == Scale::Linear || a > 0.0;
    if a.is_finite() && b.is_finite() && a < b && positive {
        Ok((a, b))
    } else {
        Err(format!("invalid axis range [{a}, {b}]"))
    }
}

fn extent(values: impl Iterator<Item = f64>, scale: Scale) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite() && (scale == Scale::Linear || *v > 0.0))
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Widens a data extent so curves do not run along the frame, and gives a degenerate one
/// (a constant series, or no data) a visible height.
fn padded(extent: Option<(f64, f64)>, scale: Scale, fraction: f64) -> Result<(f64, f64), String> {
    // An empty panel still gets axes (its legend says what is missing).
    let Some((lo, hi)) = extent else {
        return Ok(match scale {
            Scale::Linear => (0.0, 1.0),
            Scale::Log => (1.0, 10.0),
        });
    };
    match scale {
        Scale::Linear => {
            let span = hi - lo;
            if span > 0.0 {
                Ok((lo - fraction * span, hi + fraction * span))
            } else {
                let half = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
                Ok((lo - half, hi + half))
            }
        }
        Scale::Log => {
            let ratio = hi / lo;
            if ratio > 1.0 {
                let widen = ratio.powf(fraction);
                Ok((lo / widen, hi * widen))
            } else {
                Ok((lo / 2.0, hi * 2.0))
            }
        }
    }
}

/// The points of a polyline at which its pixel changes: a 10 s run at 1 ms has ten
/// samples per pixel column, and drawing them all only makes the files larger. Every
/// pixel the line visits is kept, so extremes survive.
fn distinct_pixels(
    points: &[(f64, f64)],
    pixel: impl Fn(&(f64, f64)) -> (i32, i32),
) -> Vec<(f64, f64)> {
    let mut kept: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    let mut last_pixel = None;
    for (k, p) in points.iter().enumerate() {
        let here = pixel(p);
        if last_pixel != Some(here) || k + 1 == points.len() {
            if last_pixel == Some(here) {
                kept.pop();
            }
            kept.push(*p);
            last_pixel = Some(here);
        }
    }
    kept
}

/// Cuts a polyline to the window: the parts inside, each a separate polyline, with the
/// crossing points on the window's edges. plotters does not clip lines to the plotting
/// area by itself, and the SVG would show them running over the axes.
///
/// Clipping is done where the axis is linear, so on a log axis in log10 of the value.
pub fn clip_polyline(
    points: &[(f64, f64)],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    x_scale: Scale,
    y_scale: Scale,
) -> Vec<Vec<(f64, f64)>> {
    let to_axis = |v: f64, scale: Scale| match scale {
        Scale::Linear => v,
        Scale::Log => v.log10(),
    };
    let from_axis = |v: f64, scale: Scale| match scale {
        Scale::Linear => v,
        Scale::Log => 10f64.powf(v),
    };
    let window = (
        to_axis(x0, x_scale),
        to_axis(x1, x_scale),
        to_axis(y0, y_scale),
        to_axis(y1, y_scale),
    );
    let inside =
        |(x, y): (f64, f64)| x >= window.0 && x <= window.1 && y >= window.2 && y <= window.3;
    let back = |(x, y): (f64, f64)| (from_axis(x, x_scale), from_axis(y, y_scale));

    let mapped: Vec<(f64, f64)> = points
        .iter()
        .map(|&(x, y)| (to_axis(x, x_scale), to_axis(y, y_scale)))
        .collect();
    let mut pieces = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    if let [only] = mapped.as_slice() {
        if inside(*only) {
            pieces.push(vec![back(*only)]);
        }
        return pieces;
    }
    for pair in mapped.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        match clip_segment(a, b, window) {
            Some((p, q)) => {
                if current.is_empty() {
                    current.push(back(p));
                } else if p != a {
                    // The segment re-enters: what came before is a finished piece.
                    pieces.push(std::mem::take(&mut current));
                    current.push(back(p));
                }
                current.push(back(q));
                if q != b {
                    pieces.push(std::mem::take(&mut current));
                }
            }
            None => {
                if !current.is_empty() {
                    pieces.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        pieces.push(current);
    }
    pieces
}

/// Liang-Barsky: the part of segment a-b inside the window (x0, x1, y0, y1), if any.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (a.0 + t * dx, a.1 + t * dy)
        }
    };
    Some((at(t0), at(t1)))
}

/// The y interval that shows the bulk of a signal: its extent over the points with
/// x >= `from`, padded, for a "clipped" view when an initial transient is far larger.
pub fn extent_after(points: &[(f64, f64)], from: f64) -> Option<(f64, f64)> {
    extent(
        points.iter().filter(|p| p.0 >= from).map(|p| p.1),
        Scale::Linear,
    )
}

/// One recorded variable for [`time_series`]: its values, one per time.
#[derive(Clone, Copy, Debug)]
pub struct Trace<'a> {
    pub name: &'a str,
    pub unit: Option<&'a str>,
    pub values: &'a [f64],
}

/// The times `time` holds twice in a row: a result's rows just before and just after an
/// event.
pub fn events(time: &[f64]) -> Vec<f64> {
    let mut at: Vec<f64> = time
        .windows(2)
        .filter(|w| w[0] == w[1])
        .map(|w| w[0])
        .collect();
    at.dedup();
    at
}

/// Variables against time: the variables of one unit share a panel (in the order their
/// unit first appears), a variable without a unit has a panel of its own; each panel's
/// y axis names its variables and unit; events are marked; the SVG keeps every point.
pub fn time_series(title: &str, time: &[f64], traces: &[Trace<'_>]) -> Figure {
    let mut groups: Vec<(Option<&str>, Vec<usize>)> = Vec::new();
    for (i, trace) in traces.iter().enumerate() {
        match trace.unit {
            Some(unit) => match groups.iter_mut().find(|(u, _)| *u == Some(unit)) {
                Some((_, members)) => members.push(i),
                None => groups.push((Some(unit), vec![i])),
            },
            None => groups.push((None, vec![i])),
        }
    }
    let columns = if groups.len() <= 2 { 1 } else { 2 };
    let mut figure = Figure::new(title, columns);
    figure.width = if columns == 1 { 1000 } else { 1400 };
    figure.every_point = true;
    let marks = events(time);
    for (unit, members) in groups {
        let names: Vec<&str> = members.iter().map(|&i| traces[i].name).collect();
        let (panel_title, y_label) = match unit {
            Some(unit) => (
                format!("[{unit}]"),
                format!("{} [{unit}]", names.join(", ")),
            ),
            None => (names.join(", "), names.join(", ")),
        };
        let mut panel = Panel::new(panel_title, "time [s]", y_label).events(marks.clone());
        for &i in &members {
            let points = time
                .iter()
                .copied()
                .zip(traces[i].values.iter().copied())
                .collect();
            panel = panel.with(Series::new(traces[i].name, points, i));
        }
        figure = figure.with(panel);
    }
    figure
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine_figure() -> Figure {
        let points: Vec<(f64, f64)> = (0..=200)
            .map(|k| {
                let t = f64::from(k) * 0.05;
                (t, t.sin())
            })
            .collect();
        let clipped: Vec<(f64, f64)> = points.iter().map(|&(t, y)| (t, 5.0 * y)).collect();
        Figure::new("Synthetic check figure", 2)
            .with(
                Panel::new("sine", "time t [s]", "q [rad]")
                    .with(Series::new("sin t", points.clone(), 0))
                    .with(
                        Series::new(
                            "cos t",
                            points.iter().map(|&(t, _)| (t, t.cos())).collect(),
                            1,
                        )
                        .with_stroke(Stroke::Dashed),
                    ),
            )
            .with(
                Panel::new("clipped", "time t [s]", "tau [N.m]")
                    .y_range(-2.0, 2.0)
                    .with(Series::new("5 sin t", clipped, 2)),
            )
            .with(
                Panel::new("log-log", "h [s]", "deviation [rad]")
                    .scales(Scale::Log, Scale::Log)
                    .with(
                        Series::new("order 1", vec![(1e-4, 1e-6), (1e-3, 1e-5), (1e-2, 1e-4)], 3)
                            .with_stroke(Stroke::Markers),
                    ),
            )
    }

    #[test]
    fn a_figure_is_written_as_png_and_svg() {
        let dir = tempfile::tempdir().unwrap();
        let written = sine_figure().write(dir.path(), "check").unwrap();

        let png = fs::read(&written.png).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(png.len() > 10_000, "PNG only {} bytes", png.len());
        let decoder = png::Decoder::new(std::io::Cursor::new(png));
        let reader = decoder.read_info().unwrap();
        assert_eq!(reader.info().width, 1400);

        let svg = fs::read_to_string(&written.svg).unwrap();
        let mut xml = quick_xml::Reader::from_str(&svg);
        let mut texts = Vec::new();
        let mut in_text = false;
        loop {
            match xml.read_event().unwrap() {
                quick_xml::events::Event::Start(e) if e.name().as_ref() == b"text" => {
                    in_text = true
                }
                quick_xml::events::Event::End(e) if e.name().as_ref() == b"text" => in_text = false,
                quick_xml::events::Event::Text(t) if in_text => {
                    texts.push(t.unescape().unwrap().trim().to_string())
                }
                quick_xml::events::Event::Eof => break,
                _ => {}
            }
        }
        assert!(
            texts.iter().any(|t| t == "Synthetic check figure"),
            "{texts:?}"
        );
        assert!(texts.iter().any(|t| t == "tau [N.m]"), "{texts:?}");
    }

    #[test]
    fn clipping_splits_a_curve_where_it_leaves_the_window() {
        let points = [(0.0, 0.0), (1.0, 4.0), (2.0, 0.0)];
        let pieces = clip_polyline(
            &points,
            (0.0, 2.0),
            (-1.0, 2.0),
            Scale::Linear,
            Scale::Linear,
        );
        assert_eq!(
            pieces,
            vec![vec![(0.0, 0.0), (0.5, 2.0)], vec![(1.5, 2.0), (2.0, 0.0)]]
        );
    }

    #[test]
    fn clipping_keeps_a_curve_inside_the_window_whole() {
        let points = [(1e-3, 1e-2), (1e-2, 1e-1)];
        let pieces = clip_polyline(&points, (1e-4, 1.0), (1e-3, 1.0), Scale::Log, Scale::Log);
        assert_eq!(pieces.len(), 1);
        assert_eq!(pieces[0].len(), 2);
    }
}

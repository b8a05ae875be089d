//! A small SVG line-chart writer for the command's figures: axes with
//! "nice" ticks and unit labels, lines, markers, vertical event lines, a
//! legend, and the plotted data embedded as JSON in `<metadata>` so a figure
//! can be checked (and re-plotted) from its file alone.
//!
//! Hand-written rather than plotters: plotters' text layout needs a font
//! backend (system fonts through C libraries, or a bundled font file), while
//! an SVG leaves text to the browser.

use std::fmt::Write;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    Dashed,
    Markers,
    /// Vertical bars from y = 0, [`Series::bar_width`] wide (default 0.8
    /// of the closest spacing of the series' x values).
    Bars,
}

#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    /// Palette index; None takes the series' position.
    pub color: Option<usize>,
    /// Width of [`Style::Bars`] in x units.
    pub bar_width: Option<f64>,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, style: Style) -> Series {
        Series { label: label.into(), points, style, color: None, bar_width: None }
    }

    pub fn color(mut self, c: usize) -> Series {
        self.color = Some(c);
        self
    }

    pub fn bar_width(mut self, w: f64) -> Series {
        self.bar_width = Some(w);
        self
    }
}

#[derive(Debug, Clone, Default)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Vertical lines at x with a label (critical or zero-σ speeds).
    pub markers: Vec<(f64, String)>,
    /// Named x positions instead of numeric ticks (bar charts of parameters).
    pub categories: Vec<(f64, String)>,
}

const PALETTE: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
const W: f64 = 760.0;
const H: f64 = 470.0;
const LEFT: f64 = 90.0;
const RIGHT: f64 = 30.0;
const TOP: f64 = 50.0;
const BOTTOM: f64 = 60.0;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Tick positions covering [lo, hi] with a step of 1, 2 or 5 × 10^k.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = (hi - lo).abs().max(1e-300);
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let start = (lo / step).ceil() * step;
    let mut t = Vec::new();
    let mut x = start;
    while x <= hi + 1e-9 * step {
        t.push(if x.abs() < 1e-12 * step { 0.0 } else { x });
        x += step;
    }
    t
}

pub fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        s.replace(".0e", "e")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// The plot area's data ranges and size, and the map from data to pixels.
struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    pw: f64,
    ph: f64,
}

impl Frame {
    fn sx(&self, x: f64) -> f64 {
        LEFT + (x - self.x0) / (self.x1 - self.x0) * self.pw
    }

    fn sy(&self, y: f64) -> f64 {
        TOP + self.ph - (y - self.y0) / (self.y1 - self.y0) * self.ph
    }
}

/// Whether both coordinates of a point are finite.
fn finite(p: &&(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

/// A bar series' bar width: its own, or 0.8 of the smallest gap between
/// its x values.
fn bar_width(se: &Series) -> f64 {
    se.bar_width.unwrap_or_else(|| {
        let mut xs: Vec<f64> = se.points.iter().map(|p| p.0).filter(|x| x.is_finite()).collect();
        xs.sort_by(f64::total_cmp);
        let gap = xs.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min);
        if gap.is_finite() {
            0.8 * gap
        } else {
            1.0
        }
    })
}

impl Chart {
    /// The chart as a standalone SVG document, its data in a JSON metadata
    /// element.
    pub fn to_svg(&self) -> String {
        let (frame, all) = self.frame();
        let mut s = String::new();
        self.header(&mut s);
        self.axes(&mut s, &frame);
        self.series_svg(&mut s, &frame);
        self.legend(&mut s, &frame, &all);
        s.push_str("</svg>\n");
        s
    }

    /// The data's finite points (bars' edges and categories included) and
    /// the frame that holds them, padded, with zero kept on the axis when
    /// the data start near it (σ curves).
    fn frame(&self) -> (Frame, Vec<(f64, f64)>) {
        let mut all: Vec<(f64, f64)> =
            self.series.iter().flat_map(|s| s.points.iter().filter(finite).copied()).collect();
        for se in self.series.iter().filter(|s| s.style == Style::Bars) {
            let w = bar_width(se);
            for p in se.points.iter().filter(finite) {
                all.push((p.0 - 0.5 * w, 0.0));
                all.push((p.0 + 0.5 * w, 0.0));
            }
        }
        for (x, _) in &self.categories {
            all.push((*x, 0.0));
        }
        let (mut x0, mut x1) =
            all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let (mut y0, mut y1) =
            all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        if y1 <= y0 {
            let d = if y0 == 0.0 { 1.0 } else { y0.abs() * 0.1 };
            y0 -= d;
            y1 += d;
        }
        let pad = 0.05 * (y1 - y0);
        y0 = if y0 >= 0.0 && y0 < 0.3 * (y1 - y0) { 0.0 } else { y0 - pad };
        y1 += pad;
        (Frame { x0, x1, y0, y1, pw: W - LEFT - RIGHT, ph: H - TOP - BOTTOM }, all)
    }

    /// The opening tag, the title, the data as JSON metadata, the
    /// background and the heading.
    fn header(&self, s: &mut String) {
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="13">"#
        );
        let _ = writeln!(s, r#"<title>{}</title>"#, escape(&self.title));
        let data: Vec<String> = self
            .series
            .iter()
            .map(|se| {
                let pts: Vec<String> =
                    se.points.iter().map(|(x, y)| format!("[{},{}]", json_num(*x), json_num(*y))).collect();
                format!(r#"{{"label":{},"points":[{}]}}"#, json_str(&se.label), pts.join(","))
            })
            .collect();
        let _ = writeln!(
            s,
            r#"<metadata id="data">{{"x_label":{},"y_label":{},"series":[{}]}}</metadata>"#,
            json_str(&self.x_label),
            json_str(&self.y_label),
            escape(&data.join(","))
        );
        let _ = writeln!(s, r##"<rect x="0" y="0" width="{W}" height="{H}" fill="#ffffff"/>"##);
        let _ = writeln!(
            s,
            r#"<text x="{}" y="28" text-anchor="middle" font-size="16" font-weight="bold">{}</text>"#,
            W / 2.0,
            escape(&self.title)
        );
    }

    /// Grid lines and ticks, the plot's box, the axis labels and the
    /// markers.
    fn axes(&self, s: &mut String, f: &Frame) {
        let (pw, ph) = (f.pw, f.ph);
        let xticks: Vec<(f64, String)> = if self.categories.is_empty() {
            nice_ticks(f.x0, f.x1, 8).into_iter().map(|t| (t, format_tick(t))).collect()
        } else {
            self.categories.clone()
        };
        for (t, label) in xticks {
            let x = f.sx(t);
            let _ =
                writeln!(s, r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{:.1}" stroke="#e5e5e5"/>"##, TOP + ph);
            let _ = writeln!(
                s,
                r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                TOP + ph + 18.0,
                escape(&label)
            );
        }
        for t in nice_ticks(f.y0, f.y1, 6) {
            let y = f.sy(t);
            let _ =
                writeln!(s, r##"<line x1="{LEFT}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e5e5e5"/>"##, LEFT + pw);
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
                LEFT - 6.0,
                y + 4.0,
                format_tick(t)
            );
        }
        let _ =
            writeln!(s, r##"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="none" stroke="#333333"/>"##);
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            LEFT + pw / 2.0,
            H - 14.0,
            escape(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text x="20" y="{:.1}" text-anchor="middle" transform="rotate(-90 20 {:.1})">{}</text>"#,
            TOP + ph / 2.0,
            TOP + ph / 2.0,
            escape(&self.y_label)
        );
        for (x, label) in &self.markers {
            if *x < f.x0 || *x > f.x1 {
                continue;
            }
            let px = f.sx(*x);
            let _ = writeln!(
                s,
                r##"<line x1="{px:.1}" y1="{TOP}" x2="{px:.1}" y2="{:.1}" stroke="#777777" stroke-dasharray="2,3"/>"##,
                TOP + ph
            );
            let _ = writeln!(
                s,
                r##"<text x="{:.1}" y="{:.1}" font-size="11" fill="#555555">{}</text>"##,
                px + 3.0,
                TOP + ph - 6.0,
                escape(label)
            );
        }
    }

    /// Every series, clipped to the plot: lines broken at gaps, bars,
    /// markers.
    fn series_svg(&self, s: &mut String, f: &Frame) {
        let (pw, ph) = (f.pw, f.ph);
        let _ =
            writeln!(s, r#"<clipPath id="plot"><rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}"/></clipPath>"#);
        for (k, se) in self.series.iter().enumerate() {
            let color = PALETTE[se.color.unwrap_or(k) % PALETTE.len()];
            match se.style {
                Style::Line | Style::Dashed => {
                    let dash = if se.style == Style::Dashed { r#" stroke-dasharray="6,4""# } else { "" };
                    // Break the line where the data has gaps (non-finite points).
                    let mut run: Vec<String> = Vec::new();
                    let flush = |run: &mut Vec<String>, s: &mut String| {
                        if run.len() > 1 {
                            let _ = writeln!(
                                s,
                                r#"<polyline clip-path="url(#plot)" fill="none" stroke="{color}" stroke-width="2"{dash} points="{}"/>"#,
                                run.join(" ")
                            );
                        }
                        run.clear();
                    };
                    for p in &se.points {
                        if p.0.is_finite() && p.1.is_finite() {
                            run.push(format!("{:.2},{:.2}", f.sx(p.0), f.sy(p.1)));
                        } else {
                            flush(&mut run, s);
                        }
                    }
                    flush(&mut run, s);
                }
                Style::Bars => {
                    let w = bar_width(se);
                    for p in se.points.iter().filter(finite) {
                        let (xa, xb) = (f.sx(p.0 - 0.5 * w), f.sx(p.0 + 0.5 * w));
                        let (ya, yb) = (f.sy(p.1.max(0.0)), f.sy(p.1.min(0.0)));
                        let _ = writeln!(
                            s,
                            r#"<rect clip-path="url(#plot)" x="{xa:.2}" y="{ya:.2}" width="{:.2}" height="{:.2}" fill="{color}" fill-opacity="0.6" stroke="{color}"/>"#,
                            (xb - xa).max(0.5),
                            (yb - ya).max(0.0)
                        );
                    }
                }
                Style::Markers => {
                    for p in se.points.iter().filter(finite) {
                        let (x, y) = (f.sx(p.0), f.sy(p.1));
                        let _ = writeln!(
                            s,
                            r#"<circle clip-path="url(#plot)" cx="{x:.2}" cy="{y:.2}" r="3.5" fill="none" stroke="{color}" stroke-width="1.5"/>"#
                        );
                    }
                }
            }
        }
    }

    /// The legend, in the corner of the plot with the fewest data points.
    fn legend(&self, s: &mut String, f: &Frame, all: &[(f64, f64)]) {
        let (pw, ph) = (f.pw, f.ph);
        let lh = 8.0 + 18.0 * self.series.len() as f64;
        let corners = [
            (LEFT + pw - 250.0, TOP + 10.0),
            (LEFT + 10.0, TOP + 10.0),
            (LEFT + pw - 250.0, TOP + ph - 10.0 - lh),
            (LEFT + 10.0, TOP + ph - 10.0 - lh),
        ];
        let crowd = |(cx, cy): (f64, f64)| {
            all.iter().filter(|p| (cx..cx + 240.0).contains(&f.sx(p.0)) && (cy..cy + lh).contains(&f.sy(p.1))).count()
        };
        let (lx, ly) = corners.iter().copied().min_by_key(|c| crowd(*c)).unwrap_or(corners[0]);
        let _ = writeln!(
            s,
            r##"<rect x="{lx}" y="{ly}" width="240" height="{lh}" fill="#ffffff" fill-opacity="0.85" stroke="#cccccc"/>"##
        );
        for (k, se) in self.series.iter().enumerate() {
            let color = PALETTE[se.color.unwrap_or(k) % PALETTE.len()];
            let y = ly + 16.0 + 18.0 * k as f64;
            match se.style {
                Style::Bars => {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{}" y="{:.1}" width="16" height="10" fill="{color}" fill-opacity="0.6" stroke="{color}"/>"#,
                        lx + 10.0,
                        y - 9.0
                    );
                }
                Style::Markers => {
                    let _ = writeln!(
                        s,
                        r#"<circle cx="{}" cy="{:.1}" r="3.5" fill="none" stroke="{color}" stroke-width="1.5"/>"#,
                        lx + 18.0,
                        y - 4.0
                    );
                }
                _ => {
                    let dash = if se.style == Style::Dashed { r#" stroke-dasharray="6,4""# } else { "" };
                    let _ = writeln!(
                        s,
                        r#"<line x1="{}" y1="{:.1}" x2="{}" y2="{:.1}" stroke="{color}" stroke-width="2"{dash}/>"#,
                        lx + 6.0,
                        y - 4.0,
                        lx + 30.0,
                        y - 4.0
                    );
                }
            }
            let _ = writeln!(s, r#"<text x="{}" y="{y:.1}">{}</text>"#, lx + 38.0, escape(&se.label));
        }
    }
}

fn json_num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:e}")
    } else {
        "null".into()
    }
}

fn json_str(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice() {
        assert_eq!(nice_ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(format_tick(2.5e-5), "2.5e-5");
        assert_eq!(format_tick(0.25), "0.25");
    }
}

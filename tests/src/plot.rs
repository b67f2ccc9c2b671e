//! Time plots as self-contained SVG: one output, several laws, axes with ticks, a legend.

use std::fmt::Write as _;

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series<'a> {
    /// Legend text.
    pub label: &'a str,
    /// x values.
    pub x: &'a [f64],
    /// y values.
    pub y: &'a [f64],
}

const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];

fn nice_step(span: f64) -> f64 {
    let raw = span / 6.0;
    let magnitude = 10f64.powf(raw.log10().floor());
    let norm = raw / magnitude;
    let step = if norm < 1.5 {
        1.0
    } else if norm < 3.5 {
        2.0
    } else if norm < 7.5 {
        5.0
    } else {
        10.0
    };
    step * magnitude
}

fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let step = nice_step((hi - lo).max(1e-12));
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * step {
        out.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    out
}

fn label(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// An SVG document's opening: its size, a white background and a centred title (in a
/// font `font_size + 3`); the caller closes it with `</svg>`.
pub fn svg_start(width: f64, height: f64, font_size: f64, title: &str) -> String {
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="{font_size}">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="24" text-anchor="middle" font-size="{}">{title}</text>"#,
        width / 2.0,
        font_size + 3.0
    );
    svg
}

/// An SVG line plot.
pub fn line_plot(title: &str, x_label: &str, y_label: &str, series: &[Series<'_>]) -> String {
    let (width, height) = (900.0, 420.0);
    let (left, right, top, bottom) = (80.0, 20.0, 40.0, 55.0);
    let x_max = series
        .iter()
        .flat_map(|s| s.x.iter())
        .fold(f64::MIN, |m, v| m.max(*v));
    let x_min = series
        .iter()
        .flat_map(|s| s.x.iter())
        .fold(f64::MAX, |m, v| m.min(*v));
    let y_abs = series
        .iter()
        .flat_map(|s| s.y.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-9);
    let (y_min, y_max) = (-1.1 * y_abs, 1.1 * y_abs);
    let px = |x: f64| left + (x - x_min) / (x_max - x_min).max(1e-12) * (width - left - right);
    let py = |y: f64| top + (y_max - y) / (y_max - y_min) * (height - top - bottom);
    let mut svg = svg_start(width, height, 13.0, title);
    for t in ticks(x_min, x_max) {
        let x = px(t);
        let _ = writeln!(
            svg,
            r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{:.1}" stroke="#e5e5e5"/>"##,
            height - bottom
        );
        let _ = writeln!(
            svg,
            r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            height - bottom + 18.0,
            label(t)
        );
    }
    for t in ticks(y_min, y_max) {
        let y = py(t);
        let _ = writeln!(
            svg,
            r##"<line x1="{left}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#e5e5e5"/>"##,
            width - right
        );
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
            left - 6.0,
            y + 4.0,
            label(t)
        );
    }
    let _ = writeln!(
        svg,
        r#"<rect x="{left}" y="{top}" width="{:.1}" height="{:.1}" fill="none" stroke="black"/>"#,
        width - left - right,
        height - top - bottom
    );
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{x_label}</text>"#,
        (left + width - right) / 2.0,
        height - 12.0
    );
    let _ = writeln!(
        svg,
        r#"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle">{y_label}</text>"#,
        (top + height - bottom) / 2.0
    );
    for (i, s) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let stride = (s.x.len() / 3000).max(1);
        let mut points = String::new();
        for (x, y) in s.x.iter().zip(s.y).step_by(stride) {
            let _ = write!(points, "{:.1},{:.1} ", px(*x), py(*y));
        }
        let _ = writeln!(
            svg,
            r#"<polyline fill="none" stroke="{colour}" stroke-width="1.4" points="{points}"/>"#
        );
    }
    // The legend last, on a white box, so no line runs through it.
    let legend_x = width - right - 178.0;
    let _ = writeln!(
        svg,
        r##"<rect x="{legend_x}" y="{}" width="170" height="{}" fill="white" fill-opacity="0.9" stroke="#bbbbbb"/>"##,
        top + 6.0,
        18.0 * series.len() as f64 + 8.0
    );
    for (i, s) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let ly = top + 18.0 + 18.0 * i as f64;
        let lx = legend_x + 8.0;
        let _ = writeln!(
            svg,
            r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{colour}" stroke-width="3"/>"#,
            lx + 24.0
        );
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="{}">{}</text>"#,
            lx + 30.0,
            ly + 4.0,
            s.label
        );
    }
    svg.push_str("</svg>\n");
    svg
}

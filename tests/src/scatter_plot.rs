//! Scatter plots as self-contained SVG: groups of labelled points, dashed reference lines.

use std::fmt::Write as _;

use crate::plot::svg_start;

/// One kind of point, drawn in one colour and marker.
#[derive(Debug, Clone)]
pub struct Group {
    /// Legend text.
    pub label: String,
    /// (x, y, text beside the point; empty for none).
    pub points: Vec<(f64, f64, String)>,
    /// Squares instead of circles.
    pub square: bool,
}

const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo > hi {
        return (0.0, 1.0);
    }
    let pad = 0.06 * (hi - lo).max(1e-3);
    (lo - pad, hi + pad)
}

/// A scatter plot; `vertical` draws a dashed line at each x with its label.
pub fn scatter(
    title: &str,
    x_label: &str,
    y_label: &str,
    groups: &[Group],
    vertical: &[(f64, &str)],
) -> String {
    let (width, height) = (900.0, 560.0);
    let (left, right, top, bottom) = (80.0, 200.0, 40.0, 55.0);
    let all = || groups.iter().flat_map(|g| g.points.iter());
    let (x_min, x_max) = range(all().map(|p| p.0).chain(vertical.iter().map(|v| v.0)));
    let (y_min, y_max) = range(all().map(|p| p.1));
    let px = |x: f64| left + (x - x_min) / (x_max - x_min) * (width - left - right);
    let py = |y: f64| top + (y_max - y) / (y_max - y_min) * (height - top - bottom);
    let mut svg = svg_start(width, height, 12.0, title);
    let _ = writeln!(
        svg,
        r#"<rect x="{left}" y="{top}" width="{:.1}" height="{:.1}" fill="none" stroke="black"/>"#,
        width - left - right,
        height - top - bottom
    );
    for (i, (lo, hi)) in [(x_min, x_max), (y_min, y_max)].into_iter().enumerate() {
        for k in 0..=5 {
            let v = lo + (hi - lo) * k as f64 / 5.0;
            if i == 0 {
                let _ = writeln!(
                    svg,
                    r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{v:.2}</text>"#,
                    px(v),
                    height - bottom + 18.0
                );
            } else {
                let _ = writeln!(
                    svg,
                    r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{v:.2}</text>"#,
                    left - 6.0,
                    py(v) + 4.0
                );
            }
        }
    }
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
    for (i, (x, text)) in vertical.iter().enumerate() {
        let _ = writeln!(
            svg,
            r##"<line x1="{0:.1}" y1="{top}" x2="{0:.1}" y2="{1:.1}" stroke="#888888" stroke-dasharray="5 4"/><text x="{2:.1}" y="{3:.1}" fill="#555555">{text}</text>"##,
            px(*x),
            height - bottom,
            px(*x) + 4.0,
            top + 14.0 + 14.0 * i as f64
        );
    }
    for (i, g) in groups.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        for (x, y, text) in g
            .points
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
        {
            let (cx, cy) = (px(*x), py(*y));
            if g.square {
                let _ = writeln!(
                    svg,
                    r#"<rect x="{:.1}" y="{:.1}" width="8" height="8" fill="{colour}"/>"#,
                    cx - 4.0,
                    cy - 4.0
                );
            } else {
                let _ = writeln!(
                    svg,
                    r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="4" fill="{colour}"/>"#
                );
            }
            if !text.is_empty() {
                let _ = writeln!(
                    svg,
                    r#"<text x="{:.1}" y="{:.1}" font-size="10">{text}</text>"#,
                    cx + 6.0,
                    cy - 4.0
                );
            }
        }
        let ly = top + 12.0 + 18.0 * i as f64;
        let lx = width - right + 14.0;
        let marker = if g.square {
            format!(
                r#"<rect x="{}" y="{}" width="8" height="8" fill="{colour}"/>"#,
                lx - 4.0,
                ly - 4.0
            )
        } else {
            format!(r#"<circle cx="{lx}" cy="{ly}" r="4" fill="{colour}"/>"#)
        };
        let _ = writeln!(
            svg,
            r#"{marker}<text x="{}" y="{}">{}</text>"#,
            lx + 10.0,
            ly + 4.0,
            g.label
        );
    }
    svg.push_str("</svg>\n");
    svg
}

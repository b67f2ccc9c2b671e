//! Latency histograms as self-contained SVG: bins that double in width, drawn equally wide
//! on a log time axis, counts on a log scale (so the rare long waits show beside the bulk).

use std::fmt::Write as _;

use suspd::runtime::stats::LogBins;

/// An SVG bar chart of `bins` (upper edges in µs).
pub fn histogram_plot(title: &str, x_label: &str, bins: &LogBins) -> String {
    let (width, height) = (900.0, 380.0);
    let (left, right, top, bottom) = (80.0, 20.0, 40.0, 60.0);
    let n = bins.counts.len().max(1) as f64;
    let peak = bins.counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let decades = peak.log10().ceil().max(1.0);
    let plot_w = width - left - right;
    let plot_h = height - top - bottom;
    let bar_w = plot_w / n;
    // log10(count) over 0..decades; a count of 1 gets a sliver so it is seen.
    let bar_h = |count: u64| -> f64 {
        if count == 0 {
            0.0
        } else {
            ((count as f64).log10() / decades * plot_h).max(2.0)
        }
    };
    let mut svg = crate::plot::svg_start(width, height, 12.0, title);
    for d in 0..=decades as u32 {
        let y = top + plot_h - f64::from(d) / decades * plot_h;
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
            10u64.pow(d)
        );
    }
    for (i, (upper, count)) in bins.upper_us.iter().zip(&bins.counts).enumerate() {
        let x = left + i as f64 * bar_w;
        let h = bar_h(*count);
        let _ = writeln!(
            svg,
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{h:.1}" fill="#1f77b4"><title>≤ {upper:.1} µs: {count}</title></rect>"##,
            x + 1.0,
            top + plot_h - h,
            (bar_w - 2.0).max(1.0)
        );
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
            x + bar_w,
            top + plot_h + 16.0,
            edge_label(*upper)
        );
    }
    let _ = writeln!(
        svg,
        r#"<rect x="{left}" y="{top}" width="{plot_w:.1}" height="{plot_h:.1}" fill="none" stroke="black"/>"#
    );
    let _ = writeln!(
        svg,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{x_label}</text>"#,
        left + plot_w / 2.0,
        height - 14.0
    );
    let _ = writeln!(
        svg,
        r#"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle">count (log scale)</text>"#,
        top + plot_h / 2.0
    );
    svg.push_str("</svg>\n");
    svg
}

fn edge_label(us: f64) -> String {
    if us >= 1000.0 {
        format!("{:.0}m", us / 1000.0)
    } else {
        format!("{us:.0}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_bar_per_bin_with_heights_on_a_log_scale() {
        let bins = LogBins {
            upper_us: vec![1.0, 2.0, 4.0, 8.0],
            counts: vec![0, 10, 1000, 1],
        };
        let svg = histogram_plot("t", "µs", &bins);
        assert_eq!(svg.matches("<title>").count(), 4);
        assert!(svg.contains("≤ 4.0 µs: 1000"));
        // 1000 is three decades of three: the full height; 10 is a third of it.
        assert!(svg.contains(r#"height="280.0""#), "{svg}");
        assert!(svg.contains(r#"height="93.3""#), "{svg}");
    }
}

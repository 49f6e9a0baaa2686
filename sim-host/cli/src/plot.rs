//! PNG charts for reports, with text from a built-in 8x8 bitmap font so that plots carry
//! their labels on any machine (plotters' own text needs system fonts).
use std::path::Path;

use font8x8::{UnicodeFonts, BASIC_FONTS};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One bar: a label, a value, an optional interval and the text printed after it.
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    /// Label left of the bar.
    pub label: String,
    /// Value, drawn as the bar's length (clamped to the chart's axis).
    pub value: f64,
    /// (low, high) drawn as an error bar, in the value's units.
    pub interval: Option<(f64, f64)>,
    /// Printed right of the bar.
    pub text: String,
}

impl Bar {
    /// A success rate in [0, 1] with its interval, printed as a percentage.
    pub fn rate(label: &str, value: f64, interval: (f64, f64)) -> Self {
        Bar {
            label: label.into(),
            value,
            interval: Some(interval),
            text: format!("{:.1}%", 100.0 * value),
        }
    }
}

/// A titled group of bars (one panel of a chart).
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Bars from top to bottom.
    pub bars: Vec<Bar>,
}

/// How bar lengths map to values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Axis {
    /// Every panel from 0 to 1, with grid lines and ticks at 0, 50 and 100%.
    Fraction,
    /// Each panel from 0 to its own largest value, no ticks: the bars' texts carry the numbers.
    PerPanel,
}

const GLYPH: i32 = 8;
const ROW: i32 = 18;
const LABEL_WIDTH: i32 = 34 * GLYPH;
const BAR_WIDTH: i32 = 420;
/// Characters of a bar's text that fit right of the bar.
const TEXT_CHARS: usize = 22;
const TEXT_WIDTH: i32 = TEXT_CHARS as i32 * GLYPH;
const MARGIN: i32 = 12;

/// Draws `text` with its top-left corner at `(x, y)`, `scale` pixels per font pixel.
pub fn draw_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    text: &str,
    scale: i32,
    color: &RGBColor,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    for (i, c) in text.chars().enumerate() {
        let glyph = BASIC_FONTS.get(c).unwrap_or([0xff; 8]);
        let left = x + i as i32 * GLYPH * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let (px, py) = (left + col * scale, y + row as i32 * scale);
                    // A filled rectangle covers [x0, x1) x [y0, y1).
                    area.draw(&Rectangle::new(
                        [(px, py), (px + scale, py + scale)],
                        color.filled(),
                    ))?;
                }
            }
        }
    }
    Ok(())
}

/// Horizontal bar charts, one panel per group, stacked, each bar with its label on the left and
/// its text on the right.
pub fn bar_chart(path: &Path, title: &str, panels: &[Panel], axis: Axis) -> anyhow::Result<()> {
    let rows: i32 = panels.iter().map(|p| p.bars.len() as i32 + 2).sum();
    let width = (MARGIN * 3 + LABEL_WIDTH + BAR_WIDTH + TEXT_WIDTH) as u32;
    let height = (MARGIN * 2 + 2 * ROW + rows * ROW + ROW) as u32;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    draw_text(&root, (MARGIN, MARGIN), title, 2, &BLACK)?;
    let x0 = MARGIN * 2 + LABEL_WIDTH;
    let mut y = MARGIN + 2 * ROW + ROW / 2;
    for panel in panels {
        let max = match axis {
            Axis::Fraction => 1.0,
            Axis::PerPanel => panel.bars.iter().map(|b| b.value).fold(0.0, f64::max),
        };
        let x_of = |v: f64| {
            let share = if max > 0.0 { v / max } else { 0.0 };
            x0 + (share.clamp(0.0, 1.0) * f64::from(BAR_WIDTH)).round() as i32
        };
        draw_text(&root, (MARGIN, y), &panel.title, 1, &BLACK)?;
        y += ROW;
        for bar in &panel.bars {
            let label: String = bar.label.chars().take(34).collect();
            draw_text(&root, (MARGIN, y + 3), &label, 1, &BLACK)?;
            root.draw(&Rectangle::new(
                [(x0, y + 2), (x_of(bar.value), y + ROW - 4)],
                RGBColor(70, 120, 190).filled(),
            ))?;
            if let Some((low, high)) = bar.interval {
                let (lo, hi) = (x_of(low), x_of(high));
                let mid = y + ROW / 2 - 1;
                root.draw(&PathElement::new(vec![(lo, mid), (hi, mid)], BLACK))?;
                for end in [lo, hi] {
                    root.draw(&PathElement::new(
                        vec![(end, mid - 4), (end, mid + 4)],
                        BLACK,
                    ))?;
                }
            }
            let text: String = bar.text.chars().take(TEXT_CHARS).collect();
            draw_text(&root, (x0 + BAR_WIDTH + 8, y + 3), &text, 1, &BLACK)?;
            y += ROW;
        }
        y += ROW;
    }
    if axis == Axis::Fraction {
        for (v, tick) in [(0.0, "0%"), (0.5, "50%"), (1.0, "100%")] {
            let x = x0 + (v * f64::from(BAR_WIDTH)).round() as i32;
            root.draw(&PathElement::new(
                vec![(x, MARGIN + 2 * ROW + ROW / 2), (x, y - ROW)],
                RGBColor(180, 180, 180),
            ))?;
            draw_text(&root, (x - GLYPH, y - ROW + 4), tick, 1, &BLACK)?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_is_a_png_whose_size_follows_its_rows() {
        let dir = std::env::temp_dir().join(format!("mv-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bars.png");
        let bar = |label: &str, value| Bar::rate(label, value, (value - 0.05, value + 0.05));
        let panels = vec![Panel {
            title: "reach".into(),
            bars: vec![bar("oracle", 1.0), bar("random", 0.1)],
        }];
        bar_chart(&path, "success", &panels, Axis::Fraction).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        // The IHDR chunk holds width and height big-endian at bytes 16..24.
        let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!(height as i32, MARGIN * 2 + 2 * ROW + 4 * ROW + ROW);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! PNG charts for the reports: horizontal bar charts, a controller-by-task heat map, and the
//! drawing they share (text style, colour scale, atomic PNG files).
//!
//! Text is set in DejaVu Sans, compiled in from `sim-host/cli/fonts/` (its licence beside it),
//! so a chart renders the same on any machine, with no system fonts.
use std::path::Path;
use std::sync::OnceLock;

use anyhow::{anyhow, Context};
use image::ImageEncoder;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use microvalue_model::atomic_file;

/// The area every chart draws on.
pub type Canvas<'b> = DrawingArea<BitMapBackend<'b>, Shift>;

const FAMILY: &str = "DejaVu Sans";
static FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// Registers the shipped font with plotters, once per process.
fn register_font() -> anyhow::Result<()> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
                .map_err(|_| "the shipped font DejaVuSans.ttf does not parse".to_string())
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

/// Text of `size` pixels in the shipped font.
pub fn text(size: u32) -> TextStyle<'static> {
    (FAMILY, f64::from(size)).into_font().color(&BLACK)
}

/// `style` anchored at `h` horizontally and the vertical centre.
pub fn anchored(style: TextStyle<'static>, h: HPos) -> TextStyle<'static> {
    style.pos(Pos::new(h, VPos::Center))
}

/// Draws a `width` x `height` chart with `draw` and writes it to `path` as a PNG, atomically
/// (a reader never sees half a file).
pub fn render(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&Canvas<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    register_font()?;
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&rgb, width, height, image::ColorType::Rgb8)
        .context("encoding the PNG")?;
    atomic_file::write(path, &png).with_context(|| format!("writing {}", path.display()))
}

/// A colour for a success rate in [0, 1]: red through yellow to green (ColorBrewer's RdYlGn
/// end and middle points), so that black text stays readable on every cell.
pub fn success_colour(rate: f64) -> RGBColor {
    const LOW: (f64, f64, f64) = (215.0, 48.0, 39.0);
    const MID: (f64, f64, f64) = (254.0, 224.0, 139.0);
    const HIGH: (f64, f64, f64) = (26.0, 152.0, 80.0);
    let t = rate.clamp(0.0, 1.0);
    let (a, b, s) = if t < 0.5 {
        (LOW, MID, t * 2.0)
    } else {
        (MID, HIGH, t * 2.0 - 1.0)
    };
    let mix = |x: f64, y: f64| (x + (y - x) * s).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// One bar: a label, a value and the text printed after it.
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    /// Label left of the bar.
    pub label: String,
    /// Value, drawn as the bar's length (clamped to the chart's axis).
    pub value: f64,
    /// Printed right of the bar.
    pub text: String,
}

/// A titled group of bars (one panel of a chart), each panel scaled from 0 to its own largest
/// value: the bars' texts carry the numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Bars from top to bottom.
    pub bars: Vec<Bar>,
}

const ROW: i32 = 22;
const MARGIN: i32 = 14;
const BAR_WIDTH: i32 = 420;
const TEXT_WIDTH: i32 = 190;
const LABEL_WIDTH: i32 = 300;

/// Horizontal bar charts, one panel per group, stacked, each bar with its label on the left and
/// its text on the right.
pub fn bar_chart(path: &Path, title: &str, panels: &[Panel]) -> anyhow::Result<()> {
    let rows: i32 = panels.iter().map(|p| p.bars.len() as i32 + 2).sum();
    let width = (MARGIN * 3 + LABEL_WIDTH + BAR_WIDTH + TEXT_WIDTH) as u32;
    let height = (MARGIN * 2 + 2 * ROW + rows * ROW) as u32;
    render(path, (width, height), |root| {
        root.draw_text(title, &text(20), (MARGIN, MARGIN))?;
        let x0 = MARGIN * 2 + LABEL_WIDTH;
        let mut y = MARGIN + 2 * ROW;
        for panel in panels {
            let max = panel.bars.iter().map(|b| b.value).fold(0.0, f64::max);
            let x_of = |v: f64| {
                let share = if max > 0.0 { v / max } else { 0.0 };
                x0 + (share.clamp(0.0, 1.0) * f64::from(BAR_WIDTH)).round() as i32
            };
            root.draw_text(&panel.title, &text(15), (MARGIN, y + 4))?;
            y += ROW;
            for bar in &panel.bars {
                let mid = y + ROW / 2;
                root.draw_text(&bar.label, &anchored(text(13), HPos::Right), (x0 - 8, mid))?;
                root.draw(&Rectangle::new(
                    [(x0, y + 3), (x_of(bar.value), y + ROW - 3)],
                    RGBColor(70, 120, 190).filled(),
                ))?;
                root.draw_text(
                    &bar.text,
                    &anchored(text(13), HPos::Left),
                    (x0 + BAR_WIDTH + 8, mid),
                )?;
                y += ROW;
            }
            y += ROW;
        }
        Ok(())
    })
}

/// A success rate with its 95% interval, one cell of a [`heat_map`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rate {
    /// Share of successful episodes.
    pub value: f64,
    /// Its 95% interval.
    pub interval: (f64, f64),
}

/// Success of every controller (rows) on every task (columns).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Row labels, top to bottom.
    pub rows: Vec<String>,
    /// Column headings, left to right: a first and a second line (scenario, task).
    pub columns: Vec<(String, String)>,
    /// `cells[row][column]`; `None` where the controller was not evaluated on the task.
    pub cells: Vec<Vec<Option<Rate>>>,
}

const CELL_WIDTH: i32 = 118;
const CELL_HEIGHT: i32 = 46;

/// The controller-by-task heat map: colour = success rate, the rate and its interval written
/// in the cell, a colour bar under it.
pub fn heat_map(path: &Path, title: &str, grid: &Grid) -> anyhow::Result<()> {
    let label_width = 12
        + grid
            .rows
            .iter()
            .map(|r| 8 * r.chars().count() as i32)
            .max()
            .unwrap_or(0)
            .max(120);
    let columns = grid.columns.len() as i32;
    let top = MARGIN + 40 + 2 * ROW;
    let width = (MARGIN * 2 + label_width + columns.max(3) * CELL_WIDTH) as u32;
    let height = (top + grid.rows.len() as i32 * CELL_HEIGHT + 70 + MARGIN) as u32;
    render(path, (width, height), |root| {
        root.draw_text(title, &text(20), (MARGIN, MARGIN))?;
        let x0 = MARGIN + label_width;
        for (c, (first, second)) in grid.columns.iter().enumerate() {
            let centre = x0 + c as i32 * CELL_WIDTH + CELL_WIDTH / 2;
            let style = anchored(text(14), HPos::Center);
            root.draw_text(first, &style, (centre, top - 2 * ROW + ROW / 2))?;
            root.draw_text(second, &style, (centre, top - ROW + ROW / 2))?;
        }
        for (r, label) in grid.rows.iter().enumerate() {
            let y = top + r as i32 * CELL_HEIGHT;
            root.draw_text(
                label,
                &anchored(text(14), HPos::Right),
                (x0 - 10, y + CELL_HEIGHT / 2),
            )?;
            for (c, cell) in grid.cells[r].iter().enumerate() {
                let x = x0 + c as i32 * CELL_WIDTH;
                let corners = [(x, y), (x + CELL_WIDTH, y + CELL_HEIGHT)];
                let centre = x + CELL_WIDTH / 2;
                match cell {
                    Some(rate) => {
                        root.draw(&Rectangle::new(
                            corners,
                            success_colour(rate.value).filled(),
                        ))?;
                        root.draw_text(
                            &format!("{:.1}%", 100.0 * rate.value),
                            &anchored(text(16), HPos::Center),
                            (centre, y + 16),
                        )?;
                        root.draw_text(
                            &format!(
                                "[{:.1}, {:.1}]",
                                100.0 * rate.interval.0,
                                100.0 * rate.interval.1
                            ),
                            &anchored(text(11), HPos::Center),
                            (centre, y + 34),
                        )?;
                    }
                    None => {
                        root.draw(&Rectangle::new(corners, RGBColor(235, 235, 235).filled()))?;
                        root.draw_text(
                            "not run",
                            &anchored(text(12), HPos::Center),
                            (centre, y + CELL_HEIGHT / 2),
                        )?;
                    }
                }
                root.draw(&Rectangle::new(corners, WHITE.stroke_width(2)))?;
            }
        }
        // The colour bar: 0 to 100% left to right, under the grid.
        let bar_top = top + grid.rows.len() as i32 * CELL_HEIGHT + 20;
        let bar_width = 3 * CELL_WIDTH;
        for i in 0..bar_width {
            let rate = f64::from(i) / f64::from(bar_width - 1);
            root.draw(&Rectangle::new(
                [(x0 + i, bar_top), (x0 + i + 1, bar_top + 12)],
                success_colour(rate).filled(),
            ))?;
        }
        for (share, tick) in [(0.0, "0%"), (0.5, "50%"), (1.0, "100%")] {
            let x = x0 + (share * f64::from(bar_width - 1)).round() as i32;
            root.draw_text(tick, &anchored(text(12), HPos::Center), (x, bar_top + 24))?;
        }
        root.draw_text(
            "success rate, [95% interval]",
            &anchored(text(12), HPos::Right),
            (x0 - 10, bar_top + 6),
        )?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Width and height of a PNG from its IHDR chunk (big-endian at bytes 16..24).
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
        (word(16), word(20))
    }

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("mv-plot-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_bar_chart_is_a_png_whose_height_follows_its_rows() {
        let dir = temp_dir("bars");
        let path = dir.join("bars.png");
        let bar = |label: &str, value| Bar {
            label: label.into(),
            value,
            text: format!("{value} B"),
        };
        let panels = vec![Panel {
            title: "flash".into(),
            bars: vec![bar("reach wvf f32", 1000.0), bar("reach wvf w8", 300.0)],
        }];
        bar_chart(&path, "costs", &panels).unwrap();
        assert_eq!(png_size(&path).1 as i32, MARGIN * 2 + 2 * ROW + 4 * ROW);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_heat_map_has_a_cell_per_controller_and_task_coloured_by_success() {
        let dir = temp_dir("heat");
        let path = dir.join("heat.png");
        let rate = |value| {
            Some(Rate {
                value,
                interval: (value - 0.05, value + 0.05),
            })
        };
        let grid = Grid {
            rows: vec!["oracle".into(), "random".into()],
            columns: vec![
                ("reach".into(), "goal".into()),
                ("regions4".into(), "A".into()),
            ],
            cells: vec![vec![rate(1.0), rate(0.9)], vec![rate(0.1), None]],
        };
        heat_map(&path, "success", &grid).unwrap();
        let (_, height) = png_size(&path);
        assert_eq!(
            height as i32,
            MARGIN + 40 + 2 * ROW + 2 * CELL_HEIGHT + 70 + MARGIN
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_colour_scale_runs_from_red_through_yellow_to_green() {
        assert_eq!(success_colour(0.0), RGBColor(215, 48, 39));
        assert_eq!(success_colour(0.5), RGBColor(254, 224, 139));
        assert_eq!(success_colour(1.0), RGBColor(26, 152, 80));
        assert_eq!(success_colour(7.0), success_colour(1.0));
    }

    #[test]
    fn the_shipped_font_sets_text() {
        register_font().unwrap();
        let mut rgb = vec![255u8; 200 * 40 * 3];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (200, 40)).into_drawing_area();
            root.draw_text("microvalue", &text(20), (4, 4)).unwrap();
            root.present().unwrap();
        }
        let inked = rgb.chunks(3).filter(|p| p[0] < 128).count();
        assert!(inked > 100, "{inked} dark pixels");
    }
}

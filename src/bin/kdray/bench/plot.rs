//! `kdray bench --plot FILE.svg`: two panels, drawn with plotters' SVG
//! backend (text is left to the SVG viewer, so no font files are needed):
//! build ms against SAH ratio over the sweep, Pareto-optimal points filled
//! and joined, time to image against thread count for each mesh, and the
//! build's speedup against threads, measured and predicted to 64 workers.

use std::ops::Range;
use std::path::Path;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use kdray::Error;

use super::figures::Row;
use super::scaling::Scaling;
use super::sweep::SweepPoint;
use super::OutFile;

/// Size of the whole picture in pixels.
const SIZE: (u32, u32) = (1400, 1000);

/// Create the plot file; only `.svg` names are accepted.
pub fn create(path: &Path) -> Result<OutFile, Error> {
    let svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if !svg {
        return Err(Error::Config {
            field: "--plot",
            message: format!(
                "{}: plots are drawn as SVG (a PNG would need system fonts); \
                 give a file name ending in .svg",
                path.display()
            ),
        });
    }
    OutFile::create(path)
}

/// The meshes in first-seen order.
fn mesh_names<'a>(names: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for n in names {
        if !out.contains(&n) {
            out.push(n);
        }
    }
    out
}

/// The range of `log10` of the positive values, widened by `pad` decades
/// on both sides, never empty: log axes are drawn as linear axes over
/// `log10` with [`decimal`] labels, whose ticks fall where they are needed.
fn log10_range(values: impl Iterator<Item = f64>, pad: f64) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v.log10()), hi.max(v.log10()))
        });
    if lo > hi {
        return 0.0..1.0;
    }
    let pad = pad.max((0.3 - (hi - lo)) / 2.0);
    lo - pad..hi + pad
}

/// The label of a `log10` axis position: `10^v` to two significant digits.
fn decimal(v: &f64) -> String {
    let x = 10f64.powf(*v);
    let digits = (1 - x.log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// `lo..hi` of the values with a margin of 8%, never empty.
fn linear_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return 0.0..1.0;
    }
    let margin = ((hi - lo) * 0.08).max(1e-3 * hi.abs().max(1.0));
    lo - margin..hi + margin
}

/// Every panel as SVG text.
pub fn svg(rows: &[Row], points: &[SweepPoint], scalings: &[Scaling]) -> Result<String, String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (left, right) = root.split_horizontally(SIZE.0 * 11 / 20);
        draw_sweeps(&left, points).map_err(|e| err(&e))?;
        let (top, bottom) = right.split_vertically(SIZE.1 / 2);
        draw_threads(&top, rows).map_err(|e| err(&e))?;
        draw_scaling(&bottom, scalings).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// Build speedup against threads (both log 2): measured (filled dots),
/// predicted by the simulated schedule (lines), and the ideal line.
fn draw_scaling(area: &Area<'_>, scalings: &[Scaling]) -> Result<(), DrawError> {
    let max_threads = scalings
        .iter()
        .flat_map(|s| s.predicted.iter().map(|(_, p)| p.threads))
        .max()
        .unwrap_or(1)
        .max(2);
    let top = (max_threads as f64).log2();
    let x = Axis {
        range: -0.2..top + 0.2,
        desc: "threads (log scale)",
        labels: top as usize + 1,
        format: &|v| format!("{:.0}", 2f64.powf(*v)),
    };
    let y = Axis {
        range: -0.5..top + 0.3,
        desc: "build speedup over 1 thread (log scale)",
        labels: top as usize + 2,
        format: &|v| format!("{:.1}", 2f64.powf(*v)),
    };
    let mut chart = chart(
        area,
        "Build scaling: measured (dots), predicted (lines)",
        x,
        y,
    )?;
    chart
        .draw_series(LineSeries::new(
            [(0.0, 0.0), (top, top)],
            BLACK.mix(0.5).stroke_width(1),
        ))?
        .label("ideal")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
    for (i, s) in scalings.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let base = s.baseline().as_secs_f64();
        let speedup = |d: std::time::Duration| (base / d.as_secs_f64().max(1e-12)).log2();
        let line: Vec<(f64, f64)> = s
            .predicted
            .iter()
            .map(|(_, p)| ((p.threads as f64).log2(), speedup(p.total)))
            .collect();
        chart
            .draw_series(LineSeries::new(line, color.stroke_width(2)))?
            .label(s.mesh.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(s.measured.iter().map(|(t, r)| {
            Circle::new(((*t as f64).log2(), speedup(r.total)), 5, color.filled())
        }))?;
    }
    legend(&mut chart)
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawError = DrawingAreaErrorKind<std::io::Error>;

/// One axis of a chart: its range, description, about how many labels, and
/// how a label is written.
struct Axis<'f> {
    range: Range<f64>,
    desc: &'static str,
    labels: usize,
    format: &'f dyn Fn(&f64) -> String,
}

/// A chart on `area` with its caption and axes drawn.
fn chart<'a, 'b>(
    area: &'a Area<'b>,
    caption: &str,
    x: Axis<'_>,
    y: Axis<'_>,
) -> Result<Chart<'a, 'b>, DrawError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x.range, y.range)?;
    chart
        .configure_mesh()
        .x_desc(x.desc)
        .y_desc(y.desc)
        .x_labels(x.labels)
        .y_labels(y.labels)
        .x_label_formatter(x.format)
        .y_label_formatter(y.format)
        .draw()?;
    Ok(chart)
}

/// The legend box of a chart whose series have labels.
fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> Result<(), DrawError> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

/// One panel per swept mesh, stacked: build ms (log) against SAH ratio, the
/// Pareto front filled, joined and labelled.
fn draw_sweeps(area: &Area<'_>, points: &[SweepPoint]) -> Result<(), DrawError> {
    let meshes = mesh_names(points.iter().map(|p| p.mesh.as_str()));
    if meshes.is_empty() {
        let mut chart = chart(area, "No sweep", blank_axis(), blank_axis())?;
        chart.draw_series(std::iter::once(Text::new(
            "--no-sweep, or every mesh over 200,000 triangles (see --sweep-all)",
            (0.05, 0.5),
            ("sans-serif", 16),
        )))?;
        return Ok(());
    }
    let panels = area.split_evenly((meshes.len(), 1));
    for (i, (mesh, panel)) in meshes.iter().zip(&panels).enumerate() {
        let mine: Vec<&SweepPoint> = points.iter().filter(|p| p.mesh == *mesh).collect();
        draw_sweep(panel, &mine, Palette99::pick(i).to_rgba())?;
    }
    Ok(())
}

/// An axis without labels, over `0..1`.
fn blank_axis() -> Axis<'static> {
    Axis {
        range: 0.0..1.0,
        desc: "",
        labels: 0,
        format: &|_| String::new(),
    }
}

/// The sweep of one mesh.
fn draw_sweep(area: &Area<'_>, points: &[&SweepPoint], color: RGBAColor) -> Result<(), DrawError> {
    let x = Axis {
        range: log10_range(points.iter().map(|p| p.build_ms), 0.08),
        desc: "build ms (log scale)",
        labels: 10,
        format: &decimal,
    };
    let y = Axis {
        range: linear_range(points.iter().map(|p| p.sah_ratio)),
        desc: "SAH cost / exact builder's",
        labels: 8,
        format: &|v| format!("{v:.2}"),
    };
    let caption = format!(
        "{}: sweep at {} threads (filled: Pareto front)",
        points[0].mesh, points[0].threads
    );
    let mut chart = chart(area, &caption, x, y)?;
    let at = |p: &SweepPoint| (p.build_ms.log10(), p.sah_ratio);
    let mut front: Vec<(f64, f64)> = points.iter().filter(|p| p.pareto).map(|p| at(p)).collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    chart.draw_series(LineSeries::new(front, color.stroke_width(2)))?;
    chart.draw_series(points.iter().map(|p| {
        let style = if p.pareto {
            color.filled()
        } else {
            color.stroke_width(1)
        };
        Circle::new(at(p), 5, style)
    }))?;
    chart.draw_series(points.iter().filter(|p| p.pareto).map(|p| {
        EmptyElement::at(at(p))
            + Text::new(
                format!("{} {}", p.knob, p.value),
                (7, -14),
                ("sans-serif", 12).into_font().color(&BLACK),
            )
    }))?;
    Ok(())
}

/// Time to image (log) against threads for the fast builder, one line per
/// mesh.
fn draw_threads(area: &Area<'_>, rows: &[Row]) -> Result<(), DrawError> {
    let fast: Vec<&Row> = rows.iter().filter(|r| r.builder == "fast").collect();
    let max_threads = fast.iter().map(|r| r.threads).max().unwrap_or(1);
    let x = Axis {
        range: 0.5..max_threads as f64 + 0.5,
        desc: "threads",
        labels: max_threads.min(16) + 1,
        format: &|v| {
            if (v - v.round()).abs() < 1e-9 && *v >= 1.0 {
                format!("{v:.0}")
            } else {
                String::new()
            }
        },
    };
    let y = Axis {
        range: log10_range(fast.iter().map(|r| r.image_ms), 0.1),
        desc: "ms (log scale)",
        labels: 10,
        format: &decimal,
    };
    let caption = "Time to image (fast build + frame with shadows)";
    let mut chart = chart(area, caption, x, y)?;
    for (i, mesh) in mesh_names(fast.iter().map(|r| r.mesh.as_str()))
        .into_iter()
        .enumerate()
    {
        let color = Palette99::pick(i).to_rgba();
        let line: Vec<(f64, f64)> = fast
            .iter()
            .filter(|r| r.mesh == mesh)
            .map(|r| (r.threads as f64, r.image_ms.log10()))
            .collect();
        chart
            .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?
            .label(mesh.to_owned())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        chart.draw_series(line.into_iter().map(|p| Circle::new(p, 4, color.filled())))?;
    }
    legend(&mut chart)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axes_label_and_pad() {
        assert_eq!(decimal(&1.0), "10");
        assert_eq!(decimal(&0.0), "1.0");
        assert_eq!(decimal(&3.0), "1000");
        assert_eq!(decimal(&-1.0), "0.10");
        let r = log10_range([10.0, 100.0, f64::NAN, -1.0].into_iter(), 0.1);
        assert!((r.start - 0.9).abs() < 1e-12 && (r.end - 2.1).abs() < 1e-12);
        // One value still gives a range.
        let r = log10_range(std::iter::once(5.0), 0.0);
        assert!(r.end - r.start >= 0.3 - 1e-12);
        assert_eq!(log10_range(std::iter::empty(), 0.1), 0.0..1.0);
        let r = linear_range([1.0, 1.0].into_iter());
        assert!(r.start < 1.0 && r.end > 1.0);
    }

    #[test]
    fn only_svg_names_are_plots() {
        let dir = std::env::temp_dir();
        let e = create(&dir.join("plot.png")).err().unwrap();
        assert!(e.to_string().contains(".svg"), "{e}");
        let path = dir.join(format!("kdray-plot-{}.SVG", std::process::id()));
        assert!(create(&path).is_ok());
        std::fs::remove_file(path).unwrap();
    }
}

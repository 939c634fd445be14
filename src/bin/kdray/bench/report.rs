//! What `kdray bench` prints (Markdown tables on stdout) and writes (one
//! CSV file with a row per table row).

use std::fmt::Write as _;

use kdray::kdtree::packet::packet_kernel;
use kdray::metrics::HitMismatch;

use super::figures::{Case, Row};
use super::sweep::SweepPoint;
use super::Effort;

/// The run's settings, before any table.
pub fn print_header(effort: &Effort, threads: &[usize]) {
    let cores = kdray::runtime::hardware_threads();
    println!(
        "# kdray bench{}\n",
        if effort.quick { " --quick" } else { "" }
    );
    println!(
        "{cores} hardware threads; threads {}; packet kernel {:?}; standard view {s} x {s}.",
        join(threads),
        packet_kernel(),
        s = effort.size
    );
    println!(
        "Medians of {} builds ({} for the exact builder) and {} frames, each after one warm-up{}.",
        effort.builds,
        effort.exact_builds,
        effort.frames,
        if effort.quick {
            "; quick mode: not the protocol's figures"
        } else {
            ""
        }
    );
}

fn join(v: &[usize]) -> String {
    v.iter().map(usize::to_string).collect::<Vec<_>>().join(",")
}

/// `1234567` as `1,234,567`.
pub fn thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

fn mismatch_cell(m: &HitMismatch) -> String {
    format!("{} / {}", m.count(), thousands(m.rays))
}

/// The numbers of a figures row, from build ms to peak bytes per triangle,
/// as the tables print them: each with `digits` decimals, blank when absent.
fn figures_cells(r: &Row, digits: [usize; 8]) -> Vec<String> {
    let values = [
        Some(r.build_ms),
        r.speedup,
        Some(r.sah_cost),
        Some(r.sah_ratio),
        Some(r.primary_mrays),
        Some(r.shadow_mrays),
        Some(r.image_ms),
        Some(r.peak_bytes_per_triangle),
    ];
    values
        .iter()
        .zip(digits)
        .map(|(v, d)| v.map_or(String::new(), |v| format!("{v:.d$}")))
        .collect()
}

/// The figures table of one mesh.
pub fn print_figures(case: &Case, rows: &[Row]) {
    println!(
        "\n## {}: {} triangles\n",
        case.name,
        thousands(case.mesh().len())
    );
    println!(
        "| builder | threads | build ms | speedup | SAH cost | SAH / exact | primary Mrays/s \
         | primary + shadow Mrays/s | time to image ms | peak build B/tri | hit mismatch |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let cells = figures_cells(r, [1, 2, 2, 3, 2, 2, 1, 0]).join(" | ");
        println!(
            "| {} | {} | {cells} | {} |",
            r.builder,
            r.threads,
            mismatch_cell(&r.mismatch)
        );
    }
    println!(
        "\nHit mismatch: rays whose closest hit differs from brute force, of {} checked \
         ({}; brute force took {:.1} s).",
        thousands(case.checked_rays()),
        if case.stride == 1 {
            "every primary ray".to_owned()
        } else {
            format!("one primary ray in {}", case.stride)
        },
        case.reference_seconds
    );
}

/// The sweep table of one mesh.
pub fn print_sweep(case: &Case, points: &[SweepPoint]) {
    let threads = points.first().map_or(0, |p| p.threads);
    println!(
        "\n### {}: sweep at {threads} thread{}\n",
        case.name,
        if threads == 1 { "" } else { "s" }
    );
    println!(
        "One knob changed at a time from the fast preset (32 bins, skipping on, exact SAH sweep \
         at 32 primitives and below, cluster k 1, task pool 256). * marks the Pareto front \
         of build ms against SAH ratio.\n"
    );
    println!("| knob | value | build ms | SAH / exact | Mrays/s (primary + shadow) | hit mismatch | Pareto |");
    println!("|---|---|---:|---:|---:|---:|:---:|");
    for p in points {
        println!(
            "| {} | {} | {:.1} | {:.3} | {:.2} | {} | {} |",
            p.knob,
            p.value,
            p.build_ms,
            p.sah_ratio,
            p.mrays,
            mismatch_cell(&p.mismatch),
            if p.pareto { "*" } else { "" }
        );
    }
    let front: Vec<String> = points
        .iter()
        .filter(|p| p.pareto)
        .map(|p| {
            format!(
                "{} {} ({:.1} ms, {:.3})",
                p.knob, p.value, p.build_ms, p.sah_ratio
            )
        })
        .collect();
    println!("\nPareto front: {}", front.join("; "));
}

/// The CSV columns: both tables in one, `table` says which.
const CSV_HEADER: &str = "table,mesh,triangles,builder,knob,value,threads,build_ms,speedup,\
sah_cost,sah_ratio,primary_mrays,shadow_mrays,image_ms,peak_bytes_per_triangle,\
mismatch,mismatch_rays,mismatch_fraction,pareto";

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// The CSV text of both tables.
pub fn csv_text(rows: &[Row], points: &[SweepPoint]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in rows {
        let _ = writeln!(
            out,
            "figures,{},{},{},,,{},{},{},{},{:.6},",
            field(&r.mesh),
            r.triangles,
            r.builder,
            r.threads,
            figures_cells(r, [4, 4, 6, 6, 4, 4, 4, 2]).join(","),
            r.mismatch.count(),
            r.mismatch.rays,
            r.mismatch.fraction()
        );
    }
    for p in points {
        let builder = if p.knob == "builder" {
            "exact"
        } else {
            "binned"
        };
        let _ = writeln!(
            out,
            "sweep,{},{},{builder},{},{},{},{:.4},,,{:.6},,{:.4},,,{},{},{:.6},{}",
            field(&p.mesh),
            p.triangles,
            field(p.knob),
            field(&p.value),
            p.threads,
            p.build_ms,
            p.sah_ratio,
            p.mrays,
            p.mismatch.count(),
            p.mismatch.rays,
            p.mismatch.fraction(),
            p.pareto
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(builder: &'static str, speedup: Option<f64>) -> Row {
        Row {
            mesh: "a, \"b\"".to_owned(),
            triangles: 12,
            builder,
            threads: 2,
            build_ms: 1.5,
            speedup,
            sah_cost: 10.0,
            sah_ratio: 1.25,
            primary_mrays: 3.0,
            shadow_mrays: 2.0,
            image_ms: 4.0,
            peak_bytes_per_triangle: 100.0,
            mismatch: HitMismatch::default(),
        }
    }

    #[test]
    fn numbers_read_well() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(1_111_216), "1,111,216");
        assert_eq!(field("plain"), "plain");
        assert_eq!(field("a, \"b\""), "\"a, \"\"b\"\"\"");
    }

    #[test]
    fn csv_rows_have_every_column() {
        let columns = CSV_HEADER.split(',').count();
        let text = csv_text(&[row("fast", Some(1.0)), row("exact", None)], &[]);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        for line in &lines[1..] {
            // The mesh name is quoted: drop it before counting.
            let unquoted = line.replace("\"a, \"\"b\"\"\"", "m");
            assert_eq!(unquoted.split(',').count(), columns, "{line}");
        }
        assert!(lines[2].contains(",exact,,,2,1.5000,,10.000000,1.250000,"));
    }
}

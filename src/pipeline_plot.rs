//! `report.png` of `nervi pipeline align` and `nervi gridshell`: three meshes in plan and the
//! convergence of the solves (plotters, bitmap backend).

use nervi_core::mesh::MeshData;
use nervi_core::schema::Metrics;
use plotters::prelude::*;
use std::path::Path;

/// The font plotters draws with: egui's bundled Ubuntu Light (no system fonts needed).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

fn plan_view<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    data: &MeshData,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let p = &data.positions;
    let (lo, hi) = nervi_core::mesh::bounding_box(p);
    let pad = 0.05 * (hi.x - lo.x).max(hi.y - lo.y).max(1e-9);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .build_cartesian_2d(lo.x - pad..hi.x + pad, lo.y - pad..hi.y + pad)
        .map_err(|e| e.to_string())?;
    let edges = data
        .mesh
        .edges()
        .map(|[a, b]| PathElement::new(vec![(p[a].x, p[a].y), (p[b].x, p[b].y)], BLACK.mix(0.6)));
    chart.draw_series(edges).map_err(|e| e.to_string())?;
    Ok(())
}

/// A log-scale plot of `keys` over the steps, with the criteria as dashed lines.
fn convergence<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    steps: &[Metrics],
    keys: &[Curve],
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let series: Vec<Vec<(f64, f64)>> = keys
        .iter()
        .map(|(k, ..)| {
            steps
                .iter()
                .enumerate()
                .filter_map(|(i, m)| m.get(k).map(|v| ((i + 1) as f64, v.max(1e-6))))
                .collect()
        })
        .collect();
    let values = series.iter().flatten().map(|&(_, v)| v);
    let (lo, hi) = values.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let (lo, hi) = if lo.is_finite() {
        (lo.min(0.5) * 0.5, hi.max(2.0) * 2.0)
    } else {
        (1e-3, 10.0)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5..(steps.len().max(1) as f64 + 0.5), (lo..hi).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| e.to_string())?;
    for ((_, label, color, target), points) in keys.iter().zip(series) {
        let color = *color;
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        if !target.is_finite() {
            continue;
        }
        let n = steps.len().max(1) as f64;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.5, *target), (n + 0.5, *target)],
                6,
                4,
                color.mix(0.6).into(),
            ))
            .map_err(|e| e.to_string())?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// One curve of a convergence plot: metric key, legend, colour, criterion (NaN: none).
type Curve = (&'static str, &'static str, RGBColor, f64);

/// The post-optimization criteria of thesis §4.5.
const POST_CRITERIA: [Curve; 2] = [
    (
        "planarity_max_pct",
        "max planarity error (%), target 2",
        BLUE,
        2.0,
    ),
    (
        "equilibrium_mean_pct",
        "mean equilibrium error (%), target 1",
        RED,
        1.0,
    ),
];

/// Three meshes in plan (top) and one convergence plot per `(title, steps, curves)` (bottom).
fn report_png(
    path: &Path,
    stages: [(&str, &MeshData); 3],
    plots: &[(&str, &[Metrics], &[Curve])],
) -> Result<(), String> {
    register_font();
    let root = BitMapBackend::new(path, (1800, 1150)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, bottom) = root.split_vertically(600);
    for (area, (title, data)) in top.split_evenly((1, 3)).iter().zip(stages) {
        plan_view(area, title, data)?;
    }
    for (area, (title, steps, curves)) in bottom.split_evenly((1, plots.len())).iter().zip(plots) {
        convergence(area, title, steps, curves)?;
    }
    root.present()
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// `nervi pipeline align`'s report: the stage meshes in plan (top), the alignment's and the
/// post-optimization's convergence (bottom).
pub fn write_report_png(
    path: &Path,
    stages: [(&str, &MeshData); 3],
    align: &[Metrics],
    post: &[Metrics],
) -> Result<(), String> {
    let alignment = [
        (
            "alignment_mean_deg",
            "mean misalignment (°), target 2",
            BLUE,
            2.0,
        ),
        POST_CRITERIA[1],
    ];
    report_png(
        path,
        stages,
        &[
            ("1. alignment", align, &alignment),
            ("3. post-optimization", post, &POST_CRITERIA),
        ],
    )
}

/// `nervi gridshell`'s report: the optimized surface and both post-optimized gridshells in
/// plan (top); the optimization's target and two constraint sets, and each gridshell's
/// post-optimization (bottom).
pub fn write_gridshell_png(
    path: &Path,
    stages: [(&str, &MeshData); 3],
    optimization: &[Metrics],
    post: [&[Metrics]; 2],
) -> Result<(), String> {
    let optimization_curves = [
        (
            "hf_stress_integral_knm",
            "∫|σ₁| + |σ₂| dA (kN·m)",
            BLUE,
            f64::NAN,
        ),
        ("hf_equilibrium_rms", "C8 RMS", RED, f64::NAN),
        ("hf_eigenvectors_rms", "C6 RMS", GREEN, f64::NAN),
    ];
    report_png(
        path,
        stages,
        &[
            ("1. optimization", optimization, &optimization_curves),
            ("3. optimized, post-optimization", post[0], &POST_CRITERIA),
            ("3. fair, post-optimization", post[1], &POST_CRITERIA),
        ],
    )
}

//! Panel sections that report: display switches with the colour legends, the metrics table
//! and the convergence plot (log₁₀ of each term's RMS residual per iteration).

use crate::colormap::{self, Rgb};
use crate::overlays::{EdgeScalar, FaceScalar};
use crate::solver_host::Snapshot;
use crate::viewport::{LegendInfo, MemberLegend, ViewSettings};
use bevy_egui::egui;
use egui_plot::{Legend, Line, Plot, PlotPoints};

fn color32(c: Rgb) -> egui::Color32 {
    let b = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    egui::Color32::from_rgb(b(c[0]), b(c[1]), b(c[2]))
}

/// A horizontal colour bar with labels at its ends and middle.
fn legend_bar(ui: &mut egui::Ui, stops: &[(f64, Rgb)], label: impl Fn(f64) -> String) {
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(ui.available_width().min(260.0), 14.0),
        egui::Sense::hover(),
    );
    let n = stops.len().max(2) - 1;
    let w = rect.width() / n as f32;
    for (i, (_, c)) in stops.iter().take(n).enumerate() {
        let r = egui::Rect::from_min_size(
            rect.min + egui::vec2(i as f32 * w, 0.0),
            egui::vec2(w + 0.5, rect.height()),
        );
        ui.painter().rect_filled(r, 0.0, color32(*c));
    }
    ui.horizontal(|ui| {
        if let (Some(first), Some(last)) = (stops.first(), stops.last()) {
            ui.small(label(first.0));
            ui.add_space((rect.width() - 90.0).max(0.0) * 0.5);
            ui.small(label(stops[stops.len() / 2].0));
            ui.add_space((rect.width() - 90.0).max(0.0) * 0.5);
            ui.small(label(last.0));
        }
    });
}

/// A small filled square in `c`, as a legend key.
fn swatch(ui: &mut egui::Ui, c: Rgb) {
    let (rect, _) = ui.allocate_exact_size(egui::vec2(14.0, 14.0), egui::Sense::hover());
    ui.painter().rect_filled(rect, 2.0, color32(c));
}

/// `value unit`, without a trailing space for a unit-less scalar.
fn with_unit(v: f64, unit: &str) -> String {
    if unit.is_empty() {
        format!("{v:.2}")
    } else {
        format!("{v:.2} {unit}")
    }
}

/// The legend of beams coloured by an edge scalar: its ramp from 0 to full scale, the
/// overload and no-value keys with their member counts, and the largest value.
fn member_legend(ui: &mut egui::Ui, m: &MemberLegend) {
    let unit = if m.unit.is_empty() {
        String::new()
    } else {
        format!(" ({})", m.unit)
    };
    let max = m.max.map_or("no values".to_string(), |v| {
        format!("max now {}", with_unit(v, &m.unit))
    });
    ui.label(format!("Beams: {}{unit}, {max}", m.name));
    let full = m.full_scale;
    legend_bar(
        ui,
        &colormap::legend_stops(0.0, full, 16, |v| colormap::member_scalar_color(v, full)),
        |v| with_unit(v, &m.unit),
    );
    ui.horizontal_wrapped(|ui| {
        swatch(ui, colormap::OVERLOAD);
        ui.label(format!(
            "> {}: {} member(s)",
            with_unit(full, &m.unit),
            m.over
        ));
        ui.add_space(8.0);
        swatch(ui, colormap::MISSING);
        ui.label(format!("no value: {}", m.missing));
    });
}

/// The legend of the face colouring (the planarity with its scale slider, or a face scalar).
fn face_legend(
    ui: &mut egui::Ui,
    view: &mut ViewSettings,
    legend: &LegendInfo,
    face_scalars: &[Option<FaceScalar>],
) {
    if let Some(s) = view
        .face_scalar
        .and_then(|k| face_scalars.get(k))
        .and_then(Option::as_ref)
    {
        let max = s.values.iter().copied().fold(0.0, f64::max);
        ui.label(format!("Faces: {} (max now {max:.2} {})", s.name, s.unit));
        let full = s.full_scale;
        legend_bar(
            ui,
            &colormap::legend_stops(0.0, full, 16, |v| colormap::planarity_color(v, full)),
            |v| format!("{v:.2} {}", s.unit),
        );
    } else {
        ui.label(format!(
            "Faces: planarity error (max now {:.2} %)",
            legend.planarity_max_pct
        ));
        let scale = view.planarity_scale_pct;
        legend_bar(
            ui,
            &colormap::legend_stops(0.0, scale, 16, |v| colormap::planarity_color(v, scale)),
            |v| format!("{v:.2} %"),
        );
        ui.add(
            egui::Slider::new(&mut view.planarity_scale_pct, 0.05..=20.0)
                .logarithmic(true)
                .text("% = red"),
        );
    }
}

pub(super) fn display(
    ui: &mut egui::Ui,
    view: &mut ViewSettings,
    legend: &LegendInfo,
    face_scalars: &[Option<FaceScalar>],
    edge_scalars: &[Option<EdgeScalar>],
) {
    egui::CollapsingHeader::new("Display")
        .default_open(true)
        .show(ui, |ui| {
            ui.horizontal_wrapped(|ui| {
                ui.checkbox(&mut view.show_faces, "faces");
                ui.checkbox(&mut view.show_beams, "beams");
                ui.checkbox(&mut view.show_glyphs, "supports/handles");
                ui.checkbox(&mut view.show_loads, "loads");
                ui.checkbox(&mut view.show_grid, "grid");
                ui.checkbox(&mut view.show_crosses, "directions");
                ui.checkbox(&mut view.zebra, "zebra")
                    .on_hover_text("reflection lines: stripes break at kinks between faces");
            });
            ui.horizontal_wrapped(|ui| {
                ui.label("Faces:");
                if ui.radio(view.plain_faces, "plain").clicked() {
                    view.plain_faces = true;
                }
                let planarity = !view.plain_faces && view.face_scalar.is_none();
                if ui.radio(planarity, "planarity").clicked() {
                    (view.plain_faces, view.face_scalar) = (false, None);
                }
                for (k, s) in face_scalars.iter().enumerate() {
                    if let Some(s) = s {
                        let on = !view.plain_faces && view.face_scalar == Some(k);
                        if ui.radio(on, s.name.as_str()).clicked() {
                            (view.plain_faces, view.face_scalar) = (false, Some(k));
                        }
                    }
                }
            });
            if edge_scalars.iter().any(Option::is_some) {
                ui.horizontal_wrapped(|ui| {
                    ui.label("Beams:");
                    let before = view.edge_scalar;
                    ui.radio_value(&mut view.edge_scalar, None, "axial force");
                    for (k, s) in edge_scalars.iter().enumerate() {
                        if let Some(s) = s {
                            ui.radio_value(&mut view.edge_scalar, Some(k), s.name.as_str());
                        }
                    }
                    // A member colouring is only seen on the beams, and best on plain faces
                    // (the planarity's reds would compete with it).
                    if view.edge_scalar != before && view.edge_scalar.is_some() {
                        view.show_beams = true;
                        view.plain_faces |= view.face_scalar.is_none();
                    }
                });
            }
            if !view.plain_faces {
                face_legend(ui, view, legend, face_scalars);
            }
            if let Some(m) = &legend.member_scalar {
                member_legend(ui, m);
                return;
            }
            match legend.force_max_kn {
                Some(m) => {
                    ui.label("Beams: axial force (blue tension, red compression)");
                    legend_bar(
                        ui,
                        &colormap::legend_stops(-m, m, 16, |v| colormap::force_color(v, m)),
                        |v| format!("{v:.1} kN"),
                    );
                }
                None => {
                    ui.small("Beams: no equilibrium on this design (steel grey)");
                }
            }
        });
}

pub(super) fn metrics(ui: &mut egui::Ui, s: &Snapshot) {
    egui::CollapsingHeader::new("Metrics")
        .default_open(true)
        .show(ui, |ui| {
            if s.metrics.0.is_empty() {
                ui.label("(after the first step)");
            }
            egui::Grid::new("metrics")
                .striped(true)
                .num_columns(3)
                .show(ui, |ui| {
                    for m in &s.metrics.0 {
                        ui.label(&m.label);
                        ui.monospace(format!("{:.4}", m.value));
                        ui.label(&m.unit);
                        ui.end_row();
                    }
                });
            let st = &s.stats;
            if st.iterations > 0 {
                ui.small(format!(
                    "{} unknowns, {} rows · step {:.1} ms (factor {:.1}) · ε {:.1e}",
                    st.variables, st.rows, st.last.step_ms, st.last.factor_ms, st.epsilon
                ));
            }
        });
}

pub(super) fn convergence(ui: &mut egui::Ui, s: &Snapshot) {
    egui::CollapsingHeader::new("Convergence")
        .default_open(true)
        .show(ui, |ui| {
            let st = &s.stats;
            if st.history.is_empty() {
                ui.label("(no iterations yet)");
                return;
            }
            let log_points = |value: &dyn Fn(&nervi_core::solver::StepRecord) -> f64| {
                st.history
                    .iter()
                    .map(|h| (h.iteration as f64, value(h)))
                    .filter(|(_, v)| v.is_finite() && *v > 0.0)
                    .map(|(i, v)| [i, v.log10()])
                    .collect::<Vec<[f64; 2]>>()
            };
            // Rejected trials: their merit, at the step that tried them.
            let rejected: Vec<[f64; 2]> = st
                .history
                .iter()
                .flat_map(|h| {
                    h.trials
                        .iter()
                        .filter(|t| !t.accepted && t.merit.is_finite() && t.merit > 0.0)
                        .map(move |t| [h.iteration as f64, t.merit.log10()])
                })
                .collect();
            Plot::new("convergence")
                .height(180.0)
                .legend(Legend::default())
                .y_axis_label("log₁₀ RMS residual / merit")
                .x_axis_label("iteration")
                .allow_scroll(false)
                .show(ui, |plot| {
                    for (k, term) in st.terms.iter().enumerate() {
                        let points =
                            log_points(&|h| h.term_rms.get(k).copied().unwrap_or(f64::NAN));
                        plot.line(Line::new(term.name, PlotPoints::from(points)));
                    }
                    plot.line(
                        Line::new("merit", PlotPoints::from(log_points(&|h| h.merit)))
                            .style(egui_plot::LineStyle::dashed_loose()),
                    );
                    if !rejected.is_empty() {
                        plot.points(
                            egui_plot::Points::new("rejected trials", PlotPoints::from(rejected))
                                .radius(3.0)
                                .shape(egui_plot::MarkerShape::Cross),
                        );
                    }
                });
            if let Some(h) = st.history.back() {
                ui.small(format!(
                    "merit {:.3e} · ε {:.1e} · {} trial(s), {} rejected in all",
                    h.merit,
                    h.epsilon,
                    h.trials.len(),
                    st.rejected_trials
                ));
            }
        });
}

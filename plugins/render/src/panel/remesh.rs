//! The Remesh section: guide, edge length, band and pure-quad switch; Preview field and
//! Remesh; the running remesh's stage; on a remeshed design its metrics, Post-optimize and the
//! way back to the source (the logic is in [`crate::remesh`]).

use crate::remesh::{CONE_COLOR, FIELD_COLOR, RemeshPanel};
use crate::solver_host::SolverHost;
use bevy::color::ColorToPacked;
use bevy::prelude::Color;
use bevy_egui::egui;
use nervi_remesh::RemeshStage;

fn color32(c: Color) -> egui::Color32 {
    let [r, g, b] = c.to_srgba().to_u8_array_no_alpha();
    egui::Color32::from_rgb(r, g, b)
}

pub(super) fn remesh(ui: &mut egui::Ui, r: &mut RemeshPanel, host: &SolverHost) {
    egui::CollapsingHeader::new("Remesh")
        .default_open(r.open)
        .show(ui, |ui| {
            let busy = r.remeshing();
            ui.horizontal_wrapped(|ui| {
                ui.label("Guide");
                for g in &r.guides {
                    let on = r.guide == g.name;
                    let resp =
                        ui.add_enabled(g.available.is_ok(), egui::RadioButton::new(on, &g.name));
                    if resp.clicked() {
                        r.guide = g.name.clone();
                    }
                    if let Err(m) = &g.available {
                        resp.on_disabled_hover_text(m);
                    }
                }
            });
            for g in &r.guides {
                if let Err(m) = &g.available {
                    ui.small(format!("{}: {m}", g.name))
                        .on_hover_text("this guide needs data the design does not have yet");
                }
            }
            egui::Grid::new("remesh_settings")
                .num_columns(2)
                .show(ui, |ui| {
                    ui.label("edge length");
                    ui.add(
                        egui::DragValue::new(&mut r.edge)
                            .speed(0.01)
                            .range(1e-3..=1e4)
                            .suffix(" m"),
                    )
                    .on_hover_text(format!(
                        "target edge length (default {} = 1.5 × the loaded design's mean edge)",
                        r.default_edge
                    ));
                    ui.end_row();
                    ui.label("boundary band");
                    ui.horizontal(|ui| {
                        ui.checkbox(&mut r.auto_band, "auto").on_hover_text(
                            "16 % of the surface's inradius, within 1–2 edge lengths",
                        );
                        ui.add_enabled(
                            !r.auto_band,
                            egui::DragValue::new(&mut r.band)
                                .speed(0.05)
                                .range(0.0..=10.0)
                                .suffix(" edge lengths"),
                        )
                        .on_hover_text(
                            "width of the band where the cross field turns onto the boundary",
                        );
                    });
                    ui.end_row();
                });
            ui.checkbox(&mut r.pure_quad, "pure quad (split every face into quads)");
            ui.horizontal(|ui| {
                if ui
                    .add_enabled(!r.previewing(), egui::Button::new("Preview field"))
                    .on_hover_text("the cross field the remesh would follow, and its cones")
                    .clicked()
                {
                    r.actions.preview = true;
                }
                if ui
                    .add_enabled(
                        r.preview.is_some() || r.previewing(),
                        egui::Button::new("Hide field"),
                    )
                    .clicked()
                {
                    r.actions.hide_preview = true;
                }
                if ui
                    .add_enabled(!busy, egui::Button::new("Remesh"))
                    .on_hover_text("a new design beside this one; Undo returns here")
                    .clicked()
                {
                    r.actions.remesh = true;
                }
            });
            if r.previewing() {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label("computing the cross field…");
                });
            }
            if let Some(p) = &r.preview {
                ui.horizontal_wrapped(|ui| {
                    ui.colored_label(color32(FIELD_COLOR), "✚ cross field");
                    ui.colored_label(color32(CONE_COLOR), format!("○ {} cone(s)", p.cones.len()));
                    ui.weak(format!("guide `{}`", p.guide));
                });
            }
            if busy {
                // The stage and its share of the stages begun (the plugin reports no finer
                // progress), with the time so far.
                let (fraction, text) = match &r.progress {
                    Some(p) => {
                        let n = RemeshStage::ALL.len();
                        let k = (p.fraction * n as f64).round() as usize;
                        (
                            p.fraction as f32,
                            format!("{} ({k}/{n}) · {:.1} s", p.stage, p.seconds),
                        )
                    }
                    None => (0.0, "starting…".to_string()),
                };
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.add(egui::ProgressBar::new(fraction).text(text));
                });
            }
            if let Some(e) = &r.error {
                ui.colored_label(egui::Color32::RED, e);
            }
            if !r.message.is_empty() {
                ui.label(&r.message);
            }
            if let Some(info) = &r.result {
                ui.separator();
                ui.strong(format!("Remeshed from {}", info.source_label));
                if let Some(m) = &info.metrics {
                    ui.label(format!(
                        "{} vertices, {} faces, {:.0} % quads, {} singular vertices, {} cones",
                        m.vertices,
                        m.faces,
                        100.0 * m.quad_fraction,
                        m.singular_vertices,
                        m.field_cones
                    ));
                    ui.label(format!(
                        "alignment to the guide {:.1}° mean, {:.1}° p95 · edge {:.2} m (cv {:.2})",
                        m.alignment_mean_deg,
                        m.alignment_p95_deg,
                        m.edge_length_mean,
                        m.edge_length_cv
                    ));
                }
                ui.horizontal(|ui| {
                    if ui
                        .add_enabled(!host.running, egui::Button::new("▶ Post-optimize"))
                        .on_hover_text(
                            "run the solver on the remeshed design (its carried constraints)",
                        )
                        .clicked()
                    {
                        r.actions.post_optimize = true;
                    }
                    if ui
                        .button("Back to source")
                        .on_hover_text("view the source design (undoable)")
                        .clicked()
                    {
                        r.actions.view = Some(info.source);
                    }
                });
            } else if let Some(result) = r.remeshed
                && ui
                    .button("Show remeshed")
                    .on_hover_text("view the last remesh of this design (undoable)")
                    .clicked()
            {
                r.actions.view = Some(result);
            }
            ui.small(
                "The result opens beside the source, which stays as it is: Undo (or Back to \
                 source) returns to it.",
            );
        });
}

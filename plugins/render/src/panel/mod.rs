//! The egui side panel: file, playback and tool controls here; constraint weights, loads and
//! solver settings in [`edit`]; the remesh in [`remesh`]; legends, metrics and the
//! convergence plot in [`report`].

mod edit;
mod remesh;
mod report;

use crate::DesignLoader;
use crate::camera::FrameRequest;
use crate::interaction::Tool;
use crate::overlays::OverlaySources;
use crate::remesh::RemeshPanel;
use crate::solver_host::{self, Edits, Snapshot, SolverHost};
use crate::viewport::{LegendInfo, PanelWidth, ViewSettings};
use bevy::prelude::*;
use bevy_egui::{EguiContexts, egui};
use std::path::Path;

/// Text fields and the last message of the panel.
#[derive(Resource, Debug, Default)]
pub struct PanelState {
    pub open_path: String,
    pub save_path: String,
    pub message: String,
}

/// Everything the panel edits, bundled to stay within bevy's system parameter limit.
#[derive(bevy::ecs::system::SystemParam)]
pub(crate) struct PanelParams<'w> {
    host: ResMut<'w, SolverHost>,
    edits: ResMut<'w, Edits>,
    snapshot: Res<'w, Snapshot>,
    view: ResMut<'w, ViewSettings>,
    legend: Res<'w, LegendInfo>,
    tool: ResMut<'w, Tool>,
    state: ResMut<'w, PanelState>,
    width: ResMut<'w, PanelWidth>,
    frame: ResMut<'w, FrameRequest>,
    loader: Option<Res<'w, DesignLoader>>,
    sources: Res<'w, OverlaySources>,
    remesh: ResMut<'w, RemeshPanel>,
}

pub(crate) fn side_panel(mut contexts: EguiContexts, mut p: PanelParams, mut commands: Commands) {
    let Ok(ctx) = contexts.ctx_mut() else {
        return;
    };
    let mut root = egui::Ui::new(
        ctx.clone(),
        "viewport".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    let response = egui::Panel::left("nervi_panel")
        .resizable(true)
        .default_size(330.0)
        .show(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                header(ui, &p);
                files(ui, &mut p, &mut commands);
                playback(ui, &mut p);
                edit::terms(ui, &mut p.edits);
                edit::loads(ui, &mut p.edits);
                edit::solver(ui, &mut p.edits);
                remesh::remesh(ui, &mut p.remesh, &p.host);
                report::display(
                    ui,
                    &mut p.view,
                    &p.legend,
                    &p.snapshot.face_scalars,
                    &p.snapshot.edge_scalars,
                );
                report::metrics(ui, &p.snapshot);
                report::convergence(ui, &p.snapshot);
            });
        });
    p.width.0 = response.response.rect.width();
}

fn header(ui: &mut egui::Ui, p: &PanelParams) {
    ui.heading(format!("Nervi — {}", p.snapshot.label));
    let s = &p.snapshot;
    ui.label(format!(
        "{} vertices, {} faces, {} edges · iteration {} · {}",
        s.mesh.n_vertices(),
        s.mesh.n_faces(),
        s.mesh.n_edges(),
        s.stats.iterations,
        p.host.status
    ));
    if let Some(err) = &s.stats.last_error {
        ui.colored_label(egui::Color32::RED, err);
    }
    ui.separator();
}

fn files(ui: &mut egui::Ui, p: &mut PanelParams, commands: &mut Commands) {
    egui::CollapsingHeader::new("File")
        .default_open(false)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.add(
                    egui::TextEdit::singleline(&mut p.state.open_path)
                        .hint_text("scene.toml or mesh.obj")
                        .desired_width(200.0),
                );
                let can_open = p.loader.is_some() && !p.state.open_path.trim().is_empty();
                if ui
                    .add_enabled(can_open, egui::Button::new("Open"))
                    .clicked()
                    && let Some(loader) = &p.loader
                {
                    let path = p.state.open_path.trim().to_string();
                    p.state.message = match (loader.0)(Path::new(&path))
                        .and_then(|d| solver_host::replace_design(commands, d, &p.sources))
                    {
                        Ok(()) => format!("opened {path}"),
                        Err(e) => e,
                    };
                }
            });
            ui.horizontal(|ui| {
                ui.add(
                    egui::TextEdit::singleline(&mut p.state.save_path)
                        .hint_text("out.obj")
                        .desired_width(200.0),
                );
                if ui
                    .add_enabled(
                        !p.state.save_path.trim().is_empty(),
                        egui::Button::new("Save OBJ"),
                    )
                    .clicked()
                {
                    let path = p.state.save_path.trim().to_string();
                    p.state.message = match solver_host::save_obj(&p.snapshot, Path::new(&path)) {
                        Ok(()) => format!("saved {path}"),
                        Err(e) => e,
                    };
                }
            });
            if !p.state.message.is_empty() {
                ui.label(&p.state.message);
            }
        });
}

fn playback(ui: &mut egui::Ui, p: &mut PanelParams) {
    ui.horizontal(|ui| {
        let play = if p.host.running {
            "⏸ Pause"
        } else {
            "▶ Play"
        };
        if ui.button(play).on_hover_text("Space").clicked() {
            p.host.running = !p.host.running;
        }
        if ui.button("Step").clicked() {
            p.host.step_once = true;
        }
        if ui
            .button("Reset")
            .on_hover_text("back to the design as loaded")
            .clicked()
        {
            p.edits.begin();
            p.edits.state = p.edits.initial().clone();
            p.edits.dirty.merge(crate::design_state::Dirty::ALL);
            p.host.running = false;
            solver_host::restart_solver(&mut p.host);
        }
        if ui.button("Frame").on_hover_text("F").clicked() {
            p.frame.0 = true;
        }
    });
    ui.horizontal(|ui| {
        if ui
            .add_enabled(p.edits.undo.can_undo(), egui::Button::new("Undo"))
            .on_hover_text("Ctrl+Z")
            .clicked()
        {
            p.edits.undo();
        }
        if ui
            .add_enabled(p.edits.undo.can_redo(), egui::Button::new("Redo"))
            .on_hover_text("Ctrl+Y")
            .clicked()
        {
            p.edits.redo();
        }
        ui.separator();
        ui.radio_value(&mut *p.tool, Tool::Drag, "Drag");
        ui.radio_value(&mut *p.tool, Tool::Supports, "Supports")
            .on_hover_text("click boundary vertices: free → fixed → gliding (or Shift+click)");
    });
    ui.horizontal(|ui| {
        let n = p.edits.state.handles.0.len();
        ui.label(format!("{n} handle(s)"));
        if ui
            .add_enabled(n > 0, egui::Button::new("Clear handles"))
            .clicked()
        {
            p.edits.begin();
            p.edits.state.handles.0.clear();
            p.edits.dirty.handles = true;
        }
    });
    ui.small("drag a vertex to pull it · right-click a handle to release it");
    ui.separator();
}

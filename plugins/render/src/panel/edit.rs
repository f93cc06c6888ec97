//! Panel sections that edit the design: constraint switches and weights, loads, solver
//! settings. Every change records an undo step once per gesture (at drag start, or per click).

use crate::design_state::Dirty;
use crate::solver_host::Edits;
use bevy_egui::egui;
use nervi_core::solver::TermKind;

/// Whether a widget response starts a new undoable edit: the start of a drag, or a change
/// that did not come from dragging (typing, clicking).
fn starts_edit(r: &egui::Response) -> bool {
    r.drag_started() || (r.changed() && !r.dragged())
}

pub(super) fn terms(ui: &mut egui::Ui, edits: &mut Edits) {
    egui::CollapsingHeader::new("Constraints and energies")
        .default_open(true)
        .show(ui, |ui| {
            if edits.state.terms.is_empty() {
                ui.label("none: the solver has nothing to do");
            }
            egui::Grid::new("terms").num_columns(2).show(ui, |ui| {
                for i in 0..edits.state.terms.len() {
                    let t = edits.state.terms[i].clone();
                    let kind = match t.kind {
                        TermKind::Constraint => "constraint",
                        TermKind::Energy => "energy",
                    };
                    let (mut enabled, mut weight) = (t.enabled, t.weight);
                    let check = ui
                        .checkbox(&mut enabled, t.name)
                        .on_hover_text(format!("{kind}: {}", t.description));
                    let slider = ui.add_enabled(
                        t.enabled,
                        egui::Slider::new(&mut weight, 1e-4..=1e3)
                            .logarithmic(true)
                            .text("weight"),
                    );
                    ui.end_row();
                    if check.changed() || slider.changed() {
                        if check.changed() || starts_edit(&slider) {
                            edits.begin();
                        }
                        let term = &mut edits.state.terms[i];
                        term.enabled = enabled;
                        term.weight = weight;
                        edits.dirty.merge(Dirty {
                            terms: true,
                            ..Default::default()
                        });
                    }
                }
            });
        });
}

pub(super) fn loads(ui: &mut egui::Ui, edits: &mut Edits) {
    egui::CollapsingHeader::new("Loads")
        .default_open(false)
        .show(ui, |ui| {
            let mut l = edits.state.loads.clone();
            let a = ui.add(
                egui::DragValue::new(&mut l.self_weight_kn_per_m)
                    .speed(0.01)
                    .range(0.0..=1e3)
                    .suffix(" kN/m self-weight"),
            );
            let b = ui.add(
                egui::DragValue::new(&mut l.area_kn_per_m2)
                    .speed(0.01)
                    .range(0.0..=1e3)
                    .suffix(" kN/m² area load"),
            );
            ui.label(format!("{} point load(s)", l.point_kn.len()));
            if a.changed() || b.changed() {
                if starts_edit(&a) || starts_edit(&b) {
                    edits.begin();
                }
                edits.state.loads = l;
                edits.dirty.merge(Dirty {
                    loads: true,
                    ..Default::default()
                });
            }
        });
}

pub(super) fn solver(ui: &mut egui::Ui, edits: &mut Edits) {
    egui::CollapsingHeader::new("Solver")
        .default_open(false)
        .show(ui, |ui| {
            let mut s = edits.state.settings.clone();
            let e = ui.add(
                egui::Slider::new(&mut s.epsilon, 1e-6..=1.0)
                    .logarithmic(true)
                    .text("ε regularizer"),
            );
            let d = ui.add(
                egui::Slider::new(&mut s.delta, 1e-3..=1e2)
                    .logarithmic(true)
                    .text("δ energies"),
            );
            let n =
                ui.add(egui::Slider::new(&mut s.steps_per_frame, 1..=20).text("steps per frame"));
            let t = ui.add(
                egui::Slider::new(&mut s.max_trials, 1..=8)
                    .text("trials per step (a rejected trial raises ε)"),
            );
            let changed = [&e, &d, &n, &t];
            if changed.iter().any(|r| r.changed()) {
                if changed.iter().any(|r| starts_edit(r)) {
                    edits.begin();
                }
                edits.state.settings = s;
                edits.dirty.merge(Dirty {
                    settings: true,
                    ..Default::default()
                });
            }
        });
}

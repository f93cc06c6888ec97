//! Mouse and keyboard in the viewport: hover and pick vertices, drag a vertex (it becomes a
//! handle and the solver steps while the button is held), click boundary vertices to cycle
//! their support (Shift+click, or the Supports tool), right-click a handle to release it, and
//! the shortcuts (Ctrl+Z / Ctrl+Y undo/redo, Space play/pause, F frame).

use crate::camera::{FOV_Y, FrameRequest, PointerCapture};
use crate::design_state::{Dirty, next_support, set_handle};
use crate::mesh_build::{to_dvec3, to_vec3};
use crate::overlays::Hover;
use crate::picking::{pick_vertex, pixel_tolerance, ray_plane};
use crate::solver_host::{Edits, Snapshot, SolverHost};
use crate::viewport::PanelWidth;
use bevy::prelude::*;
use bevy_egui::input::EguiWantsInput;

/// What a left click on a vertex does.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq)]
pub enum Tool {
    #[default]
    Drag,
    Supports,
}

/// The vertex being dragged and the plane it moves in (through it, facing the camera).
#[derive(Resource, Debug, Default, Clone, Copy)]
pub(crate) struct Drag {
    vertex: Option<usize>,
    plane_point: Vec3,
    plane_normal: Vec3,
    right_press: Option<Vec2>,
}

/// Pick radius on screen.
const PICK_PIXELS: f32 = 10.0;

pub(crate) fn update_pointer_capture(
    panel: Res<PanelWidth>,
    egui: Option<Res<EguiWantsInput>>,
    windows: Query<&Window>,
    mut capture: ResMut<PointerCapture>,
) {
    let over_panel = windows
        .iter()
        .next()
        .and_then(|w| w.cursor_position())
        .is_some_and(|c| c.x <= panel.0);
    let egui_busy = egui.is_some_and(|e| e.is_using_pointer() || e.is_popup_open());
    // A vertex drag keeps the pointer even when it passes over the panel.
    capture.over_ui = !capture.vertex_drag && (over_panel || egui_busy);
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn pointer_interaction(
    buttons: Res<ButtonInput<MouseButton>>,
    keys: Res<ButtonInput<KeyCode>>,
    windows: Query<&Window>,
    cams: Query<(&Camera, &GlobalTransform), With<Camera3d>>,
    tool: Res<Tool>,
    snapshot: Res<Snapshot>,
    mut capture: ResMut<PointerCapture>,
    mut drag: ResMut<Drag>,
    mut hover: ResMut<Hover>,
    mut edits: ResMut<Edits>,
    mut host: ResMut<SolverHost>,
) {
    let cursor = windows.iter().next().and_then(|w| w.cursor_position());
    let ray = match (cursor, cams.single()) {
        (Some(c), Ok((cam, gt))) => cam.viewport_to_world(gt, c).ok(),
        _ => None,
    };
    let height = windows.iter().next().map(|w| w.height()).unwrap_or(800.0);
    hover.0 = match ray {
        Some(r) if !capture.over_ui && drag.vertex.is_none() => pick_vertex(
            r.origin,
            *r.direction,
            snapshot.positions.iter().map(|p| to_vec3(*p)),
            pixel_tolerance(PICK_PIXELS, height, FOV_Y),
        ),
        _ => hover.0.filter(|_| drag.vertex.is_some()),
    };

    if buttons.just_pressed(MouseButton::Left)
        && !capture.over_ui
        && let Some(v) = hover.0
    {
        let shift = keys.any_pressed([KeyCode::ShiftLeft, KeyCode::ShiftRight]);
        if shift || *tool == Tool::Supports {
            toggle_support(&mut edits, &snapshot, v);
        } else if let (Some(&p), Ok((_, gt))) = (snapshot.positions.get(v), cams.single()) {
            edits.begin();
            set_handle(&mut edits.state.handles, v, p);
            edits.dirty.merge(Dirty {
                handles: true,
                ..default()
            });
            *drag = Drag {
                vertex: Some(v),
                plane_point: to_vec3(p),
                plane_normal: *gt.forward(),
                right_press: None,
            };
            capture.vertex_drag = true;
            host.dragging = true;
        }
    }
    if let (Some(v), Some(r)) = (drag.vertex, ray)
        && buttons.pressed(MouseButton::Left)
        && let Some(target) = ray_plane(r.origin, *r.direction, drag.plane_point, drag.plane_normal)
    {
        let target = to_dvec3(target);
        if edits
            .state
            .handles
            .0
            .iter()
            .any(|&(h, t)| h == v && t != target)
        {
            set_handle(&mut edits.state.handles, v, target);
            edits.dirty.merge(Dirty {
                handles: true,
                ..default()
            });
        }
    }
    if !buttons.pressed(MouseButton::Left) && drag.vertex.is_some() {
        drag.vertex = None;
        capture.vertex_drag = false;
        host.dragging = false;
    }
    release_handle_on_right_click(&buttons, cursor, &hover, &mut drag, &mut edits, &capture);
}

fn toggle_support(edits: &mut Edits, snapshot: &Snapshot, v: usize) {
    if v >= snapshot.mesh.n_vertices() || !snapshot.mesh.is_boundary_vertex(v) {
        return;
    }
    let Some(&current) = edits.state.supports.0.get(v) else {
        return;
    };
    edits.begin();
    edits.state.supports.0[v] = next_support(current);
    edits.dirty.merge(Dirty {
        supports: true,
        ..default()
    });
}

/// A right click (press and release without moving; a drag pans) on a handle removes it.
fn release_handle_on_right_click(
    buttons: &ButtonInput<MouseButton>,
    cursor: Option<Vec2>,
    hover: &Hover,
    drag: &mut Drag,
    edits: &mut Edits,
    capture: &PointerCapture,
) {
    if buttons.just_pressed(MouseButton::Right) && !capture.over_ui {
        drag.right_press = cursor;
    }
    if !buttons.just_released(MouseButton::Right) {
        return;
    }
    let clicked =
        matches!((drag.right_press.take(), cursor), (Some(a), Some(b)) if a.distance(b) < 4.0);
    if let (true, Some(v)) = (clicked, hover.0)
        && edits.state.handles.0.iter().any(|(h, _)| *h == v)
    {
        edits.begin();
        edits.state.handles.0.retain(|(h, _)| *h != v);
        edits.dirty.merge(Dirty {
            handles: true,
            ..default()
        });
    }
}

pub(crate) fn keyboard_shortcuts(
    keys: Res<ButtonInput<KeyCode>>,
    egui: Option<Res<EguiWantsInput>>,
    drag: Res<Drag>,
    mut edits: ResMut<Edits>,
    mut host: ResMut<SolverHost>,
    mut frame: ResMut<FrameRequest>,
) {
    if egui.is_some_and(|e| e.wants_any_keyboard_input()) || drag.vertex.is_some() {
        return;
    }
    let ctrl = keys.any_pressed([
        KeyCode::ControlLeft,
        KeyCode::ControlRight,
        KeyCode::SuperLeft,
        KeyCode::SuperRight,
    ]);
    let shift = keys.any_pressed([KeyCode::ShiftLeft, KeyCode::ShiftRight]);
    if ctrl && keys.just_pressed(KeyCode::KeyZ) {
        if shift {
            edits.redo();
        } else {
            edits.undo();
        }
    } else if ctrl && keys.just_pressed(KeyCode::KeyY) {
        edits.redo();
    } else if keys.just_pressed(KeyCode::Space) {
        host.running = !host.running;
    } else if keys.just_pressed(KeyCode::KeyF) {
        frame.0 = true;
    }
}

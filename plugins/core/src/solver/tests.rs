//! Solver tests with hand-computable answers, using small test-only constraints.

use super::*;
use crate::mesh::DVec3;
use crate::mesh::primitives::quad_grid;
use crate::schema::Positions;
use bevy_app::App;

/// Pulls x of every vertex to `target` with weight `w` (linear).
#[derive(Component, Default)]
struct PinX {
    target: f64,
    w: f64,
}

impl Constraint for PinX {
    const NAME: &'static str = "pin_x";
    const DESCRIPTION: &'static str = "test term";
    fn weight(&self) -> f64 {
        self.w
    }
    fn set_weight(&mut self, w: f64) {
        self.w = w;
    }
    fn rows(&self, d: &DesignRef, x: &Vars, out: &mut Rows) {
        let inv_l = 1.0 / d.length_scale;
        for v in 0..d.mesh.n_vertices() {
            out.push_linear(x.x, &[(x.position_cols(v)[0], inv_l)], self.target * inv_l);
        }
    }
}

/// |v0 − v1|² = len² (quadratic), in units of L².
#[derive(Component, Default)]
struct EdgeLength {
    len: f64,
}

impl Constraint for EdgeLength {
    const NAME: &'static str = "edge_length";
    const DESCRIPTION: &'static str = "test term";
    fn weight(&self) -> f64 {
        1.0
    }
    fn set_weight(&mut self, _: f64) {}
    fn rows(&self, d: &DesignRef, x: &Vars, out: &mut Rows) {
        let l2 = d.length_scale * d.length_scale;
        let e = x.position(1) - x.position(0);
        out.push(
            &entries::difference(x.position_cols(1), x.position_cols(0), 2.0 * e / l2),
            (e.length_squared() - self.len * self.len) / l2,
        );
    }
    fn metrics(&self, _d: &DesignRef, x: &Vars, out: &mut crate::schema::Metrics) {
        let l = (x.position(1) - x.position(0)).length();
        out.push(Self::NAME, "edge_length_m", "edge length", l, "m");
    }
}

/// Two huge equal-and-opposite rows on x0, x1: HᵀH is rank one at the scale of round-off.
#[derive(Component, Default)]
struct Degenerate;

impl Constraint for Degenerate {
    const NAME: &'static str = "degenerate";
    const DESCRIPTION: &'static str = "test term";
    fn weight(&self) -> f64 {
        1e5
    }
    fn set_weight(&mut self, _: f64) {}
    fn rows(&self, _d: &DesignRef, x: &Vars, out: &mut Rows) {
        let (a, b) = (x.position_cols(0)[0], x.position_cols(1)[0]);
        out.push(&[(a, 1.0), (b, 1.0)], 0.0);
    }
}

/// atan(x₀) = 0 on the x of vertex 0 (in metres). Newton's method, which is what
/// (Gauss–)Newton is on one equation in one unknown, overshoots from |x₀| > 1.39:
/// x ← x − atan(x)(1 + x²), each step further out with alternating sign.
#[derive(Component, Default)]
struct Atan;

impl Constraint for Atan {
    const NAME: &'static str = "atan";
    const DESCRIPTION: &'static str = "test term";
    fn weight(&self) -> f64 {
        1.0
    }
    fn set_weight(&mut self, _: f64) {}
    fn rows(&self, _d: &DesignRef, x: &Vars, out: &mut Rows) {
        let c = x.position_cols(0)[0];
        let t = x.x[c];
        out.push(&[(c, 1.0 / (1.0 + t * t))], t.atan());
    }
}

/// [`Atan`], asking for backtracking ([`Constraint::BACKTRACK`]).
#[derive(Component, Default)]
struct AtanBacktracking;

impl Constraint for AtanBacktracking {
    const NAME: &'static str = "atan_backtracking";
    const DESCRIPTION: &'static str = "test term";
    const BACKTRACK: bool = true;
    fn weight(&self) -> f64 {
        1.0
    }
    fn set_weight(&mut self, _: f64) {}
    fn rows(&self, d: &DesignRef, x: &Vars, out: &mut Rows) {
        Constraint::rows(&Atan, d, x, out);
    }
}

fn app() -> App {
    let mut app = App::new();
    app.add_plugins(crate::NerviCorePlugin)
        .add_constraint::<PinX>()
        .add_constraint::<EdgeLength>()
        .add_constraint::<Degenerate>()
        .add_constraint::<Atan>()
        .add_constraint::<AtanBacktracking>();
    app
}

/// A one-quad design whose first vertex starts at x = `x0`, with the atan(x) = 0 term.
fn atan_design(x0: f64, settings: SolverSettings) -> (App, Entity) {
    let mut app = app();
    let mut g = quad_grid(1, 1, 1.0, 1.0);
    g.positions[0].x = x0;
    let e = spawn_design(app.world_mut(), "t", g);
    app.world_mut()
        .entity_mut(e)
        .insert((Atan, DesignSettings(settings)));
    (app, e)
}

/// The step control's reason to be: the plain Gauss–Newton step of eq. 4.6 diverges on
/// atan(x) = 0 from x = 2; with the control the merit falls at every step and x → 0.
#[test]
fn overshooting_gauss_newton_diverges_without_the_step_control_and_converges_with_it() {
    let run = |step_control: bool| {
        let (mut app, e) = atan_design(
            2.0,
            SolverSettings {
                step_control,
                ..Default::default()
            },
        );
        let mut xs = Vec::new();
        let mut merits = Vec::new();
        for _ in 0..12 {
            let r = step_design(app.world_mut(), e).unwrap();
            xs.push(app.world().get::<Positions>(e).unwrap().0[0].x);
            merits.push((r.merit_before, r.merit));
        }
        (xs, merits)
    };
    let (plain, _) = run(false);
    // Newton from 2: −3.54, 13.95, −279.3, …; only ε keeps it from going further out, and it
    // never comes back.
    assert!((plain[0] + 3.5357).abs() < 1e-3, "{plain:?}");
    assert!((plain[1] - 13.949).abs() < 1e-2, "{plain:?}");
    assert!(plain[1..].iter().all(|x| x.abs() > 10.0), "{plain:?}");
    assert!(plain.iter().any(|x| x.abs() > 200.0), "{plain:?}");
    let (controlled, merits) = run(true);
    assert!(controlled[11].abs() < 1e-9, "{controlled:?}");
    for w in merits.windows(2) {
        assert!(
            w[0].1 <= w[0].0 && w[1].0 <= w[0].1,
            "merit rose: {merits:?}"
        );
    }
    assert!(merits[0].0 > 1.2 && merits[11].1 < 1e-18, "{merits:?}");
}

/// Backtracking: from x = 1.5 Newton's step on atan(x) = 0 lands at −1.69, where |atan| is
/// larger (1.04 against 0.98), so the trial is rejected; half of it lands at −0.097, which
/// the step takes on the same factorization. Without backtracking the same step needs a
/// second factorization at a larger ε. (Trust radius off, so the long step is not shortened
/// first.)
#[test]
fn backtracking_takes_half_a_rejected_step_without_a_new_factorization() {
    let run = |backtrack: bool| {
        let (mut app, e) = atan_design(
            1.5,
            SolverSettings {
                backtrack: Some(backtrack),
                trust_radius: 0.0,
                ..Default::default()
            },
        );
        step_design(app.world_mut(), e).unwrap();
        let x = app.world().get::<Positions>(e).unwrap().0[0].x;
        let s = app.world().get::<SolverStats>(e).unwrap();
        let trials = s.history.back().unwrap().trials.clone();
        (x, trials, s.factorizations)
    };
    let newton = 1.5 - 1.5f64.atan() * (1.0 + 1.5 * 1.5);
    assert!(
        newton.atan().abs() > 1.5f64.atan(),
        "the full step must overshoot"
    );
    let (x, trials, factorizations) = run(true);
    assert_eq!(factorizations, 1, "{trials:?}");
    assert_eq!(trials.len(), 2, "{trials:?}");
    assert!(!trials[0].accepted && !trials[0].halved, "{trials:?}");
    assert!(trials[1].accepted && trials[1].halved, "{trials:?}");
    // Half the (barely regularized) Newton step.
    let half = 1.5 + 0.5 * (newton - 1.5);
    assert!((x - half).abs() < 1e-4, "x = {x}, half step {half}");
    let (x, trials, factorizations) = run(false);
    assert!(factorizations >= 2, "{trials:?}");
    assert!(trials.iter().all(|t| !t.halved), "{trials:?}");
    assert!(x.atan().abs() < 1.5f64.atan(), "x = {x}");
}

/// `backtrack: None` follows the terms: a design with a term whose `BACKTRACK` is set takes
/// the half step on one factorization; with only `Atan` it does not; `Some(false)` overrides.
#[test]
fn a_term_asking_for_backtracking_turns_it_on_unless_the_settings_say_otherwise() {
    let half_step = |swap: bool, backtrack: Option<bool>| {
        let settings = SolverSettings {
            backtrack,
            trust_radius: 0.0,
            ..Default::default()
        };
        let (mut app, e) = atan_design(1.5, settings);
        if swap {
            app.world_mut()
                .entity_mut(e)
                .remove::<Atan>()
                .insert(AtanBacktracking);
        }
        step_design(app.world_mut(), e).unwrap();
        let s = app.world().get::<SolverStats>(e).unwrap();
        let trials = &s.history.back().unwrap().trials;
        assert_eq!(s.terms.len(), 1, "{:?}", s.terms);
        trials.iter().any(|t| t.halved && t.accepted)
    };
    assert!(half_step(true, None));
    assert!(!half_step(false, None));
    assert!(!half_step(true, Some(false)));
    assert!(half_step(false, Some(true)));
}

#[test]
fn one_linear_step_matches_the_regularized_least_squares_formula() {
    let mut app = app();
    let g = quad_grid(2, 2, 2.0, 2.0); // unit edges: L = 1
    let x0: Vec<f64> = g.positions.iter().map(|p| p.x).collect();
    let e = spawn_design(app.world_mut(), "t", g);
    app.world_mut().entity_mut(e).insert(PinX {
        target: 3.0,
        w: 2.0,
    });
    // The formula is the plain step: no trust radius in the way (it moves x by up to 4 L).
    app.world_mut()
        .resource_mut::<SolverSettings>()
        .trust_radius = 1e9;
    let eps = app.world().resource::<SolverSettings>().epsilon;
    step_design(app.world_mut(), e).unwrap();
    let p = &app.world().get::<Positions>(e).unwrap().0;
    for (v, q) in p.iter().enumerate() {
        // min w²(x − t)² + ε²(x − x₀)²  ⇒  x = (w² t + ε² x₀)/(w² + ε²)
        let expect = (4.0 * 3.0 + eps * eps * x0[v]) / (4.0 + eps * eps);
        assert!((q.x - expect).abs() < 1e-12, "{} vs {expect}", q.x);
    }
}

#[test]
fn quadratic_constraint_converges_and_stops_early() {
    let mut app = app();
    let g = quad_grid(1, 1, 1.0, 1.0);
    let e = spawn_design(app.world_mut(), "t", g);
    app.world_mut()
        .entity_mut(e)
        .insert(EdgeLength { len: 1.5 });
    let stats = solve(app.world_mut(), e, 30, |_, _| {}).unwrap();
    assert!(stats.converged, "{stats:?}");
    let u = app.world().get::<Unknowns>(e).unwrap();
    assert_eq!(u.block(POSITIONS).unwrap().len(), 12);
    assert!((u.block(POSITIONS).unwrap()[3] - 0.75).abs() < 1e-5); // x of vertex 1
    assert!(stats.iterations < 15, "{}", stats.iterations);
    let m = app.world().get::<crate::schema::Metrics>(e).unwrap();
    assert!((m.get("edge_length_m").unwrap() - 1.5).abs() < 1e-6);
    // The minimal-change solution moves both ends symmetrically along the edge (x axis).
    let p = &app.world().get::<Positions>(e).unwrap().0;
    assert!(
        (p[0].x + 0.75).abs() < 1e-5 && (p[1].x - 0.75).abs() < 1e-5,
        "{p:?}"
    );
    assert!(
        (p[0].y + 0.5).abs() < 1e-9 && (p[1].y + 0.5).abs() < 1e-9,
        "{p:?}"
    );
}

#[test]
fn not_positive_definite_raises_epsilon_and_reports_it() {
    let mut app = app();
    let g = quad_grid(1, 1, 1.0, 1.0);
    let e = spawn_design(app.world_mut(), "t", g);
    app.world_mut().entity_mut(e).insert(Degenerate);
    app.world_mut().resource_mut::<SolverSettings>().epsilon = 1e-8;
    step_design(app.world_mut(), e).unwrap();
    let s = app.world().get::<SolverStats>(e).unwrap();
    assert!(s.epsilon_raises > 0, "{s:?}");
    assert!(s.epsilon > 1e-8);
    let p = &app.world().get::<Positions>(e).unwrap().0;
    assert!(p.iter().all(|q| q.is_finite()));
}

#[test]
fn pattern_change_redoes_the_symbolic_analysis_only_then() {
    let mut app = app();
    let e = spawn_design(app.world_mut(), "t", quad_grid(2, 2, 2.0, 2.0));
    app.world_mut().entity_mut(e).insert(PinX {
        target: 1.0,
        w: 1.0,
    });
    for _ in 0..3 {
        step_design(app.world_mut(), e).unwrap();
    }
    assert_eq!(
        app.world().get::<SolverStats>(e).unwrap().symbolic_analyses,
        1
    );
    app.world_mut()
        .entity_mut(e)
        .insert(EdgeLength { len: 1.0 });
    step_design(app.world_mut(), e).unwrap();
    let s = app.world().get::<SolverStats>(e).unwrap();
    assert_eq!(
        (s.symbolic_analyses, s.iterations),
        (1, 1),
        "layout rebuilt: fresh stats"
    );
    assert_eq!(s.terms.len(), 2);
}

#[test]
fn bad_designs_are_errors_and_leave_positions_alone() {
    let mut app = app();
    let e = spawn_design(app.world_mut(), "t", quad_grid(1, 1, 1.0, 1.0));
    assert_eq!(step_design(app.world_mut(), e), Err(SolveError::NoTerms));
    app.world_mut().entity_mut(e).insert(PinX {
        target: 1.0,
        w: f64::NAN,
    });
    assert!(matches!(
        step_design(app.world_mut(), e),
        Err(SolveError::BadWeight { .. })
    ));
    app.world_mut().entity_mut(e).insert(PinX {
        target: f64::INFINITY,
        w: 1.0,
    });
    assert!(matches!(
        step_design(app.world_mut(), e),
        Err(SolveError::NonFiniteRow { term: "pin_x", .. })
    ));
    let original = quad_grid(1, 1, 1.0, 1.0).positions;
    assert_eq!(
        app.world().get::<Positions>(e).unwrap().0,
        original,
        "the failed steps moved nothing"
    );
    assert_eq!(
        app.world()
            .get::<SolverStats>(e)
            .unwrap()
            .last_error
            .as_deref(),
        Some("constraint `pin_x` produced a non-finite row (at row 0); check its inputs")
    );
    app.world_mut().entity_mut(e).insert(PinX {
        target: 1.0,
        w: 1.0,
    });
    app.world_mut()
        .entity_mut(e)
        .insert(crate::schema::Handles(vec![(4, DVec3::ZERO)]));
    assert_eq!(
        step_design(app.world_mut(), e),
        Err(SolveError::BadInput(
            "a handle is on vertex 4, which does not exist (the mesh has 4)".into()
        ))
    );
    app.world_mut().entity_mut(e).insert((
        crate::schema::Handles::default(),
        crate::schema::Supports::free(3),
    ));
    assert!(matches!(
        step_design(app.world_mut(), e),
        Err(SolveError::BadInput(m)) if m.contains("supports list 3 vertices")
    ));
    app.world_mut()
        .entity_mut(e)
        .insert(crate::schema::Supports::free(4));
    app.world_mut().get_mut::<Positions>(e).unwrap().0[2] = DVec3::new(f64::NAN, 0.0, 0.0);
    assert_eq!(
        step_design(app.world_mut(), e),
        Err(SolveError::NonFinitePosition(2))
    );
    let no_design = app.world_mut().spawn_empty().id();
    assert_eq!(
        step_design(app.world_mut(), no_design),
        Err(SolveError::NotADesign(no_design))
    );
}

#[test]
fn update_system_steps_running_designs_only() {
    let mut app = app();
    let a = spawn_design(app.world_mut(), "a", quad_grid(1, 1, 1.0, 1.0));
    let b = spawn_design(app.world_mut(), "b", quad_grid(1, 1, 1.0, 1.0));
    for e in [a, b] {
        app.world_mut().entity_mut(e).insert(PinX {
            target: 2.0,
            w: 1.0,
        });
    }
    app.world_mut().get_mut::<Design>(a).unwrap().running = true;
    app.update();
    app.update();
    assert_eq!(app.world().get::<SolverStats>(a).unwrap().iterations, 2);
    assert_eq!(app.world().get::<SolverStats>(b).unwrap().iterations, 0);
}

#[test]
fn the_system_takes_the_step_budget_and_reports_every_step() {
    let mut app = app();
    let e = spawn_design(app.world_mut(), "a", quad_grid(1, 1, 1.0, 1.0));
    app.world_mut().entity_mut(e).insert((
        PinX {
            target: 2.0,
            w: 1.0,
        },
        DesignSettings(SolverSettings {
            steps_per_frame: 2,
            tolerance: 0.0,
            step_tolerance: 0.0,
            ..Default::default()
        }),
    ));
    {
        let mut d = app.world_mut().get_mut::<Design>(e).unwrap();
        d.running = true;
        d.steps_left = Some(3);
    }
    app.update(); // two steps: the frame's batch
    assert_eq!(app.world().get::<LastSteps>(e).unwrap().0.len(), 2);
    app.update(); // one: the budget's last
    let last = &app.world().get::<LastSteps>(e).unwrap().0;
    assert_eq!(last.len(), 1);
    assert_eq!(last[0].as_ref().unwrap().iteration, 3);
    let d = app.world().get::<Design>(e).unwrap();
    assert!(!d.running && d.steps_left == Some(0), "{d:?}");
    app.update(); // paused: nothing more
    assert_eq!(app.world().get::<SolverStats>(e).unwrap().iterations, 3);

    // `solve` goes through the same system and needs an app's schedule to do so.
    let stats = solve(app.world_mut(), e, 2, |_, _| {}).unwrap();
    assert_eq!(stats.iterations, 5);
    let mut bare = World::new();
    let b = spawn_design(&mut bare, "b", quad_grid(1, 1, 1.0, 1.0));
    let err = solve(&mut bare, b, 1, |_, _| {}).unwrap_err();
    assert!(err.to_string().contains("Main schedule"), "{err}");
}

#[test]
fn frozen_positions_do_not_move() {
    let mut app = app();
    let e = spawn_design(app.world_mut(), "t", quad_grid(1, 1, 1.0, 1.0));
    app.world_mut().entity_mut(e).insert((
        EdgeLength { len: 2.0 },
        DesignSettings(SolverSettings {
            freeze_positions: true,
            ..Default::default()
        }),
    ));
    let before = app.world().get::<Positions>(e).unwrap().clone();
    step_design(app.world_mut(), e).unwrap();
    assert_eq!(app.world().get::<Positions>(e).unwrap(), &before);
    // The residual is reported, not hidden: (1² − 2²)/L² with L = 1.
    let s = app.world().get::<SolverStats>(e).unwrap();
    assert!((s.terms[0].max - 3.0).abs() < 1e-12, "{:?}", s.terms);
}

/// A playground left running: 1,000 steps keep the history at its capacity, and despawning the
/// design drops its solver state.
#[test]
fn history_stays_bounded_and_state_goes_with_the_design() {
    let mut app = app();
    let e = spawn_design(app.world_mut(), "t", quad_grid(2, 2, 2.0, 2.0));
    app.world_mut().entity_mut(e).insert(PinX {
        target: 0.5,
        w: 1.0,
    });
    for k in 0..1000 {
        // Move the design from outside now and then, as a drag does.
        if k % 100 == 50 {
            app.world_mut().get_mut::<Positions>(e).unwrap().0[0].x += 0.1;
        }
        step_design(app.world_mut(), e).unwrap();
    }
    let s = app.world().get::<SolverStats>(e).unwrap();
    assert_eq!(s.iterations, 1000);
    assert_eq!(s.history.len(), HISTORY_CAPACITY);
    assert_eq!(s.history.back().unwrap().iteration, 1000);
    assert_eq!(
        s.history.front().unwrap().iteration,
        1000 - HISTORY_CAPACITY + 1
    );
    assert!(app.world().resource::<SolverStates>().0.contains_key(&e));
    app.world_mut().despawn(e);
    assert!(!app.world().resource::<SolverStates>().0.contains_key(&e));
}

/// |v₀ − v₁|² = 1 with a gradient that is off by a factor on one side, or misses an entry:
/// the finite-difference checker must catch both.
#[derive(Component, Default)]
struct WrongGradient {
    drop_entry: bool,
}

impl Constraint for WrongGradient {
    const NAME: &'static str = "wrong_gradient";
    const DESCRIPTION: &'static str = "test term with a wrong Jacobian";
    fn weight(&self) -> f64 {
        1.0
    }
    fn set_weight(&mut self, _: f64) {}
    fn rows(&self, _d: &DesignRef, x: &Vars, out: &mut Rows) {
        let e = x.position(1) - x.position(0);
        let mut entries: Vec<(usize, f64)> =
            entries::difference(x.position_cols(1), x.position_cols(0), 2.0 * e).to_vec();
        if self.drop_entry {
            entries.pop(); // ∂/∂z₀ missing
        } else {
            entries[0].1 *= 1.5; // ∂/∂x₁ wrong
        }
        out.push(&entries, e.length_squared() - 1.0);
    }
}

#[test]
fn finite_difference_check_catches_wrong_and_missing_entries() {
    for drop_entry in [false, true] {
        let mut app = app();
        app.add_constraint::<WrongGradient>();
        let e = spawn_design(app.world_mut(), "t", quad_grid(1, 1, 1.0, 1.0));
        app.world_mut()
            .entity_mut(e)
            .insert(WrongGradient { drop_entry });
        let r = fd::check_constraint::<WrongGradient>(app.world(), e, fd::FdOptions::default());
        assert!(r.max_error > 0.1, "{drop_entry}: {r:?}");
        let caught = std::panic::catch_unwind(|| r.assert_ok(1e-6));
        assert!(
            caught.is_err(),
            "{drop_entry}: assert_ok passed a wrong Jacobian"
        );
    }
}

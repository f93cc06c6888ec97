//! Closed-form checks of the frame model (derived in each test) and its error reports.

use crate::model::{FrameModel, Joints, Member, NodalLoad, NodeSupport};
use crate::section::{Material, Section, SectionProperties};
use crate::solve::{AnalysisError, analyze};
use glam::DVec3;

const E: f64 = 210e6;
const G: f64 = 81e6;

fn props(a: f64, iy: f64, iz: f64, j: f64) -> Section {
    Section::Properties(SectionProperties {
        a,
        iy,
        iz,
        j,
        wy: 1e-4,
        wz: 1e-4,
    })
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Nodes on a polyline split into `n` members each, sharing the corner nodes.
fn polyline(points: &[DVec3], n: usize, section: Section, local_z: &[DVec3]) -> FrameModel {
    let mut nodes = vec![points[0].to_array()];
    let mut members = Vec::new();
    for (s, w) in points.windows(2).enumerate() {
        for k in 1..=n {
            nodes.push(w[0].lerp(w[1], k as f64 / n as f64).to_array());
            members.push(Member {
                nodes: [nodes.len() - 2, nodes.len() - 1],
                section,
                local_z: local_z[s].to_array(),
            });
        }
    }
    FrameModel {
        joints: Joints::Rigid,
        material: Material::STEEL_S235,
        nodes,
        members,
        supports: vec![],
        loads: vec![],
        self_weight: false,
    }
}

fn load(node: usize, force: [f64; 3], moment: [f64; 3]) -> NodalLoad {
    NodalLoad {
        node,
        force,
        moment,
    }
}

fn support(node: usize, restrained: [bool; 6]) -> NodeSupport {
    NodeSupport { node, restrained }
}

const CLAMPED: [bool; 6] = [true; 6];

/// Cantilever of length L along a skew direction, clamped at node 0. With cubic Hermite
/// elements and end loads the beam solution is exact: tip deflection P L³/(3EI) and rotation
/// P L²/(2EI) under a tip force, M L/(EI) and M L²/(2EI) under a tip moment, N L/(EA) axially
/// and T L/(GJ) in torsion.
#[test]
fn cantilever_matches_the_beam_formulas_in_every_direction() {
    let (a, iy, iz, j) = (2.0e-3, 8.0e-6, 3.0e-6, 5.0e-6);
    let l = 3.0;
    let x = DVec3::new(1.0, 2.0, 0.5).normalize();
    let zref = DVec3::Z;
    let frame = crate::element::LocalFrame::new(DVec3::ZERO, x, zref).unwrap();
    let mut m = polyline(&[DVec3::ZERO, x * l], 10, props(a, iy, iz, j), &[zref]);
    m.supports = vec![support(0, CLAMPED)];
    let tip = m.nodes.len() - 1;
    let p = 2.5;
    let at_tip = |m: &FrameModel, f: DVec3, mo: DVec3| {
        let mut m = m.clone();
        m.loads = vec![load(tip, f.to_array(), mo.to_array())];
        let s = analyze(&m).unwrap();
        let d = s.displacements[tip];
        (
            DVec3::new(d[0], d[1], d[2]),
            DVec3::new(d[3], d[4], d[5]),
            s,
        )
    };
    // Force along local z: bending about y.
    let (u, r, s) = at_tip(&m, -p * frame.z, DVec3::ZERO);
    assert!(
        rel(u.dot(-frame.z), p * l.powi(3) / (3.0 * E * iy)) < 1e-9,
        "{u}"
    );
    assert!(
        rel(r.dot(frame.y), p * l * l / (2.0 * E * iy)) < 1e-9,
        "{r}"
    );
    assert!(u.dot(frame.y).abs() < 1e-12 && u.dot(frame.x).abs() < 1e-12);
    assert!(rel(s.strain_energy, 0.5 * p * p * l.powi(3) / (3.0 * E * iy)) < 1e-9);
    assert!(s.axial_work_ratio < 1e-12);
    // Force along local y: bending about z.
    let (u, r, _) = at_tip(&m, p * frame.y, DVec3::ZERO);
    assert!(rel(u.dot(frame.y), p * l.powi(3) / (3.0 * E * iz)) < 1e-9);
    assert!(rel(r.dot(frame.z), p * l * l / (2.0 * E * iz)) < 1e-9);
    // Tip moment about y: uniform curvature.
    let mo = 1.3;
    let (u, r, _) = at_tip(&m, DVec3::ZERO, mo * frame.y);
    assert!(rel(r.dot(frame.y), mo * l / (E * iy)) < 1e-9);
    assert!(rel(u.dot(-frame.z), mo * l * l / (2.0 * E * iy)) < 1e-9);
    // Axial force and torque.
    let (u, _, s) = at_tip(&m, p * frame.x, DVec3::ZERO);
    assert!(rel(u.dot(frame.x), p * l / (E * a)) < 1e-9);
    assert!((s.axial_work_ratio - 1.0).abs() < 1e-12);
    assert!(s.members.iter().all(|r| rel(r.n, p) < 1e-9));
    let (_, r, _) = at_tip(&m, DVec3::ZERO, mo * frame.x);
    assert!(rel(r.dot(frame.x), mo * l / (G * j)) < 1e-9);
    // Clamp moment = P L (the member at the support), shear = P.
    let (_, _, s) = at_tip(&m, -p * frame.z, DVec3::ZERO);
    assert!(rel(s.members[0].my, p * l) < 1e-9);
    assert!(rel(s.members[0].vz.abs(), p) < 1e-9);
    // Reactions balance the load.
    let rz: DVec3 = s
        .reactions
        .iter()
        .map(|r| DVec3::new(r[0], r[1], r[2]))
        .sum();
    assert!((rz - p * frame.z).length() < 1e-9, "{rz}");
}

/// A pin-jointed triangle truss in the x–z plane: supports at (0,0,0) (pinned) and (2,0,0)
/// (vertical roller), apex (1,0,1) loaded by P downwards. Method of joints: each rafter at 45°
/// carries −P/√2 (compression), the tie +P/2. Members carry axial force only: w_a = 1.
#[test]
fn pin_jointed_truss_matches_the_method_of_joints_and_is_all_axial() {
    let p = 10.0;
    let s = Section::parse("chs 60x4").unwrap();
    let m = FrameModel {
        joints: Joints::Pinned,
        material: Material::STEEL_S235,
        nodes: vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 1.0]],
        members: [[0, 2], [1, 2], [0, 1]]
            .into_iter()
            .map(|nodes| Member {
                nodes,
                section: s,
                local_z: [0.0, 0.0, 1.0],
            })
            .collect(),
        // Out of the plane every node is held in y (a plane truss).
        supports: vec![
            support(0, [true, true, true, false, false, false]),
            support(1, [false, true, true, false, false, false]),
            support(2, [false, true, false, false, false, false]),
        ],
        loads: vec![load(2, [0.0, 0.0, -p], [0.0; 3])],
        self_weight: false,
    };
    let r = analyze(&m).unwrap();
    assert!(
        rel(r.members[0].n, -p / 2f64.sqrt()) < 1e-9,
        "{}",
        r.members[0].n
    );
    assert!(rel(r.members[1].n, -p / 2f64.sqrt()) < 1e-9);
    assert!(rel(r.members[2].n, p / 2.0) < 1e-9);
    assert_eq!(r.axial_work_ratio, 1.0);
    assert!(r.members.iter().all(|m| m.my == 0.0 && m.mz == 0.0));
    // Apex deflection by virtual work: Σ N n L / EA with n = N / P.
    let a = s.properties().a;
    let delta: f64 = r
        .members
        .iter()
        .map(|m| m.n * (m.n / p) * m.length / (E * a))
        .sum();
    assert!(rel(-r.displacements[2][2], delta) < 1e-9);
    assert!(rel(r.strain_energy, r.external_work) < 1e-9);
}

/// Portal frame in the x–z plane: columns of height h and a beam of span L, pinned bases
/// (rotation about x also held: out of the plane the two pins alone leave a rotation free),
/// H/2 at each top corner. Antisymmetry gives each base shear H/2 and a zero beam axial force;
/// column moments grow to Hh/2 at the top, the beam's go linearly from Hh/2 to −Hh/2, the
/// columns carry ±Hh/L. Then U = H²h³/(12EIc) + H²h²L/(24EIb) + H²h³/(L²EAc), and the sway
/// Δ = 2U/H = Hh³/(6EIc) + Hh²L/(12EIb) + 2Hh³/(L²EAc).
#[test]
fn portal_frame_sway_matches_the_force_method() {
    let (h, l, hload) = (4.0, 6.0, 20.0);
    let (ac, ic, ab, ib) = (3.0e-3, 2.0e-5, 4.0e-3, 5.0e-5);
    let column = props(ac, ic, 1e-5, 1e-5);
    let beam = props(ab, ib, 1e-5, 1e-5);
    let corners = [
        DVec3::ZERO,
        DVec3::new(0.0, 0.0, h),
        DVec3::new(l, 0.0, h),
        DVec3::new(l, 0.0, 0.0),
    ];
    // Bending in the x–z plane is about local y = global y for every member.
    let axes = [-DVec3::X, DVec3::Z, DVec3::X];
    let mut m = polyline(&corners, 4, column, &axes);
    for member in &mut m.members[4..8] {
        member.section = beam;
    }
    let base_b = m.nodes.len() - 1;
    let pinned = [true, true, true, true, false, false];
    m.supports = vec![support(0, pinned), support(base_b, pinned)];
    m.loads = vec![
        load(4, [hload / 2.0, 0.0, 0.0], [0.0; 3]),
        load(8, [hload / 2.0, 0.0, 0.0], [0.0; 3]),
    ];
    let r = analyze(&m).unwrap();
    let sway = hload * h.powi(3) / (6.0 * E * ic)
        + hload * h * h * l / (12.0 * E * ib)
        + 2.0 * hload * h.powi(3) / (l * l * E * ac);
    assert!(
        rel(r.displacements[4][0], sway) < 1e-9,
        "{} vs {sway}",
        r.displacements[4][0]
    );
    assert!(rel(r.displacements[8][0], sway) < 1e-9);
    // Column top moment Hh/2, beam axial force 0, column axial ±Hh/L.
    assert!(rel(r.members[3].my, hload * h / 2.0) < 1e-9);
    assert!(r.members[4..8].iter().all(|b| b.n.abs() < 1e-9));
    assert!(rel(r.members[0].n.abs(), hload * h / l) < 1e-9);
    assert!(rel(r.strain_energy, 0.5 * hload * sway) < 1e-9);
}

#[test]
fn structures_that_can_move_are_reported_as_mechanisms() {
    let base = {
        let mut m = polyline(
            &[
                DVec3::ZERO,
                DVec3::new(0.0, 0.0, 3.0),
                DVec3::new(4.0, 0.0, 3.0),
            ],
            2,
            Section::parse("rhs 120x60x5").unwrap(),
            &[-DVec3::X, DVec3::Z],
        );
        m.loads = vec![load(2, [0.0, 0.0, -1.0], [0.0; 3])];
        m
    };
    // No supports at all.
    assert_eq!(analyze(&base), Err(AnalysisError::NoSupports));
    // Held only horizontally: nothing holds it up.
    let mut m = base.clone();
    m.supports = vec![support(0, [true, true, false, true, true, true])];
    assert_eq!(analyze(&m), Err(AnalysisError::NoVerticalSupport));
    // Two pins on one vertical line: the frame spins about it.
    let mut m = base.clone();
    let last = m.nodes.len() - 1;
    m.supports = vec![
        support(0, [true, true, true, false, false, false]),
        support(1, [true, true, true, false, false, false]),
    ];
    let err = analyze(&m).unwrap_err();
    let AnalysisError::Mechanism { motion, .. } = &err else {
        panic!("{err}")
    };
    assert!(motion.contains(&format!("vertex {last}")), "{err}");
    // Pin-jointed square without a diagonal: it shears.
    let sq = FrameModel {
        joints: Joints::Pinned,
        material: Material::STEEL_S235,
        nodes: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 1.0],
            [0.0, 0.0, 1.0],
        ],
        members: [[0, 1], [1, 2], [2, 3], [3, 0]]
            .into_iter()
            .map(|nodes| Member {
                nodes,
                section: Section::parse("chs 60x4").unwrap(),
                local_z: [0.0, 1.0, 0.0],
            })
            .collect(),
        supports: (0..4)
            .map(|n| support(n, [n < 2, true, n < 2, false, false, false]))
            .collect(),
        loads: vec![load(2, [1.0, 0.0, 0.0], [0.0; 3])],
        self_weight: false,
    };
    let err = analyze(&sq).unwrap_err();
    let AnalysisError::Mechanism { motion, .. } = &err else {
        panic!("{err}")
    };
    assert!(
        motion.contains("vertex 2 (ux") && motion.contains("vertex 3 (ux"),
        "{err}"
    );
    assert!(err.to_string().contains("try rigid joints"));
    // The same square with a diagonal stands.
    let mut braced = sq.clone();
    braced.members.push(Member {
        nodes: [0, 2],
        ..sq.members[0].clone()
    });
    let r = analyze(&braced).unwrap();
    assert!(
        rel(r.members[4].n, 2f64.sqrt()) < 1e-9,
        "{}",
        r.members[4].n
    );
}

#[test]
fn bad_models_are_named() {
    let mut m = polyline(
        &[DVec3::ZERO, DVec3::X],
        1,
        Section::parse("chs 60x4").unwrap(),
        &[DVec3::Z],
    );
    m.supports = vec![support(0, CLAMPED)];
    let mut bad = m.clone();
    bad.nodes.push([5.0, 5.0, 5.0]);
    assert_eq!(analyze(&bad), Err(AnalysisError::Unconnected(vec![2])));
    let mut bad = m.clone();
    bad.nodes[1] = [f64::NAN, 0.0, 0.0];
    assert_eq!(analyze(&bad), Err(AnalysisError::NonFiniteNode(1)));
    let mut bad = m.clone();
    bad.nodes[1] = bad.nodes[0];
    assert!(matches!(
        analyze(&bad),
        Err(AnalysisError::ZeroLength { member: 0, .. })
    ));
    let mut bad = m.clone();
    bad.loads = vec![load(7, [0.0, 0.0, 1.0], [0.0; 3])];
    assert_eq!(analyze(&bad), Err(AnalysisError::BadLoadNode(7)));
    let mut bad = m.clone();
    bad.loads = vec![load(1, [0.0, 0.0, f64::INFINITY], [0.0; 3])];
    assert_eq!(analyze(&bad), Err(AnalysisError::NonFiniteLoad(1)));
    let mut bad = m.clone();
    bad.members[0].nodes = [0, 9];
    assert!(matches!(
        analyze(&bad),
        Err(AnalysisError::BadNode { node: 9, .. })
    ));
    let mut bad = m;
    bad.members[0].section = Section::CircularHollow { d: 0.05, t: 0.03 };
    assert!(matches!(
        analyze(&bad),
        Err(AnalysisError::BadSection { member: 0, .. })
    ));
}

mod gridshell {
    use super::rel;
    use crate::design::{FrameSettings, frame_model};
    use crate::model::FrameModel;
    use crate::sizing::{Sizing, size};
    use crate::solve::analyze;
    use crate::{FrameAnalysis, FrameAnalysisFailed, FrameAnalysisPlugin, FrameResults};
    use bevy_app::App;
    use nervi_core::mesh::DVec3;
    use nervi_core::mesh::MeshData;
    use nervi_core::mesh::primitives::{dome_height, lift, quad_grid};
    use nervi_core::schema::{Loads, NodeAxes, Positions, Support, Supports};

    /// A 12 m square quad dome of 2.5 m rise, boundary held, 1.5 kN/m² on top of the steel.
    fn dome(n: usize) -> (MeshData, Supports, Loads) {
        let mut d = quad_grid(n, n, 12.0, 12.0);
        lift(&mut d, dome_height(12.0, 12.0, 2.5));
        let s = Supports::boundary(&d.mesh, Support::Fixed);
        let l = Loads {
            self_weight_kn_per_m: 0.5,
            area_kn_per_m2: 1.5,
            point_kn: vec![(n / 2 * (n + 2), 3.0)],
        };
        (d, s, l)
    }

    fn model(n: usize) -> FrameModel {
        let (d, s, l) = dome(n);
        frame_model(
            &d.mesh,
            &d.positions,
            Some(&s),
            Some(&l),
            None,
            &FrameSettings::default(),
        )
        .unwrap()
    }

    #[test]
    fn strain_energy_equals_the_work_of_the_loads_and_reactions_balance_them() {
        let m = model(12);
        let r = analyze(&m).unwrap();
        assert!(
            rel(r.strain_energy, r.external_work) < 1e-9,
            "{} {}",
            r.strain_energy,
            r.external_work
        );
        // The loads: area 1.5 kN/m² on the faces + 3 kN + ρgA of every member (the scene's
        // 0.5 kN/m is replaced by the sections' own weight, see `SelfWeight`).
        let (d, s, _) = dome(12);
        let area = d.mesh.total_area(&d.positions);
        let steel = m.material.unit_weight() * m.steel_volume();
        let total = 1.5 * area + 3.0 + steel;
        assert!(
            rel(r.vertical_reaction(), total) < 1e-9,
            "{} vs {total}",
            r.vertical_reaction()
        );
        // Free vertices are in equilibrium: reactions only where held.
        for v in (0..d.mesh.n_vertices()).filter(|&v| !s.is_supported(v)) {
            assert!(
                r.reactions[v].iter().all(|x| x.abs() < 1e-8),
                "{v}: {:?}",
                r.reactions[v]
            );
        }
        // Per-member energies add to the total; w_a is their axial share.
        let axial: f64 = r.members.iter().map(|m| m.energy.axial).sum();
        assert!(rel(r.axial_work_ratio, axial / r.strain_energy) < 1e-12);
        assert!(r.axial_work_ratio > 0.0 && r.axial_work_ratio < 1.0);
    }

    #[test]
    fn members_follow_the_node_axes_when_the_design_has_them() {
        let (d, s, l) = dome(4);
        let n = d.mesh.n_vertices();
        let axes = NodeAxes(vec![DVec3::X; n]);
        let m = frame_model(
            &d.mesh,
            &d.positions,
            Some(&s),
            Some(&l),
            Some(&axes),
            &FrameSettings::default(),
        )
        .unwrap();
        assert!(m.members.iter().all(|m| m.local_z == [2.0, 0.0, 0.0]));
        let normals = model(4);
        assert!(normals.members.iter().all(|m| m.local_z[2] > 0.0));
        // Edge beams and single members can have their own sections.
        let rhs = crate::section::Section::parse("rhs 200x100x8").unwrap();
        let tube = crate::section::Section::parse("chs 88.9x5").unwrap();
        let settings = FrameSettings {
            boundary_section: Some(rhs),
            member_sections: vec![([6, 7], tube)],
            ..Default::default()
        };
        let m = frame_model(&d.mesh, &d.positions, Some(&s), Some(&l), None, &settings).unwrap();
        for (e, member) in m.members.iter().enumerate() {
            let want = if member.nodes == [6, 7] || member.nodes == [7, 6] {
                tube
            } else if d.mesh.is_boundary_edge(e) {
                rhs
            } else {
                crate::DEFAULT_SECTION
            };
            assert_eq!(member.section, want, "member {e}");
        }
        let bad = FrameSettings {
            member_sections: vec![([0, 24], tube)],
            ..Default::default()
        };
        let err = frame_model(&d.mesh, &d.positions, Some(&s), Some(&l), None, &bad).unwrap_err();
        assert!(err.contains("no such edge"), "{err}");
        let short = NodeAxes(vec![DVec3::X; n - 1]);
        let err = frame_model(
            &d.mesh,
            &d.positions,
            Some(&s),
            Some(&l),
            Some(&short),
            &FrameSettings::default(),
        )
        .unwrap_err();
        assert!(err.contains("node axes"), "{err}");
    }

    #[test]
    fn the_model_json_reads_back_to_the_same_analysis() {
        let m = model(6);
        let text = serde_json::to_string_pretty(&m.to_json()).unwrap();
        let back = FrameModel::from_json(&serde_json::from_str(&text).unwrap()).unwrap();
        assert!(back == m, "the model read back differs");
        assert_eq!(
            analyze(&back).unwrap().strain_energy,
            analyze(&m).unwrap().strain_energy
        );
        let mut wrong = m.to_json();
        wrong["format"] = "other".into();
        assert!(
            FrameModel::from_json(&wrong)
                .unwrap_err()
                .contains("format")
        );
    }

    #[test]
    fn fully_stressed_sizing_ends_with_no_member_overloaded_and_the_heavy_ones_at_capacity() {
        let mut m = model(8);
        // A small minimum section so that sizing has work to do.
        for member in &mut m.members {
            member.section = crate::section::Section::parse("chs 30x2").unwrap();
        }
        let before = analyze(&m).unwrap();
        assert!(before.max_utilization > 1.5, "{}", before.max_utilization);
        let z = size(&m, &Sizing::default()).unwrap();
        assert!(z.converged, "{} iterations", z.iterations);
        let tol = Sizing::default().tolerance;
        // Converged within 1 % of scale: utilization within (1.01)³ of 1.
        assert!(
            z.solution.max_utilization <= (1.0 + tol).powi(3),
            "{}",
            z.solution.max_utilization
        );
        for (r, &s) in z.solution.members.iter().zip(&z.scales) {
            if s > 1.0 + tol {
                assert!(
                    r.utilization > 0.95,
                    "scale {s}, utilization {}",
                    r.utilization
                );
            }
        }
        assert!(rel(z.steel_mass, z.model.steel_volume() * 7850.0) < 1e-12);
        assert!(z.steel_volume > m.steel_volume());
    }

    #[test]
    fn the_plugin_analyses_a_design_and_reports_a_failure_as_a_component() {
        let (d, s, l) = dome(6);
        let mut app = App::new();
        app.add_plugins(FrameAnalysisPlugin);
        let e = app
            .world_mut()
            .spawn((
                d.mesh.clone(),
                Positions(d.positions.clone()),
                s.clone(),
                l.clone(),
                FrameAnalysis::default(),
            ))
            .id();
        app.update();
        let got = app.world().get::<FrameResults>(e).expect("analysed");
        let direct = analyze(&model(6)).unwrap();
        assert_eq!(got.solution.strain_energy, direct.strain_energy);
        assert_eq!(got.solution.displacements, direct.displacements);
        // While the solver runs on the design the analysis waits, then follows.
        app.world_mut()
            .entity_mut(e)
            .insert(nervi_core::solver::Design {
                running: true,
                ..Default::default()
            });
        let moved: Vec<_> = d.positions.iter().map(|p| *p * 1.01).collect();
        app.world_mut()
            .entity_mut(e)
            .insert(Positions(moved.clone()));
        app.update();
        let stale = app.world().get::<FrameResults>(e).unwrap().model.nodes[7];
        assert_eq!(stale, d.positions[7].to_array());
        assert!(app.world().get::<crate::FrameAnalysisStale>(e).is_some());
        app.world_mut()
            .get_mut::<nervi_core::solver::Design>(e)
            .unwrap()
            .running = false;
        app.update();
        assert_eq!(
            app.world().get::<FrameResults>(e).unwrap().model.nodes[7],
            moved[7].to_array()
        );
        assert!(app.world().get::<crate::FrameAnalysisStale>(e).is_none());
        // Taking the supports away: a failure component naming the problem, no stale results.
        app.world_mut()
            .entity_mut(e)
            .insert(Supports::free(d.mesh.n_vertices()));
        app.update();
        assert!(app.world().get::<FrameResults>(e).is_none());
        let failed = app
            .world()
            .get::<FrameAnalysisFailed>(e)
            .expect("failure reported");
        assert!(failed.0.contains("no supports"), "{}", failed.0);
    }
}

//! What the renderer is given: the deflected shape drawn through the nodes with the beam's
//! own interpolation, orbit trails with one marker per revolution, a spectrum whose peak is
//! the traced sinusoid's amplitude and frequency, forward whirl at positive frequency in the
//! full spectrum, and an automatic exaggeration that makes the largest deflection visible.

use crate::common;

use std::f64::consts::TAU;

use common::whirl;
use rotorscope::model::presets;
use rotorscope::scene::{Drawing, Scene, SceneOptions};

fn scene(full: bool, exaggeration: Option<f64>) -> (rotorscope::model::Model, Scene) {
    let model = presets::load("paper-study", &[]).unwrap();
    let mut o = SceneOptions::defaults(&model, 1530.0);
    o.full_spectrum = full;
    o.exaggeration = exaggeration;
    let s = Scene::new(&model, o).unwrap();
    (model, s)
}

/// Feeds `seconds` of whirl at `hz` in frames of 16 steps.
fn feed(model: &rotorscope::model::Model, s: &mut Scene, hz: f64, seconds: f64) {
    let w = TAU * hz;
    let dofs = s.trace_dofs().to_vec();
    let n = (seconds / (16.0 * model.integrator.dt)).ceil() as u64;
    for k in 0..n {
        s.push(&whirl::frame(model, &dofs, w, k, 16));
    }
}

#[test]
fn tubes_pass_through_the_nodes_and_follow_the_slopes_between() {
    let (model, mut s) = scene(false, Some(1000.0));
    feed(&model, &mut s, 25.0, 0.05);
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    let t = s.time();
    let q = whirl::q(&model, TAU * 25.0, t);
    let e = 1000.0;
    let lp = &model.rotors[0];
    let tube = &d.tubes[0];
    // 6 points per element, the nodes at every 6th.
    assert_eq!(tube.points.len(), 6 * lp.segments.len() + 1);
    for (i, z) in lp.node_z.iter().enumerate() {
        let p = tube.points[6 * i];
        let dof = 4 * i;
        assert!((p[0] as f64 - z).abs() < 1e-6, "axial position of node {i}");
        assert!((p[1] as f64 - e * q[dof + 1]).abs() < 1e-6, "y of node {i}");
        assert!((p[2] as f64 + e * q[dof]).abs() < 1e-6, "x of node {i}");
    }
    // Between nodes: the cubic through both ends' displacements and slopes is close to the
    // sine it samples (a wrong slope sign would bow it the other way by ~slope·l/4).
    let (z0, z1) = model.axial_span();
    let l = z1 - z0;
    let w = TAU * 25.0;
    for k in [3usize, 21, 39] {
        let p = tube.points[k];
        let z = p[0] as f64;
        let amp = whirl::A * (std::f64::consts::PI * (z - z0) / l).sin();
        let want_y = e * amp * (w * t).sin();
        assert!(
            (p[1] as f64 - want_y).abs() < 2e-3 * e * whirl::A,
            "mid-element point {k}: y {} vs {want_y}",
            p[1]
        );
    }
}

#[test]
fn orbit_trails_hold_their_revolutions_with_one_marker_each() {
    let (model, mut s) = scene(false, None);
    // HP nodes whirl at 25 Hz = the HP speed in the synthetic frames (ratio 1).
    feed(&model, &mut s, 25.0, 0.6);
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    assert_eq!(d.orbits.len(), 3);
    for p in &d.orbits {
        // Three revolutions of the node's rotor: three once-per-revolution markers (±1 at the
        // trail's ends).
        assert!(
            (2..=4).contains(&p.markers.len()),
            "{}: {} markers",
            p.title,
            p.markers.len()
        );
        // The trail is the circle of radius A·sin(π s) at that node.
        let r: Vec<f32> = p
            .points
            .iter()
            .map(|q| (q[0] * q[0] + q[1] * q[1]).sqrt())
            .collect();
        let (lo, hi) = r
            .iter()
            .fold((f32::MAX, 0f32), |(a, b), x| (a.min(*x), b.max(*x)));
        assert!(hi - lo < 1e-3 * hi, "{}: radius {lo}..{hi} µm", p.title);
        assert!((p.peak - hi).abs() < 1e-3 * hi);
        assert!(p.half_range >= p.peak, "axes hold the orbit");
    }
}

#[test]
fn spectrum_peak_is_the_traced_sinusoid() {
    let (model, mut s) = scene(false, None);
    // 40 Hz lies on a bin of the 1 s window.
    feed(&model, &mut s, 40.0, 1.2);
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    let sp = &d.spectrum;
    assert!(sp.ready);
    let (i, a) = sp
        .amplitude_um
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .unwrap();
    // The spectrum node is the joint's first node: amplitude A·sin(π s) there.
    let node = s.options().spectrum_node;
    let want = whirl::q(&model, 0.0, 0.0)[node.dof()] * 1e6;
    assert!(
        (sp.freq_hz[i] - 40.0).abs() < 0.51,
        "peak at {} Hz",
        sp.freq_hz[i]
    );
    assert!(
        ((*a as f64) - want).abs() < 0.01 * want,
        "amplitude {a} µm vs {want} µm"
    );
}

#[test]
fn full_spectrum_puts_forward_whirl_at_positive_frequency() {
    let (model, mut s) = scene(true, None);
    feed(&model, &mut s, 40.0, 1.2);
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    let sp = &d.spectrum;
    let at = |f: f32| {
        sp.freq_hz
            .iter()
            .zip(&sp.amplitude_um)
            .min_by(|a, b| (a.0 - f).abs().total_cmp(&(b.0 - f).abs()))
            .map(|x| *x.1)
            .unwrap()
    };
    let fwd = at(40.0);
    let bwd = at(-40.0);
    assert!(
        fwd > 1000.0 * bwd.max(1e-12),
        "forward {fwd}, backward {bwd}"
    );
    assert!(sp.f_range_hz[0] < 0.0 && sp.f_range_hz[1] > 0.0);
    // Backward whirl lines are marked at the spools' negative frequencies.
    let hp = sp
        .markers
        .iter()
        .find(|m| m.label == "−fH")
        .expect("−fH marked");
    assert!((hp.freq_hz + 40.0).abs() < 1e-3, "{}", hp.freq_hz);
}

#[test]
fn automatic_exaggeration_makes_the_largest_deflection_a_few_percent_of_the_length() {
    let (model, mut s) = scene(false, None);
    feed(&model, &mut s, 25.0, 0.1);
    let e = s.exaggeration();
    let (z0, z1) = model.axial_span();
    let shown = e * whirl::A / (z1 - z0);
    assert!(
        (0.01..=0.05).contains(&shown),
        "exaggeration {e}: {shown} of the length"
    );
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    assert!(
        d.overlay.iter().any(|l| l.contains(&format!("×{e:.0}"))),
        "{:?}",
        d.overlay
    );
}

#[test]
fn a_gap_in_the_stream_restarts_the_history() {
    let (model, mut s) = scene(false, None);
    feed(&model, &mut s, 25.0, 0.3);
    let dofs = s.trace_dofs().to_vec();
    // Jump ahead 100 frames.
    s.push(&whirl::frame(&model, &dofs, TAU * 25.0, 10_000, 16));
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    assert!(
        d.orbits[0].points.len() <= 16,
        "{}",
        d.orbits[0].points.len()
    );
    assert!(!d.spectrum.ready);
}

/// A bearing on a support is drawn in a housing on a post, the housing and the outer race
/// where the support has moved (×exaggeration), and named with its support.
#[test]
fn a_support_is_drawn_as_a_housing_that_moves_with_it() {
    let model = presets::load("friswell-pedestals", &[]).unwrap();
    let mut o = SceneOptions::defaults(&model, 2000.0);
    o.exaggeration = Some(1000.0);
    let mut s = Scene::new(&model, o).unwrap();
    let dofs = s.trace_dofs().to_vec();
    let mut f = whirl::frame(&model, &dofs, TAU * 25.0, 0, 16);
    let d0 = model.support_dof(0);
    f.q[d0] = 20e-6;
    f.q[d0 + 1] = -10e-6;
    s.push(&f);
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    let posts = d
        .bodies
        .iter()
        .filter(|b| b.axis == [0.0, 1.0, 0.0])
        .count();
    assert_eq!(posts, 2, "one post per support");
    let b1 = &model.bearings[0];
    let z = model.rotors[0].node_z[b1.inner.node];
    let (want_y, want_z) = (1000.0 * -10e-6, -1000.0 * 20e-6);
    let at_support: Vec<_> = d
        .bodies
        .iter()
        .filter(|b| {
            b.axis == [1.0, 0.0, 0.0]
                && (b.center[0] as f64 - z).abs() < 1e-6
                && (b.center[1] as f64 - want_y).abs() < 1e-6
                && (b.center[2] as f64 - want_z).abs() < 1e-6
        })
        .collect();
    assert_eq!(
        at_support.len(),
        2,
        "the outer race and its housing, moved with the support"
    );
    let (race, housing) = (at_support[0], at_support[1]);
    assert!(
        housing.inner_radius >= race.outer_radius - 1e-6,
        "the housing is around the race"
    );
    // The other support did not move: its housing is on the axis.
    let b2 = &model.bearings[1];
    let z2 = model.rotors[0].node_z[b2.inner.node];
    assert!(
        d.bodies
            .iter()
            .any(|b| (b.center[0] as f64 - z2).abs() < 1e-6
                && b.center[1] == 0.0
                && b.center[2] == 0.0)
    );
    assert!(d.labels.iter().any(|l| l.text == "bearing 1 on pedestal 1"));
}

/// The mode-shape ghost passes through the nodes at the mode's normalised shape (as `modes
/// --shapes` gives it), turning at its natural frequency, drawn at the size the automatic
/// exaggeration gives a deflection.
#[test]
fn the_mode_ghost_is_the_normalised_mode_shape() {
    use rotorscope::analysis::modes::modes;
    use rotorscope::solver::assembly::{AssemblyOptions, System};
    let (model, mut s) = scene(false, Some(1000.0));
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let w = 1530.0 * TAU / 60.0;
    let ms = modes(&model, &sys, &model.rotor_speeds(w), Some(4)).unwrap();
    let m = &ms[1];
    s.set_ghost(Some(rotorscope::scene::mode_ghost(&model, m, 2)));
    feed(&model, &mut s, 25.0, 0.05);
    let mut d = Drawing::default();
    s.drawing(&mut d, &[]);
    assert_eq!(d.ghosts.len(), model.rotors.len());
    assert!(d.overlay.iter().any(|l| l.starts_with("ghost: mode 2, ")));
    let (z0, z1) = model.axial_span();
    let scale = 0.05 * (z1 - z0); // TARGET_DEFLECTION of the length, world m per unit shape
    let phase = nalgebra::Complex::from_polar(1.0, TAU * m.freq_hz * s.time());
    for (ri, r) in model.rotors.iter().enumerate() {
        // The tube's point at each node: 6 per beam element, 1 per joint.
        let mut at = 0;
        for (i, z) in r.node_z.iter().enumerate() {
            let p = d.ghosts[ri].points[at];
            let dof = (r.first_node + i) * 4;
            let (x, y) = ((m.shape[dof] * phase).re, (m.shape[dof + 1] * phase).re);
            assert!((p[0] as f64 - z).abs() < 1e-6);
            assert!((p[1] as f64 - scale * y).abs() < 1e-5 * scale, "{ri}:{i} y");
            assert!((p[2] as f64 + scale * x).abs() < 1e-5 * scale, "{ri}:{i} x");
            if let Some(seg) = r.segments.get(i) {
                at += match seg {
                    rotorscope::model::Segment::Beam(_) => 6,
                    rotorscope::model::Segment::Joint { .. } => 1,
                };
            }
        }
    }
    // Without a chosen mode and away from a crossing: no ghost.
    s.set_ghost(None);
    s.drawing(&mut d, &[]);
    assert!(d.ghosts.is_empty());
}

//! The linear model against answers that do not come from this code: beam theory, analytical
//! natural frequencies, the Jeffcott rotor, gyroscopic whirl, and the dual-rotor coupling.

use nalgebra::{DMatrix, DVector};
use rotorscope::analysis::modes::{Whirl, modes};
use rotorscope::model::Model;
use rotorscope::model::scenario::parse;
use rotorscope::rpm_to_rad_s;
use rotorscope::solver::assembly::{AssemblyOptions, System, undamped_frequencies};

const E: f64 = 211e9;
const G: f64 = 81.2e9;
const RHO: f64 = 7810.0;

fn shaft(n_el: usize, length: f64, od: f64, extra: &str) -> Model {
    let src = format!(
        r#"
name = "test"
[[rotor]]
name = "s"
material = {{ E = {E}, G = {G}, rho = {RHO} }}
[[rotor.element]]
length = {l}
outer_diameter = {od}
repeat = {n_el}
{extra}
"#,
        l = length / n_el as f64
    );
    parse("test.toml", &src).expect("test scenario")
}

fn section(od: f64) -> (f64, f64, f64) {
    let a = std::f64::consts::PI * od * od / 4.0;
    let i = std::f64::consts::PI * od.powi(4) / 64.0;
    let nu = E / (2.0 * G) - 1.0;
    let kappa = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu);
    (a, i, kappa)
}

/// Solves K q = f with the listed DOF held at zero.
fn static_solve(k: &DMatrix<f64>, f: &DVector<f64>, fixed: &[usize]) -> DVector<f64> {
    let free: Vec<usize> = (0..k.nrows()).filter(|i| !fixed.contains(i)).collect();
    let kr = DMatrix::from_fn(free.len(), free.len(), |i, j| k[(free[i], free[j])]);
    let fr = DVector::from_fn(free.len(), |i, _| f[free[i]]);
    let q = kr.lu().solve(&fr).expect("nonsingular");
    let mut out = DVector::zeros(k.nrows());
    for (i, &d) in free.iter().enumerate() {
        out[d] = q[i];
    }
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn cantilever_tip_load_both_planes_with_shear() {
    let (l, od, p) = (0.6, 0.05, 1000.0);
    let n = 4;
    let model = shaft(n, l, od, "");
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let k = DMatrix::from(&sys.k);
    let (a, i, kappa) = section(od);
    let tip = 4 * n;
    for (plane, load_dof, rot_dof, sign) in [("x-z", 0, 3, 1.0), ("y-z", 1, 2, -1.0)] {
        let mut f = DVector::zeros(k.nrows());
        f[tip + load_dof] = p;
        let q = static_solve(&k, &f, &[0, 1, 2, 3]);
        let bending = p * l.powi(3) / (3.0 * E * i);
        let shear = p * l / (kappa * G * a);
        assert!(
            rel(q[tip + load_dof], bending + shear) < 1e-9,
            "{plane}: tip deflection {} vs {}",
            q[tip + load_dof],
            bending + shear
        );
        // Section rotation at the tip: +PL²/2EI about y for an x load (dx/dz = β), and
        // −PL²/2EI about x for a y load (dy/dz = −α).
        let slope = sign * p * l * l / (2.0 * E * i);
        assert!(rel(q[tip + rot_dof], slope) < 1e-9, "{plane}: tip rotation");
    }
}

#[test]
fn simply_supported_mid_load_euler_bernoulli_limit() {
    // A slender shaft (L/D = 100): shear adds PL/(4κGA) to PL³/(48EI); both are checked.
    let (l, od, p) = (2.0, 0.02, 50.0);
    let n = 8;
    let model = shaft(n, l, od, "");
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let k = DMatrix::from(&sys.k);
    let (a, i, kappa) = section(od);
    let mid = 4 * (n / 2);
    let mut f = DVector::zeros(k.nrows());
    f[mid] = p;
    f[mid + 1] = p;
    let q = static_solve(&k, &f, &[0, 1, 4 * n, 4 * n + 1]);
    let eb = p * l.powi(3) / (48.0 * E * i);
    let timo = eb + p * l / (4.0 * kappa * G * a);
    assert!(rel(q[mid], timo) < 1e-9, "x: {} vs {}", q[mid], timo);
    assert!(rel(q[mid + 1], timo) < 1e-9, "y");
    assert!(
        rel(q[mid], eb) < 2e-3,
        "slender shaft is near Euler–Bernoulli"
    );
    // End slopes ±PL²/16EI: β at the left end, α = −dy/dz.
    let slope = p * l * l / (16.0 * E * i);
    assert!(rel(q[3], slope) < 1e-9);
    assert!(rel(q[2], -slope) < 1e-9);
    assert!(rel(q[4 * n + 3], -slope) < 1e-9);
}

/// Lowest root of the Timoshenko simply-supported frequency equation for wavenumber k:
/// (ρ²I/κG) ω⁴ − (ρA + ρI k² (1 + E/κG)) ω² + EI k⁴ = 0.
fn timoshenko_pinned(k: f64, od: f64) -> f64 {
    let (a, i, kappa) = section(od);
    let qa = RHO * RHO * i / (kappa * G);
    let qb = -(RHO * a + RHO * i * k * k * (1.0 + E / (kappa * G)));
    let qc = E * i * k.powi(4);
    let w2 = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    w2.sqrt()
}

fn pinned_frequencies(n: usize, l: f64, od: f64) -> Vec<f64> {
    let model = shaft(n, l, od, "");
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let (m, k, _) = sys.dense();
    // Pin x and y at both ends by removing those DOF.
    let fixed = [0, 1, 4 * n, 4 * n + 1];
    let free: Vec<usize> = (0..m.nrows()).filter(|i| !fixed.contains(i)).collect();
    let pick =
        |a: &DMatrix<f64>| DMatrix::from_fn(free.len(), free.len(), |i, j| a[(free[i], free[j])]);
    let mut w = undamped_frequencies(&pick(&m), &pick(&k)).unwrap();
    w.dedup_by(|a, b| rel(*a, *b) < 1e-8);
    w
}

#[test]
fn pinned_pinned_frequencies_converge_to_timoshenko_and_euler_bernoulli() {
    // The first three modes against the exact Timoshenko roots: the error falls at least as
    // h² as the mesh is halved (measured: ×4.1 to ×4.5 per halving), and 64 elements are within
    // 5e-5; the Euler–Bernoulli value (nπ/L)²√(EI/ρA) lies above, within the shear and
    // rotary-inertia correction.
    let (l, od) = (1.0, 0.05);
    let (a, i, _) = section(od);
    let errors = |n: usize| -> Vec<f64> {
        let w = pinned_frequencies(n, l, od);
        (1..=3)
            .map(|m| {
                rel(
                    w[m - 1],
                    timoshenko_pinned(m as f64 * std::f64::consts::PI / l, od),
                )
            })
            .collect()
    };
    let mut last = errors(8);
    for n in [16, 32, 64] {
        let e = errors(n);
        for m in 0..3 {
            assert!(
                e[m] * 3.9 < last[m],
                "mode {}: {} then {} at {n} elements",
                m + 1,
                last[m],
                e[m]
            );
        }
        last = e;
    }
    assert!(last.iter().all(|&e| e < 5e-5), "64 elements: {last:?}");
    let w = pinned_frequencies(64, l, od);
    for nmode in 1..=3 {
        let k = nmode as f64 * std::f64::consts::PI / l;
        let eb = k * k * (E * i / (RHO * a)).sqrt();
        let r = od / 4.0 / l; // radius of gyration / length
        assert!(w[nmode - 1] < eb && rel(w[nmode - 1], eb) < 10.0 * (k * l * r).powi(2));
    }
}

#[test]
fn free_free_frequencies_match_euler_bernoulli() {
    // A slender free–free shaft: βL = 4.730041, 7.853205.
    let (l, od) = (2.0, 0.02);
    let model = shaft(20, l, od, "");
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let (m, k, _) = sys.dense();
    let mut w = undamped_frequencies(&m, &k).unwrap();
    w.retain(|&x| x > 1.0);
    w.dedup_by(|a, b| rel(*a, *b) < 1e-8);
    let (a, i, _) = section(od);
    for (bl, got) in [4.730041_f64, 7.853205].iter().zip(&w) {
        let eb = (bl / l).powi(2) * (E * i / (RHO * a)).sqrt();
        assert!(rel(*got, eb) < 2e-3, "{got} vs {eb}");
    }
}

#[test]
fn jeffcott_rotor_critical_speed() {
    // A shaft 5e4 times lighter than the disk, central disk with no rotary inertia, linear bearings: ω = √(k/m)
    // with the shaft (bending and shear) and both bearings in series.
    let (l, od, mass, kb): (f64, f64, f64, f64) = (0.8, 0.02, 12.0, 2e6);
    let src = format!(
        r#"
name = "jeffcott"
[[rotor]]
name = "s"
material = {{ E = {E}, G = {G}, rho = 1.0 }}
[[rotor.element]]
length = {h}
outer_diameter = {od}
repeat = 2
[[rotor.disk]]
name = "disk"
node = 2
mass = {mass}
jd = 0.0
jp = 0.0
[[bearing]]
name = "a"
kind = "linear"
rotor = "s"
node = 1
kxx = {kb}
kyy = {kb}
[[bearing]]
name = "b"
kind = "linear"
rotor = "s"
node = 3
kxx = {kb}
kyy = {kb}
"#,
        h = l / 2.0
    );
    let model = parse("jeffcott.toml", &src).unwrap();
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let (a, i, kappa) = section(od);
    let flex = l.powi(3) / (48.0 * E * i) + l / (4.0 * kappa * G * a) + 1.0 / (2.0 * kb);
    let expected = (1.0 / (flex * mass)).sqrt();
    for rpm in [0.0, 3000.0] {
        let ms = modes(&model, &sys, &[rpm_to_rad_s(rpm)], Some(2)).unwrap();
        for m in &ms {
            assert!(
                rel(m.omega_d, expected) < 1e-4,
                "{} vs {expected}",
                m.omega_d
            );
        }
    }
}

#[test]
fn gyroscopic_forward_whirl_rises_and_backward_falls() {
    // An overhung disk: strong gyroscopic coupling.
    let extra = r#"
[[rotor.disk]]
name = "disk"
node = 5
mass = 20.0
jd = 0.2
jp = 0.4
[[bearing]]
name = "a"
kind = "linear"
rotor = "s"
node = 1
kxx = 1e7
kyy = 1e7
[[bearing]]
name = "b"
kind = "linear"
rotor = "s"
node = 3
kxx = 1e7
kyy = 1e7
"#;
    let model = shaft(4, 1.0, 0.05, extra);
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let at = |rpm: f64| modes(&model, &sys, &[rpm_to_rad_s(rpm)], Some(2)).unwrap();
    let rest = at(0.0);
    let mut prev = (rest[0].omega_d, rest[1].omega_d);
    for rpm in [1000.0, 2000.0, 4000.0] {
        let ms = at(rpm);
        let bw = ms
            .iter()
            .find(|m| m.whirl == Whirl::Backward)
            .expect("a backward mode");
        let fw = ms
            .iter()
            .find(|m| m.whirl == Whirl::Forward)
            .expect("a forward mode");
        assert!(bw.omega_d < fw.omega_d);
        assert!(bw.forward_share < 0.05 && fw.forward_share > 0.95);
        assert!(bw.omega_d < prev.0 && fw.omega_d > prev.1, "at {rpm} rpm");
        prev = (bw.omega_d, fw.omega_d);
    }
}

fn two_rotors(intershaft: &str, ratio: f64) -> String {
    format!(
        r#"
name = "two"
[[rotor]]
name = "A"
material = {{ E = 2.1e11, nu = 0.3, rho = 7800.0 }}
[[rotor.element]]
length = 0.1
outer_diameter = 0.03
repeat = 10
[[rotor.disk]]
name = "a1"
node = 4
mass = 6.0
jd = 0.03
jp = 0.06
[[rotor]]
name = "B"
speed_ratio = {ratio}
z_start = 0.2
material = {{ E = 2.1e11, nu = 0.3, rho = 7800.0 }}
[[rotor.element]]
length = 0.1
outer_diameter = 0.06
inner_diameter = 0.04
repeat = 6
[[rotor.disk]]
name = "b1"
node = 3
mass = 4.0
jd = 0.02
jp = 0.04
[[bearing]]
name = "A1"
kind = "linear"
rotor = "A"
node = 1
kxx = 5e7
kyy = 4e7
[[bearing]]
name = "A2"
kind = "linear"
rotor = "A"
node = 11
kxx = 5e7
kyy = 5e7
[[bearing]]
name = "B1"
kind = "linear"
rotor = "B"
node = 1
kxx = 3e7
kyy = 3e7
[[bearing]]
name = "B2"
kind = "linear"
rotor = "B"
node = 7
kxx = 3e7
kyy = 2e7
{intershaft}
"#
    )
}

fn single(src: &str, keep: &str) -> Model {
    // The same file with only one rotor and its own bearings.
    let mut model = parse("two.toml", src).unwrap();
    let ri = model.rotor_index(keep).unwrap();
    let mut r = model.rotors.remove(ri);
    r.first_node = 0;
    model.bearings.retain(|b| b.inner.rotor == ri);
    for b in &mut model.bearings {
        b.inner.rotor = 0;
        b.inner.index = b.inner.node;
    }
    model.rotors = vec![r];
    model
}

#[test]
fn uncoupled_rotors_have_their_own_modes_at_their_own_speeds() {
    let src = two_rotors("", -1.3);
    let coupled = parse("two.toml", &src).unwrap();
    let sys = System::assemble(&coupled, AssemblyOptions::LINEAR).unwrap();
    let w = rpm_to_rad_s(5000.0);
    let mut both: Vec<f64> = modes(&coupled, &sys, &coupled.rotor_speeds(w), Some(12))
        .unwrap()
        .iter()
        .map(|m| m.omega_d)
        .collect();
    let mut own = Vec::new();
    for name in ["A", "B"] {
        let m = single(&src, name);
        let s = System::assemble(&m, AssemblyOptions::LINEAR).unwrap();
        own.extend(
            modes(&m, &s, &m.rotor_speeds(w), Some(12))
                .unwrap()
                .iter()
                .map(|m| m.omega_d),
        );
    }
    own.sort_by(f64::total_cmp);
    own.truncate(12);
    both.truncate(12);
    for (a, b) in both.iter().zip(&own) {
        assert!(rel(*a, *b) < 1e-8, "{both:?} vs {own:?}");
    }
}

#[test]
fn stiff_intershaft_bearings_approach_a_merged_rotor() {
    // A solid 30 mm shaft inside a 50/30 mm tube over the same nodes, tied at every node by
    // linear intershaft bearings: as they stiffen, the first frequency approaches that of one
    // solid 50 mm shaft (section properties of the two add up exactly to it).
    let build = |k: f64| {
        let mut inter = String::new();
        for n in 1..=9 {
            inter.push_str(&format!(
                "[[bearing]]\nname = \"i{n}\"\nkind = \"linear\"\nrotor = \"A\"\nnode = {n}\nouter_rotor = \"B\"\nouter_node = {n}\nkxx = {k}\nkyy = {k}\n"
            ));
        }
        format!(
            r#"
name = "nested"
[[rotor]]
name = "A"
material = {{ E = 2.1e11, nu = 0.3, rho = 7800.0 }}
[[rotor.element]]
length = 0.125
outer_diameter = 0.03
repeat = 8
[[rotor]]
name = "B"
material = {{ E = 2.1e11, nu = 0.3, rho = 7800.0 }}
[[rotor.element]]
length = 0.125
outer_diameter = 0.05
inner_diameter = 0.03
repeat = 8
[[bearing]]
name = "g1"
kind = "linear"
rotor = "B"
node = 1
kxx = 1e12
kyy = 1e12
[[bearing]]
name = "g2"
kind = "linear"
rotor = "B"
node = 9
kxx = 1e12
kyy = 1e12
{inter}"#
        )
    };
    let merged = parse(
        "merged.toml",
        r#"
name = "merged"
[[rotor]]
name = "M"
material = { E = 2.1e11, nu = 0.3, rho = 7800.0 }
[[rotor.element]]
length = 0.125
outer_diameter = 0.05
repeat = 8
[[bearing]]
name = "g1"
kind = "linear"
rotor = "M"
node = 1
kxx = 1e12
kyy = 1e12
[[bearing]]
name = "g2"
kind = "linear"
rotor = "M"
node = 9
kxx = 1e12
kyy = 1e12
"#,
    )
    .unwrap();
    let first = |m: &Model| {
        let s = System::assemble(m, AssemblyOptions::LINEAR).unwrap();
        modes(m, &s, &m.rotor_speeds(0.0), Some(1)).unwrap()[0].omega_d
    };
    let target = first(&merged);
    let soft = rel(first(&parse("n.toml", &build(1e6)).unwrap()), target);
    let stiff = rel(first(&parse("n.toml", &build(1e11)).unwrap()), target);
    assert!(
        stiff < soft,
        "stiffer coupling must come closer: {stiff} vs {soft}"
    );
    assert!(
        stiff < 5e-3,
        "stiff coupling within 0.5% of the merged rotor: {stiff}"
    );
}

#[test]
fn a_refined_mesh_keeps_the_parts_in_place_and_converges() {
    use rotorscope::analysis::modes::modes;
    use rotorscope::solver::assembly::{AssemblyOptions, System};
    let base = rotorscope::model::presets::load("paper-study", &[]).unwrap();
    let freqs = |m: &rotorscope::model::Model| -> Vec<f64> {
        let sys = System::assemble(m, AssemblyOptions::LINEAR).unwrap();
        modes(m, &sys, &[0.0], Some(4)).unwrap()[..4]
            .iter()
            .map(|x| x.freq_hz)
            .collect()
    };
    let r2 = base.refined(2);
    let r4 = base.refined(4);
    // Nodes: every beam split, the joint kept.
    for (a, b) in base.rotors.iter().zip(&r2.rotors) {
        let beams = a.segments.len() - a.joints().count();
        assert_eq!(b.segments.len(), 2 * beams + a.joints().count());
        // Disks where they were.
        for (da, db) in a.disks.iter().zip(&b.disks) {
            assert!(
                (a.node_z[da.node] - b.node_z[db.node]).abs() < 1e-12,
                "{}",
                da.name
            );
        }
    }
    for (ba, bb) in base.bearings.iter().zip(&r2.bearings) {
        let z = |m: &rotorscope::model::Model, n: rotorscope::model::GlobalNode| {
            m.rotors[n.rotor].node_z[n.node]
        };
        assert!(
            (z(&base, ba.inner) - z(&r2, bb.inner)).abs() < 1e-12,
            "{}",
            ba.name
        );
        assert_eq!(
            bb.inner.index,
            r2.rotors[bb.inner.rotor].first_node + bb.inner.node
        );
    }
    assert_eq!(
        r2.n_nodes(),
        r2.rotors.iter().map(|r| r.n_nodes()).sum::<usize>()
    );
    // The natural frequencies converge: the ×2 mesh is nearer the ×4 one than the original.
    let (f1, f2, f4) = (freqs(&base), freqs(&r2), freqs(&r4));
    for i in 0..4 {
        assert!(
            (f2[i] - f4[i]).abs() <= (f1[i] - f4[i]).abs() + 1e-9,
            "mode {i}: {f1:?} {f2:?} {f4:?}"
        );
        assert!(
            (f1[i] - f4[i]).abs() < 0.01 * f4[i],
            "mode {i}: {} vs {}",
            f1[i],
            f4[i]
        );
    }
}

/// The rotor share of a mode is its kinetic energy on each rotor (mass-weighted, tilts
/// included), not its summed squared translations: checked against `Re(q_rᴴ M_r q_r)` from the
/// assembled mass matrix, and the dominant rotor is the one with more energy.
#[test]
fn a_modes_rotor_share_is_its_kinetic_energy() {
    use rotorscope::analysis::modes::modes;
    use rotorscope::solver::assembly::{AssemblyOptions, System};
    let model = rotorscope::model::presets::load("paper-study", &[]).unwrap();
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let (m, _, _) = sys.dense();
    let found = modes(&model, &sys, &[0.0, 0.0], Some(6)).unwrap();
    for md in &found {
        // The share from the shape and the mass matrix, directly.
        let q = &md.shape;
        let energy = |ri: usize| {
            let r = &model.rotors[ri];
            let (o, len) = (r.first_node * 4, r.n_nodes() * 4);
            let mut t = 0.0;
            for a in o..o + len {
                for b in o..o + len {
                    t += m[(a, b)] * (q[a].conj() * q[b]).re;
                }
            }
            t
        };
        let (e0, e1) = (energy(0), energy(1));
        assert!((md.rotor_share[0] - e0 / (e0 + e1)).abs() < 1e-12);
        assert!((md.rotor_share.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(md.dominant_rotor, usize::from(e1 > e0));
    }
}

/// A sleeve on a beam element adds exactly its mass and its diametral inertia (a rigid
/// translation and a rigid tilt of the assembled mass matrix), no stiffness unless asked,
/// and with `stiffness = true` exactly the stiffness of its own section.
#[test]
fn a_sleeve_adds_its_mass_and_inertia_and_stiffness_only_when_asked() {
    use rotorscope::model::scenario::parse;
    use rotorscope::solver::assembly::{AssemblyOptions, System};
    let base = r#"name = "s"
[[rotor]]
name = "A"
material = { E = 2.1e11, nu = 0.3, rho = 7800.0 }

[[rotor.element]]
length = 0.2
outer_diameter = 0.04
repeat = 2

[[rotor.element]]
length = 0.3
outer_diameter = 0.04
SLEEVE

[[rotor.element]]
length = 0.2
outer_diameter = 0.04

[[bearing]]
name = "b1"
kind = "linear"
rotor = "A"
node = 1
kxx = 1e7
kyy = 1e7

[[bearing]]
name = "b2"
kind = "linear"
rotor = "A"
node = 5
kxx = 1e7
kyy = 1e7
"#;
    let dense = |src: &str| {
        let m = parse("s.toml", src).unwrap();
        let sys = System::assemble(&m, AssemblyOptions::LINEAR).unwrap();
        sys.dense()
    };
    let (m0, k0, _) = dense(&base.replace("SLEEVE", ""));
    let (m1, k1, _) = dense(&base.replace(
        "SLEEVE",
        "sleeve = { outer_diameter = 0.08, inner_diameter = 0.04 }",
    ));
    let (m2, k2, _) = dense(&base.replace(
        "SLEEVE",
        "sleeve = { outer_diameter = 0.08, inner_diameter = 0.04, stiffness = true }",
    ));
    let (ro, ri, l, rho) = (0.04_f64, 0.02_f64, 0.3_f64, 7800.0);
    let mass = rho * std::f64::consts::PI * (ro * ro - ri * ri) * l;
    // Diametral inertia about its own centre: m(3(R² + r²) + L²)/12.
    let jd = mass * (3.0 * (ro * ro + ri * ri) + l * l) / 12.0;
    let n = m0.nrows();
    let z = [0.0, 0.2, 0.4, 0.7, 0.9];
    let zc = 0.55;
    // Rigid translation in x, and a rigid tilt about the sleeve's centre (x = (z − zc)·β,
    // slope β at every node).
    let mut tx = nalgebra::DVector::zeros(n);
    let mut tilt = nalgebra::DVector::zeros(n);
    for (i, zi) in z.iter().enumerate() {
        tx[4 * i] = 1.0;
        tilt[4 * i] = zi - zc;
        tilt[4 * i + 3] = 1.0;
    }
    let quad =
        |m: &nalgebra::DMatrix<f64>, v: &nalgebra::DVector<f64>| (v.transpose() * m * v)[(0, 0)];
    let dm = quad(&m1, &tx) - quad(&m0, &tx);
    assert!((dm - mass).abs() < 1e-12 * mass, "{dm} vs {mass}");
    let dj = quad(&m1, &tilt) - quad(&m0, &tilt);
    assert!((dj - jd).abs() < 1e-9 * jd, "{dj} vs {jd}");
    assert_eq!(k1, k0, "a mass-only sleeve adds no stiffness");
    assert_eq!(m2, m1);
    // With stiffness: K grows by exactly the stiffness of an element of the sleeve's own
    // section, on the sleeved element's node pair (nodes 3 and 4: DOF 8..16) and nowhere else.
    let sleeve = rotorscope::model::elements::ShaftElement {
        length: l,
        outer_diameter: 0.08,
        inner_diameter: 0.04,
        material: parse("s.toml", &base.replace("SLEEVE", "")).unwrap().rotors[0].material,
        shear: true,
        rotary_inertia: true,
        taper: None,
    }
    .stiffness();
    let dk = &k2 - &k0;
    for a in 0..n {
        for b in 0..n {
            let want = if (8..16).contains(&a) && (8..16).contains(&b) {
                sleeve[(a - 8, b - 8)]
            } else {
                0.0
            };
            assert!(
                (dk[(a, b)] - want).abs() <= 1e-6 * k0[(8, 8)].abs(),
                "K[{a},{b}] grew by {} instead of {want}",
                dk[(a, b)]
            );
        }
    }
}

/// A conical shaft converges to finely stepped cylinders: the natural frequencies of cone
/// meshes approach those of 200 cylinder steps (each at its step's mid diameter), from above
/// as a Ritz model does, and 64 cones agree with them to 1.5e-4. (Measured: the first
/// frequency is 400.21, 399.74, 399.56, 399.41, 399.33 rad/s for 4 to 64 cones, and 398.39,
/// 399.27, 399.30 rad/s for 10, 50, 200 steps; a cone element is exact only for a uniform
/// section, so it converges more slowly than the cylinders do.)
#[test]
fn a_cone_converges_to_finely_stepped_cylinders() {
    use rotorscope::analysis::modes::undamped_frequencies;
    use rotorscope::model::scenario::parse;
    use rotorscope::solver::assembly::{AssemblyOptions, System};
    let (d0, d1, len) = (0.06_f64, 0.03_f64, 1.0_f64);
    let scenario = |elements: String, last_node: usize| {
        format!(
            "name = \"taper\"\n[[rotor]]\nname = \"A\"\nmaterial = {{ E = 2.1e11, nu = 0.3, rho = 7800.0 }}\n{elements}\n\
             [[rotor.disk]]\nname = \"d\"\nnode = {mid}\nmass = 5.0\njd = 0.02\njp = 0.04\n\n\
             [[bearing]]\nname = \"b1\"\nkind = \"linear\"\nrotor = \"A\"\nnode = 1\nkxx = 1e8\nkyy = 1e8\n\n\
             [[bearing]]\nname = \"b2\"\nkind = \"linear\"\nrotor = \"A\"\nnode = {last_node}\nkxx = 1e8\nkyy = 1e8\n",
            mid = last_node.div_ceil(2)
        )
    };
    let frequencies = |src: String| {
        let m = parse("taper.toml", &src).unwrap();
        let sys = System::assemble(&m, AssemblyOptions::LINEAR).unwrap();
        undamped_frequencies(&sys).unwrap()[..4].to_vec()
    };
    let cones = |n: usize| {
        let mut e = String::new();
        for i in 0..n {
            let (a, b) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
            e.push_str(&format!(
                "\n[[rotor.element]]\nlength = {}\nouter_diameter = {}\nouter_diameter_right = {}\n",
                len / n as f64,
                d0 + a * (d1 - d0),
                d0 + b * (d1 - d0)
            ));
        }
        frequencies(scenario(e, n + 1))
    };
    let steps = |n: usize| {
        let mut e = String::new();
        for i in 0..n {
            let mid = (i as f64 + 0.5) / n as f64;
            e.push_str(&format!(
                "\n[[rotor.element]]\nlength = {}\nouter_diameter = {}\n",
                len / n as f64,
                d0 + mid * (d1 - d0)
            ));
        }
        frequencies(scenario(e, n + 1))
    };
    let fine = steps(200);
    let meshes: Vec<Vec<f64>> = [16, 32, 64].iter().map(|&n| cones(n)).collect();
    for k in 0..4 {
        let err: Vec<f64> = meshes.iter().map(|c| (c[k] - fine[k]) / fine[k]).collect();
        assert!(
            err[0] > err[1] && err[1] > err[2] && err[2] > 0.0,
            "mode {}: {err:?}",
            k + 1
        );
        assert!(
            err[2] < 1.5e-4,
            "mode {}: 64 cones off by {:e}",
            k + 1,
            err[2]
        );
    }
}

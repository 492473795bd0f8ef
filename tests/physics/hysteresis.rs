//! Up- and down-sweeps of a hardening resonance: a Jeffcott rotor whose disk meets a ring of
//! Hertz contacts past a 50 µm clearance. The up-sweep rides the upper branch past the
//! linear critical speed and drops at its end; the down-sweep stays on the lower branch and
//! jumps up at a lower speed; between the two jumps there are two stable responses.

use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use rotorscope::analysis::sweep::{
    HYSTERESIS_SHARE, SpeedPoint, SweepSpec, hysteresis_bands, run_sweep,
};
use rotorscope::model::scenario::parse;

const DUFFING: &str = r#"name = "duffing"
[[rotor]]
name = "R"
material = { E = 2.1e11, nu = 0.3, rho = 1e-6 }
damping = { alpha = 6.0, beta = 0.0 }

[[rotor.element]]
length = 0.1
outer_diameter = 0.02
repeat = 6

[[rotor.disk]]
name = "disk"
node = 4
mass = 10.0
jd = 0.05
jp = 0.1
eccentricity = 2e-5

[[bearing]]
name = "b1"
kind = "linear"
rotor = "R"
node = 1
kxx = 1e9
kyy = 1e9

[[bearing]]
name = "b2"
kind = "linear"
rotor = "R"
node = 7
kxx = 1e9
kyy = 1e9

[[bearing]]
name = "snubber"
kind = "hertz"
rotor = "R"
node = 4
n_balls = 12
outer_race_radius = 0.03
inner_race_radius = 0.02
kc = 3e6
clearance = 5e-5

[integrator]
dt = 1e-4
"#;

fn sweep(model: &rotorscope::model::Model, speeds: Vec<f64>) -> Vec<SpeedPoint> {
    let spec = SweepSpec {
        speeds_rpm: speeds,
        settle_s: 1.0,
        first_settle_s: 2.0,
        record_s: 0.5,
        continuation: true,
        output: model.node(0, 3),
        fmax_hz: 200.0,
        chunks: 1,
    };
    let pts = Mutex::new(Vec::new());
    run_sweep(model, &spec, &AtomicBool::new(false), &|p| {
        pts.lock().unwrap().push(p)
    });
    let mut v = pts.into_inner().unwrap();
    assert!(v.iter().all(|p| p.error.is_none()));
    v.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    v
}

/// The speed between the two consecutive points (speed order) where the amplitude changes
/// most: the jump.
fn jump(pts: &[SpeedPoint]) -> f64 {
    let k = (1..pts.len())
        .max_by(|&a, &b| {
            let d = |i: usize| (pts[i].half_pp - pts[i - 1].half_pp).abs();
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    0.5 * (pts[k].rpm + pts[k - 1].rpm)
}

#[test]
fn a_hardening_resonance_jumps_lower_on_the_way_down_and_the_band_lies_between() {
    let model = parse("duffing.toml", DUFFING).unwrap();
    let up_speeds: Vec<f64> = (0..=32).map(|i| 1800.0 + 25.0 * i as f64).collect();
    let mut down_speeds = up_speeds.clone();
    down_speeds.reverse();
    let up = sweep(&model, up_speeds);
    let down = sweep(&model, down_speeds);
    let (ju, jd) = (jump(&up), jump(&down));
    assert!(
        jd < ju - 100.0,
        "the down-sweep jumps at {jd} rpm, the up-sweep at {ju} rpm"
    );
    // On the upper branch the up-sweep is several times the down-sweep's lower branch.
    let mid = up.iter().position(|p| p.rpm >= 0.5 * (ju + jd)).unwrap();
    assert!(up[mid].half_pp > 3.0 * down[mid].half_pp);
    let bands = hysteresis_bands(&up, &down, HYSTERESIS_SHARE);
    assert_eq!(bands.len(), 1, "{bands:?}");
    let b = &bands[0];
    // The band lies strictly between the jumps: the speeds where a sweep jumps are not steady
    // (the motion is moving between branches over the window), so they are no evidence of two
    // stable responses, and the band's edges are the steady speeds inside them.
    assert!(
        b.from_rpm > jd && b.to_rpm < ju && b.from_rpm < b.to_rpm,
        "band {}–{} rpm, jumps at {jd} and {ju} rpm",
        b.from_rpm,
        b.to_rpm
    );
    for (p, k) in [(&down, jd), (&up, ju)] {
        let at = p
            .iter()
            .find(|q| (q.rpm - k).abs() < 12.5 + 1e-9 && !q.is_steady());
        assert!(
            at.is_some(),
            "no speed beside the jump at {k} rpm is marked not steady"
        );
    }
    // Outside the band, one response: up and down agree within the share wherever both are
    // steady.
    for (u, d) in up.iter().zip(&down) {
        if (u.rpm < b.from_rpm || u.rpm > b.to_rpm) && u.is_steady() && d.is_steady() {
            assert!(
                (u.half_pp - d.half_pp).abs() <= HYSTERESIS_SHARE * u.half_pp.max(d.half_pp),
                "{} rpm: up {:e}, down {:e}",
                u.rpm,
                u.half_pp,
                d.half_pp
            );
        }
    }
}

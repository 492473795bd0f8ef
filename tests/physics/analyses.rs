//! The analyses against known answers: a sweep finds a Jeffcott rotor's critical speed, the
//! Campbell diagram's crossings sit at the natural frequency, the paper-study sweep has its
//! first two resonances where the paper reports them, and the validation system beats at the
//! difference frequency.

use crate::common;
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use rotorscope::analysis::campbell::campbell;
use rotorscope::analysis::sweep::{SpeedPoint, SweepSpec, find_peaks, run_sweep};
use rotorscope::analysis::transient::{RunSpec, simulate};
use rotorscope::model::{Model, presets, scenario::parse};
use rotorscope::solver::assembly::{AssemblyOptions, System};

fn sweep(
    model: &Model,
    from: f64,
    to: f64,
    step: f64,
    settle: f64,
    record: f64,
) -> Vec<SpeedPoint> {
    let n = ((to - from) / step).round() as usize + 1;
    let output = model
        .first_joint()
        .map(|(r, n, _)| model.node(r, n))
        .unwrap_or_else(|| model.recorded_nodes()[0]);
    let spec = SweepSpec {
        speeds_rpm: (0..n).map(|i| from + step * i as f64).collect(),
        settle_s: settle,
        first_settle_s: 3.0,
        record_s: record,
        continuation: true,
        output,
        fmax_hz: 200.0,
        chunks: 1,
    };
    let out = Mutex::new(Vec::new());
    run_sweep(model, &spec, &AtomicBool::new(false), &|p| {
        out.lock().unwrap().push(p)
    });
    let mut v = out.into_inner().unwrap();
    v.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    v
}

fn jeffcott_critical_rpm() -> f64 {
    common::jeffcott_hz(12.0, 0.02) * 60.0
}

#[test]
fn a_sweep_finds_the_jeffcott_critical_speed() {
    let model = parse("jeffcott.toml", common::JEFFCOTT).unwrap();
    let crit = jeffcott_critical_rpm();
    // A light damping builds the resonance up slowly: settle long enough at each speed that the
    // sweep is quasi-static.
    let pts = sweep(&model, crit - 100.0, crit + 100.0, 4.0, 4.0, 1.0);
    assert!(
        pts.iter().all(|p| p.error.is_none()),
        "{:?}",
        pts.iter().find(|p| p.error.is_some())
    );
    let rpm: Vec<f64> = pts.iter().map(|p| p.rpm).collect();
    let amp: Vec<f64> = pts.iter().map(|p| p.half_pp).collect();
    let peaks = find_peaks(&rpm, &amp, 100.0, 2.0);
    assert_eq!(peaks.len(), 1, "{peaks:?}");
    assert!(
        (peaks[0].rpm - crit).abs() / crit < 0.01,
        "{} vs {crit}",
        peaks[0].rpm
    );
    // At resonance the response is the 1× circle: its amplitude equals the half peak-to-peak.
    let p = pts
        .iter()
        .max_by(|a, b| a.half_pp.total_cmp(&b.half_pp))
        .unwrap();
    assert!(
        (p.one_x[0] - p.half_pp).abs() < 0.05 * p.half_pp,
        "{} vs {}",
        p.one_x[0],
        p.half_pp
    );
}

/// One speed of `model` from rest, `settle` s before a `record` s window.
fn from_rest(model: &Model, rpm: f64, settle: f64, record: f64) -> SpeedPoint {
    let spec = SweepSpec {
        speeds_rpm: vec![rpm],
        settle_s: settle,
        first_settle_s: settle,
        record_s: record,
        continuation: false,
        output: model.recorded_nodes()[0],
        fmax_hz: 200.0,
        chunks: 1,
    };
    let out = Mutex::new(Vec::new());
    run_sweep(model, &spec, &AtomicBool::new(false), &|p| {
        out.lock().unwrap().push(p)
    });
    let p = out.into_inner().unwrap().remove(0);
    assert!(p.error.is_none(), "{:?}", p.error);
    p
}

#[test]
fn a_sweep_marks_a_resonance_still_building_up_and_not_a_settled_response() {
    let model = parse("jeffcott.toml", common::JEFFCOTT).unwrap();
    let crit = jeffcott_critical_rpm();
    // At the critical speed from rest, with no settling, the all but undamped rotor's
    // amplitude grows linearly, x = (e ω t / 2) sin ωt: over a 1 s window the first half's
    // half peak-to-peak is half the second half's (and the whole window's), a change of +0.5
    // (less up to 3/(4 f T) ≈ 0.04 where a half's last crest and trough fall before its end).
    let p = from_rest(&model, crit, 0.0, 1.0);
    let change = p.half_pp_change();
    assert!(
        (change - 0.5).abs() < 0.04,
        "change {change}, halves {:?}",
        p.half_pp_halves
    );
    assert!(!p.is_steady());
    // With 5% damping (α = 2ζω) and 3 s of settling (27 time constants 1/(ζω)) at half the
    // critical speed, the response is the forced circle: the halves agree to the sampling.
    let damped_text = common::JEFFCOTT.replace(
        "material = { E = 2.1e11, nu = 0.3, rho = 1.0 }",
        &format!(
            "material = {{ E = 2.1e11, nu = 0.3, rho = 1.0 }}\ndamping = {{ alpha = {}, beta = 0.0 }}",
            2.0 * 0.05 * std::f64::consts::TAU * crit / 60.0
        ),
    );
    assert_ne!(damped_text, common::JEFFCOTT);
    let damped = parse("jeffcott-damped.toml", &damped_text).unwrap();
    let p = from_rest(&damped, 0.5 * crit, 3.0, 1.0);
    assert!(
        p.half_pp_change().abs() < 1e-3,
        "change {}, halves {:?}",
        p.half_pp_change(),
        p.half_pp_halves
    );
    assert!(p.is_steady());
}

#[test]
fn campbell_crossings_sit_at_the_natural_frequency() {
    let model = parse("jeffcott.toml", common::JEFFCOTT).unwrap();
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let rpm: Vec<f64> = (0..=80).map(|i| 100.0 * i as f64).collect();
    let c = campbell(&model, &sys, &rpm, 2).unwrap();
    let crit = jeffcott_critical_rpm();
    let ones: Vec<_> = c
        .crossings
        .iter()
        .filter(|x| x.excitation == "1x s")
        .collect();
    assert_eq!(
        ones.len(),
        2,
        "both whirl directions of the degenerate mode"
    );
    for x in ones {
        assert!((x.rpm - crit).abs() / crit < 1e-3, "{} vs {crit}", x.rpm);
    }
    // Branches are tracked, not sorted: the Friswell rotor's forward branch rises.
    let f = presets::load("friswell-5-9-1", &[]).unwrap();
    let sys = System::assemble(&f, AssemblyOptions::LINEAR).unwrap();
    let rpm: Vec<f64> = (0..=40).map(|i| 100.0 * i as f64).collect();
    let c = campbell(&f, &sys, &rpm, 6).unwrap();
    let fw = c
        .branches
        .iter()
        .find(|b| b.whirl.last() == Some(&rotorscope::analysis::modes::Whirl::Forward))
        .unwrap();
    assert!(fw.freq_hz.windows(2).all(|w| w[1] >= w[0] - 1e-9));
    let last: Vec<f64> = c
        .branches
        .iter()
        .map(|b| *b.freq_hz.last().unwrap() * std::f64::consts::TAU)
        .collect();
    for want in [85.39, 87.80, 251.78, 294.71, 600.18] {
        assert!(
            last.iter().any(|w| (w - want).abs() / want < 1e-3),
            "{want} in {last:?}"
        );
    }
}

#[test]
fn paper_study_resonances_are_where_the_paper_reports_them() {
    let model = presets::load("paper-study", &[]).unwrap();
    let pts = sweep(&model, 1350.0, 2100.0, 10.0, 0.4, 0.5);
    assert!(pts.iter().all(|p| p.error.is_none()));
    let rpm: Vec<f64> = pts.iter().map(|p| p.rpm).collect();
    let amp: Vec<f64> = pts.iter().map(|p| p.half_pp).collect();
    let mut peaks = find_peaks(&rpm, &amp, 100.0, 1.5);
    peaks.sort_by(|a, b| b.amplitude_m.total_cmp(&a.amplitude_m));
    peaks.truncate(2);
    peaks.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    assert_eq!(peaks.len(), 2, "{peaks:?}");
    for (p, want) in peaks.iter().zip([1530.0, 1830.0]) {
        assert!(
            (p.rpm - want).abs() / want < 0.05,
            "peak at {} rpm, paper {want}",
            p.rpm
        );
    }
}

#[test]
fn the_validation_system_beats_at_the_difference_frequency() {
    let model = presets::load("paper-validation", &[]).unwrap();
    let rpm = model.rpm;
    // The start from rest rings a lightly damped mode (37.5 Hz, τ ≈ 0.85 s): record after 4 s.
    let spec = RunSpec {
        duration: 6.0,
        record_from: 4.0,
        ..RunSpec::constant(&model, rpm)
    };
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    assert!(err.is_none(), "{err:?}");
    let x = rec.column("LP:3_x_m").unwrap();
    let dt = model.integrator.dt;
    let w_h = rotorscope::rpm_to_rad_s(rpm);
    let w_l = model.rotors[0].speed_ratio * w_h;
    let f_beat = (w_h - w_l) / std::f64::consts::TAU;
    // Envelope: the largest |x| within each period of the mean speed.
    let period = (std::f64::consts::TAU / (0.5 * (w_h + w_l)) / dt).round() as usize;
    let env: Vec<f64> = x
        .chunks(period)
        .filter(|c| c.len() == period)
        .map(|c| c.iter().fold(0.0_f64, |m, v| m.max(v.abs())))
        .collect();
    let dte = period as f64 * dt;
    let s = rotorscope::analysis::spectrum::amplitude_spectrum(&env, dte);
    let (f, a) = s.peak_in(0.5 * f_beat, 2.0 * f_beat).unwrap();
    assert!(
        (f - f_beat).abs() <= s.resolution(),
        "beat {f} Hz, fH - fL = {f_beat} Hz"
    );
    let mean = env.iter().sum::<f64>() / env.len() as f64;
    assert!(
        a > 0.2 * mean,
        "the modulation is clear: {a} vs mean {mean}"
    );
}

/// A sweep's numbers depend on its continuation chunks and never on the threads that run them:
/// the same four-chunk sweep on pools of 1, 2 and 3 threads gives the same points to the bit
/// (a chunk is one integrator, run in order, whichever worker takes it), while one unbroken
/// sweep differs from it exactly from the second chunk's first speed on (settled from rest
/// there instead of continuing from the speed before).
#[test]
fn a_sweeps_results_depend_on_its_chunks_not_on_its_threads() {
    let model = presets::load("paper-study", &[]).unwrap();
    let (r, n, _) = model.first_joint().unwrap();
    let spec = |chunks| SweepSpec {
        speeds_rpm: (0..8).map(|i| 1400.0 + 20.0 * i as f64).collect(),
        settle_s: 0.02,
        first_settle_s: 0.1,
        record_s: 0.06,
        continuation: true,
        output: model.node(r, n),
        fmax_hz: 200.0,
        chunks,
    };
    let four = spec(4);
    assert_eq!(four.chunk_starts(), vec![1400.0, 1440.0, 1480.0, 1520.0]);
    let on = |spec: &SweepSpec, threads: usize| {
        let out = Mutex::new(Vec::new());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            run_sweep(&model, spec, &AtomicBool::new(false), &|p| {
                out.lock().unwrap().push(p)
            })
        });
        let mut v: Vec<SpeedPoint> = out.into_inner().unwrap();
        v.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
        assert_eq!(v.len(), 8);
        assert!(v.iter().all(|p| p.error.is_none() && p.half_pp > 0.0));
        v
    };
    let one_thread = on(&four, 1);
    assert_eq!(on(&four, 2), one_thread, "2 threads");
    assert_eq!(on(&four, 3), one_thread, "3 threads");
    // Starts from rest where the chunks begin, continued elsewhere.
    for p in &one_thread {
        let from_rest = p.start.as_ref().unwrap().state.is_none();
        assert_eq!(
            from_rest,
            four.chunk_starts().contains(&p.rpm),
            "{} rpm",
            p.rpm
        );
    }
    let unbroken = on(&spec(1), 2);
    assert_eq!(
        unbroken[..2],
        one_thread[..2],
        "the first chunk is the same sweep"
    );
    assert_ne!(
        unbroken[2].half_pp, one_thread[2].half_pp,
        "1440 rpm continues or starts"
    );
    assert_eq!(unbroken[0].start.as_ref().unwrap().settle_s, 0.1);
    assert_eq!(unbroken[2].start.as_ref().unwrap().settle_s, 0.02);
}

//! The time-step error estimate (`--check-dt`) and the step chosen for an accuracy target
//! (`--accuracy`), against known answers: the exact discrete steady state of a linear rotor,
//! and runs of the paper's model at a sixteenth of its step.

use std::sync::OnceLock;
use std::sync::atomic::AtomicBool;

use nalgebra::{Complex, DMatrix, DVector};
use rotorscope::analysis::accuracy::{
    ChannelKind, DtReport, Verdict, choose_dt, plan, run_into_checked,
};
use rotorscope::analysis::transient::{Record, RunSpec, simulate};
use rotorscope::model::presets;
use rotorscope::model::scenario::parse;
use rotorscope::model::{DOF_PER_NODE, Model};
use rotorscope::solver::assembly::{AssemblyOptions, System};
use rotorscope::solver::newmark::Integrator;

/// Runs `model` at constant `rpm` for `duration` s with the time-step check over the last
/// `window` s: the record and the check.
fn checked_run(
    model: &Model,
    rpm: f64,
    duration: f64,
    stride: usize,
    window: f64,
) -> (Record, DtReport) {
    let mut spec = RunSpec::constant(model, rpm);
    spec.duration = duration;
    spec.stride = stride;
    let p = plan(model, &spec.profile, duration, stride, window).unwrap();
    let mut integ = Integrator::new(model, spec.profile).unwrap();
    let mut record = Record::default();
    let never = AtomicBool::new(false);
    let checked = run_into_checked(
        &mut integ,
        model,
        &spec,
        &p,
        &never,
        &mut |_, _| {},
        &mut record,
    )
    .unwrap();
    assert!(checked.solver_error.is_none());
    (record, checked.report.unwrap().unwrap())
}

/// friswell-5-9-1 with mass-proportional damping (every mode decays at α/2 = 10/s, so 3 s
/// leave e⁻³⁰ of the start) and an unbalance on disk 2.
fn damped_linear_rotor() -> Model {
    let src = presets::find("friswell-5-9-1")
        .unwrap()
        .source
        .replace(
            "material = { E = 211e9, G = 81.2e9, rho = 7810.0 }",
            "material = { E = 211e9, G = 81.2e9, rho = 7810.0 }\ndamping = { alpha = 20.0, beta = 0.0 }",
        )
        .replace("jp = 0.805082", "jp = 0.805082\neccentricity = 1e-4\nphase_deg = 30.0");
    parse("damped.toml", &src).unwrap()
}

/// The steady response `X` (complex amplitudes, `q = Re(X e^{iΩt})`) of a linear model to its
/// unbalance at reference speed Ω (rad/s), with the time derivative taken at `s_freq`:
/// `(K − s² M + i s (C + Ω G)) X = F(Ω)`. With `s_freq = Ω` it is the exact response; with the
/// trapezoidal rule's warped frequency `(2/Δt) tan(ΩΔt/2)` it is Newmark's (average
/// acceleration) exact discrete steady state, whose period error is (ΩΔt)²/12.
fn unbalance_response(model: &Model, omega: f64, s_freq: f64) -> DVector<Complex<f64>> {
    let sys = System::assemble(model, AssemblyOptions::LINEAR).unwrap();
    let (m, k, c) = sys.dense();
    let speeds: Vec<f64> = model.rotors.iter().map(|r| r.speed_ratio * omega).collect();
    let g = sys.gyroscopic_dense(&speeds);
    let n = sys.n_dof;
    let i = Complex::new(0.0, 1.0);
    let a = DMatrix::from_fn(n, n, |r, col| {
        Complex::new(k[(r, col)] - s_freq * s_freq * m[(r, col)], 0.0)
            + i * s_freq * (c[(r, col)] + g[(r, col)])
    });
    let mut f = DVector::from_element(n, Complex::new(0.0, 0.0));
    for r in &model.rotors {
        for d in &r.disks {
            let w = r.speed_ratio * omega;
            let me = d.body.mass * d.eccentricity * w * w;
            let dof = (r.first_node + d.node) * DOF_PER_NODE;
            let e = Complex::from_polar(me, d.phase);
            f[dof] += e;
            f[dof + 1] += -i * e;
        }
    }
    a.lu().solve(&f).unwrap()
}

#[test]
fn on_a_linear_rotor_the_estimate_is_the_known_newmark_error() {
    assert_estimate_is_the_known_newmark_error(&damped_linear_rotor(), 4000.0);
}

/// The single-degree-of-freedom case: a Jeffcott rotor (a 12 kg disk on a shaft of 2.5e-4 kg)
/// with mass-proportional damping, `m ẍ + α m ẋ + k x = m e Ω² cos Ωt` in x and in y, run at
/// 0.9 of its natural frequency, where the period error moves the amplitude most.
#[test]
fn on_a_single_degree_of_freedom_oscillator_the_estimate_is_the_known_newmark_error() {
    let src = crate::common::JEFFCOTT.replace(
        "material = { E = 2.1e11, nu = 0.3, rho = 1.0 }",
        "material = { E = 2.1e11, nu = 0.3, rho = 1.0 }\ndamping = { alpha = 20.0, beta = 0.0 }",
    );
    let model = parse("jeffcott.toml", &src).unwrap();
    let rpm = 0.9 * crate::common::jeffcott_hz(12.0, 0.02) * 60.0;
    assert_estimate_is_the_known_newmark_error(&model, rpm);
}

/// Runs `model` (linear, damped, with unbalance) at `rpm` for 3 s with the check over the last
/// second, and checks that the run is Newmark's discrete steady state and that the estimate of
/// every displacement channel is its known error (the warping of the frequency) within 10%.
fn assert_estimate_is_the_known_newmark_error(model: &Model, rpm: f64) {
    let omega = rpm * std::f64::consts::TAU / 60.0;
    let dt = model.integrator.dt;
    let (record, report) = checked_run(model, rpm, 3.0, 1, 1.0);
    assert_eq!(report.verdict, Verdict::Trusted, "{:?}", report.verdict);
    let exact = unbalance_response(model, omega, omega);
    let warped = unbalance_response(model, omega, 2.0 / dt * (omega * dt / 2.0).tan());
    let t = record.column("t_s").unwrap();
    let mut checked = 0;
    for r in &model.rotors {
        for node in 0..r.node_z.len() {
            let label = format!("{}:{}", r.name, node + 1);
            for (comp, off) in [("x", 0), ("y", 1)] {
                let name = format!("{label}_{comp}_m");
                let Some(x) = record.column(&name) else {
                    continue;
                };
                let dof = (r.first_node + node) * DOF_PER_NODE + off;
                let at = |z: &DVector<Complex<f64>>, t: f64| {
                    (z[dof] * Complex::from_polar(1.0, omega * t)).re
                };
                let amp = exact[dof].norm();
                let (mut vs_discrete, mut vs_exact) = (0.0_f64, 0.0_f64);
                for (k, &tk) in t.iter().enumerate() {
                    if tk >= 2.0 - 1e-9 {
                        vs_discrete = vs_discrete.max((x[k] - at(&warped, tk)).abs());
                        vs_exact = vs_exact.max((x[k] - at(&exact, tk)).abs());
                    }
                }
                // The run is Newmark's discrete steady state to round-off...
                assert!(
                    vs_discrete < 1e-6 * amp,
                    "{name}: {vs_discrete:e} of {amp:e}"
                );
                // ...its error is the warping's, well above round-off...
                let true_error = (warped[dof] - exact[dof]).norm();
                assert!((vs_exact - true_error).abs() < 0.01 * true_error);
                assert!(true_error > 1e-5 * amp, "{name}: {true_error:e} of {amp:e}");
                // ...and the Richardson estimate finds it within 10%.
                let est = report.channels.iter().find(|c| c.name == name).unwrap();
                let ratio = est.error / true_error;
                assert!(
                    (0.9..1.1).contains(&ratio),
                    "{name}: estimated {:e}, known {true_error:e}",
                    est.error
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 2, "{checked} channels checked");
}

/// paper-study at `rpm`, 2 s from rest: the run at the paper's dt with its check over the
/// last second, and the same at dt/16 (recorded at the same times).
fn paper_runs(rpm: f64) -> &'static (Model, Record, DtReport, Record) {
    static R1530: OnceLock<(Model, Record, DtReport, Record)> = OnceLock::new();
    static R3000: OnceLock<(Model, Record, DtReport, Record)> = OnceLock::new();
    let cell = if rpm < 2000.0 { &R1530 } else { &R3000 };
    cell.get_or_init(|| paper_pair(rpm, 2.0, 1.0))
}

/// paper-study at 3000 rpm over its start-up, 0.5 s from rest, checked over t = 0.2–0.5 s,
/// and the same at dt/16: before the response at this speed becomes sensitive to the step.
fn paper_start_up_3000() -> &'static (Model, Record, DtReport, Record) {
    static R: OnceLock<(Model, Record, DtReport, Record)> = OnceLock::new();
    R.get_or_init(|| paper_pair(3000.0, START_UP_S, START_UP_WINDOW_S))
}

/// The start-up run at 3000 rpm, s, and the window checked at its end, s.
const START_UP_S: f64 = 0.5;
const START_UP_WINDOW_S: f64 = 0.3;

fn paper_pair(rpm: f64, duration: f64, window: f64) -> (Model, Record, DtReport, Record) {
    let model = presets::load("paper-study", &[]).unwrap();
    let (record, report) = checked_run(&model, rpm, duration, 1, window);
    let mut fine = model.clone();
    fine.integrator.dt /= 16.0;
    let mut spec = RunSpec::constant(&fine, rpm);
    spec.duration = duration;
    spec.stride = 16;
    let (reference, err) = simulate(&fine, &spec, |_, _| {});
    assert!(err.is_none());
    (model, record, report, reference)
}

/// The worst relative difference of the significant channels of `kind` over the last
/// second (of a 2 s run), as the check defines it (each channel against its own peak;
/// channels with a peak under 1% of the kind's largest left out).
fn worst_difference(a: &Record, reference: &Record, kind: ChannelKind) -> f64 {
    worst_difference_from(a, reference, kind, 1.0)
}

/// [`worst_difference`] over `t ≥ from` s.
fn worst_difference_from(a: &Record, reference: &Record, kind: ChannelKind, from: f64) -> f64 {
    let t = reference.column("t_s").unwrap();
    let mut per = Vec::new();
    for c in &reference.columns {
        if ChannelKind::of(&c.name) != Some(kind) {
            continue;
        }
        let x = a.column(&c.name).unwrap();
        let (mut d, mut p) = (0.0_f64, 0.0_f64);
        for k in 0..t.len() {
            if t[k] >= from - 1e-9 {
                d = d.max((x[k] - c.values[k]).abs());
                p = p.max(c.values[k].abs());
            }
        }
        per.push((d, p));
    }
    let top = per.iter().map(|x| x.1).fold(0.0, f64::max);
    per.iter()
        .filter(|(_, p)| *p >= 0.01 * top && *p > 0.0)
        .map(|(d, p)| d / p)
        .fold(0.0, f64::max)
}

#[test]
fn at_1530_rpm_the_estimate_predicts_the_difference_to_a_sixteenth_of_the_step() {
    let (_, record, report, reference) = paper_runs(1530.0);
    // The paper's step is not free: the bearing forces are off by several percent.
    assert_estimate_predicts_the_difference(record, report, reference, 1.0, 0.01);
}

/// The estimate of displacements and bearing forces over `t ≥ from` s is within a factor of
/// 1.5 of the difference of `record` to `reference` (dt/16), and the bearing forces' is above
/// `force_floor`.
fn assert_estimate_predicts_the_difference(
    record: &Record,
    report: &DtReport,
    reference: &Record,
    from: f64,
    force_floor: f64,
) {
    assert_eq!(report.verdict, Verdict::Trusted, "{:?}", report.verdict);
    for kind in [ChannelKind::Displacement, ChannelKind::BearingForce] {
        let actual = worst_difference_from(record, reference, kind, from);
        let est = report.kinds.iter().find(|k| k.kind == kind).unwrap();
        let ratio = est.relative / actual;
        assert!(
            (1.0 / 1.5..1.5).contains(&ratio),
            "{}: estimated {:.3}%, against dt/16 {:.3}%",
            kind.label(),
            100.0 * est.relative,
            100.0 * actual
        );
        if kind == ChannelKind::BearingForce {
            assert!(est.relative > force_floor, "{}", est.relative);
        }
    }
}

#[test]
fn at_3000_rpm_where_the_response_is_not_smooth_in_the_step_no_figure_is_given() {
    let (model, record, report, reference) = paper_runs(3000.0);
    let Verdict::Untrusted(why) = &report.verdict else {
        panic!("{:?}", report.verdict);
    };
    assert!(why.contains("not smooth"), "{why}");
    assert!(report.lines()[0].starts_with("no estimate"));
    // Rightly: the run at dt differs from dt/16 by far more than any second-order estimate
    // from dt/2 could say, since halving the step changes the answer by about as much.
    let actual = worst_difference(record, reference, ChannelKind::Displacement);
    assert!(actual > 0.1, "{actual}");
    let spec = RunSpec::constant(model, 3000.0);
    let never = AtomicBool::new(false);
    let err = choose_dt(
        model,
        &RunSpec {
            duration: 2.0,
            ..spec
        },
        0.005,
        &never,
    )
    .unwrap_err();
    assert!(err.to_string().contains("not smooth"), "{err}");
}

/// At 3000 rpm the paper's model is smooth in the step over its start-up: there the estimate
/// predicts the difference to dt/16 as at 1530 rpm (these are the figures the issue quotes:
/// about 0.6% for displacements and 4% for bearing forces at the paper's dt), while the
/// later response (above) is not, and gets no figure.
#[test]
fn at_3000_rpm_over_the_start_up_the_estimate_predicts_the_difference_to_a_sixteenth_of_the_step() {
    let (_, record, report, reference) = paper_start_up_3000();
    let from = START_UP_S - START_UP_WINDOW_S;
    assert_estimate_predicts_the_difference(record, report, reference, from, 0.02);
}

/// `--accuracy 0.5%` at 3000 rpm over the start-up picks a step whose run differs from the
/// dt/16 run by less than 0.5% in every displacement and force channel, over the whole run.
#[test]
fn accuracy_half_a_percent_at_3000_rpm_over_the_start_up_meets_its_target() {
    let (model, _, _, reference) = paper_start_up_3000();
    assert_half_a_percent_choice_meets_its_target(model, reference, 3000.0, START_UP_S, 0.0);
}

#[test]
fn accuracy_half_a_percent_at_1530_rpm_meets_its_target() {
    let (model, _, _, reference) = paper_runs(1530.0);
    assert_half_a_percent_choice_meets_its_target(model, reference, 1530.0, 2.0, 1.0);
}

/// `choose_dt` for 0.5% on `model` at `rpm` for `duration` s keeps the output interval, and
/// the run at the step it picks is within 0.5% of `reference` (dt/16) over `t ≥ from` s in
/// every displacement and force channel.
fn assert_half_a_percent_choice_meets_its_target(
    model: &Model,
    reference: &Record,
    rpm: f64,
    duration: f64,
    from: f64,
) {
    let mut spec = RunSpec::constant(model, rpm);
    spec.duration = duration;
    spec.stride = 1;
    let never = AtomicBool::new(false);
    let choice = choose_dt(model, &spec, 0.005, &never).unwrap();
    // The output interval is kept: dt divides it.
    assert!((choice.dt_s * choice.stride as f64 - model.integrator.dt).abs() < 1e-15);
    assert!(choice.stride > 1 && choice.error_at_chosen_dt <= 0.005);
    let mut chosen = model.clone();
    chosen.integrator.dt = choice.dt_s;
    spec.stride = choice.stride;
    let (run, err) = simulate(&chosen, &spec, |_, _| {});
    assert!(err.is_none());
    for kind in [ChannelKind::Displacement, ChannelKind::BearingForce] {
        let actual = worst_difference_from(&run, reference, kind, from);
        assert!(
            actual < 0.005,
            "{} at dt = {:e}: {:.3}% from dt/16",
            kind.label(),
            choice.dt_s,
            100.0 * actual
        );
    }
}

#[test]
fn a_sweep_check_finds_the_known_error_of_the_linear_rotors_1x_amplitude() {
    use rotorscope::analysis::accuracy::check_sweep;
    use rotorscope::analysis::sweep::{SpeedPoint, SweepSpec, run_sweep};
    let model = damped_linear_rotor();
    let dt = model.integrator.dt;
    // Speeds of whole hertz below, at and above the first critical (~13.8 Hz): a 1 s window
    // holds whole periods, so the 1x amplitude has no leakage and is the steady amplitude.
    let spec = SweepSpec {
        speeds_rpm: vec![780.0, 840.0, 900.0],
        settle_s: 2.0,
        first_settle_s: 2.0,
        record_s: 1.0,
        continuation: true,
        output: model.node(0, 2),
        fmax_hz: 100.0,
        chunks: 1,
    };
    let never = AtomicBool::new(false);
    let pts = std::sync::Mutex::new(Vec::<SpeedPoint>::new());
    run_sweep(&model, &spec, &never, &|p| pts.lock().unwrap().push(p));
    let mut pts = pts.into_inner().unwrap();
    pts.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    let check = check_sweep(&model, &spec, &pts, &[], &never).unwrap();
    assert_eq!(check.verdict, Verdict::Trusted, "{:?}", check.verdict);
    let dof = 2 * DOF_PER_NODE;
    assert_eq!(check.points.len(), 2, "the ends");
    for pc in &check.points {
        let omega = pc.rpm * std::f64::consts::TAU / 60.0;
        let exact = unbalance_response(&model, omega, omega)[dof].norm();
        let warped =
            unbalance_response(&model, omega, 2.0 / dt * (omega * dt / 2.0).tan())[dof].norm();
        let q = pc
            .quantities
            .iter()
            .find(|q| q.name == "one_x_shaft_m")
            .unwrap();
        // The sweep's 1x is the discrete steady amplitude...
        assert!(
            (q.value - warped).abs() < 1e-6 * warped,
            "{} vs {warped}",
            q.value
        );
        // ...and its estimated error is the known one within 10%.
        let known = (warped - exact).abs();
        assert!(known > 1e-6 * exact, "{known:e}");
        let ratio = q.error / known;
        assert!(
            (0.9..1.1).contains(&ratio),
            "{} rpm: {:e} vs {known:e}",
            pc.rpm,
            q.error
        );
    }
}

#[test]
fn a_run_up_check_predicts_the_difference_to_a_sixteenth_of_the_step() {
    use rotorscope::analysis::accuracy::check_runup;
    use rotorscope::analysis::runup::{RunupSpec, WindowStarts, run_up, run_up_keeping_starts};
    use rotorscope::analysis::sweep::curve_peaks;
    // The damped linear rotor through its first critical (~826 rpm).
    let model = damped_linear_rotor();
    let spec = RunupSpec {
        from_rpm: 500.0,
        to_rpm: 1100.0,
        duration_s: 4.0,
        output: model.node(0, 2),
        window_s: 0.1,
        fmax_hz: 100.0,
    };
    let never = AtomicBool::new(false);
    let mut starts = WindowStarts::new(&model, &spec);
    let (pts, err) = run_up_keeping_starts(&model, &spec, &never, |_, _| {}, Some(&mut starts));
    assert!(err.is_none());
    let peaks = curve_peaks(&pts, None);
    assert_eq!(peaks.len(), 1, "{peaks:?}");
    let check = check_runup(&model, &spec, &pts, &peaks, &starts, &never).unwrap();
    assert_eq!(check.verdict, Verdict::Trusted, "{:?}", check.verdict);
    let mut fine = model.clone();
    fine.integrator.dt /= 16.0;
    let (reference, err) = run_up(&fine, &spec, &never, |_, _| {});
    assert!(err.is_none());
    let mut compared = 0;
    for pc in &check.points {
        let i = pts.iter().position(|p| p.rpm == pc.rpm).unwrap();
        for (q, (at, conv)) in pc.quantities.iter().zip([
            (pts[i].half_pp, reference[i].half_pp),
            (pts[i].one_x[0], reference[i].one_x[0]),
        ]) {
            let actual = (at - conv).abs();
            if actual < 1e-4 * conv.abs() {
                continue;
            }
            let ratio = q.error / actual;
            assert!(
                (1.0 / 1.5..1.5).contains(&ratio),
                "{} at {} rpm: estimated {:e}, against dt/16 {actual:e}",
                q.name,
                pc.rpm,
                q.error
            );
            compared += 1;
        }
    }
    assert!(compared >= 3, "{compared} quantities compared");
    // The crossing's speed: estimated against the dt/16 run-up's.
    let fine_peaks = curve_peaks(&reference, None);
    let actual = peaks[0].rpm - fine_peaks[0].rpm;
    let est = check.peaks[0].rpm_error;
    assert!(
        actual.abs() < 1e-3 || (est / actual - 1.0).abs() < 0.5,
        "crossing speed error: estimated {est}, against dt/16 {actual}"
    );
}

//! Property tests of the scenario reader: every numeric field of every preset set to the
//! values that break programs (NaN, ±inf, 0, negative, huge, tiny, and arbitrary floats), and
//! randomly mutated scenario files. The reader must never panic: it either refuses the file
//! with an error that names the field or its line, or gives a model that assembles and
//! integrates (or fails with an error) without a panic.

use proptest::prelude::*;
use rotorscope::model::presets::PRESETS;
use rotorscope::model::scenario::{parse, parse_with_overrides};
use rotorscope::solver::assembly::{AssemblyOptions, System};
use rotorscope::solver::newmark::{Integrator, SpeedProfile};

/// Every numeric leaf of a scenario text as a `--set` path (arrays of tables by 1-based
/// position), with its key and its value as written.
fn numeric_paths(text: &str) -> Vec<(String, String, String)> {
    fn walk(item: &toml_edit::Item, path: &str, out: &mut Vec<(String, String, String)>) {
        match item {
            toml_edit::Item::Table(t) => {
                for (k, v) in t.iter() {
                    walk(v, &join(path, k), out);
                }
            }
            toml_edit::Item::ArrayOfTables(a) => {
                for (i, t) in a.iter().enumerate() {
                    for (k, v) in t.iter() {
                        walk(v, &join(&join(path, &(i + 1).to_string()), k), out);
                    }
                }
            }
            toml_edit::Item::Value(v) => match v {
                toml_edit::Value::Integer(i) => {
                    let key = path.rsplit('.').next().unwrap_or(path).to_string();
                    out.push((path.to_string(), key, i.value().to_string()));
                }
                toml_edit::Value::Float(f) => {
                    let key = path.rsplit('.').next().unwrap_or(path).to_string();
                    out.push((path.to_string(), key, format!("{:?}", f.value())));
                }
                toml_edit::Value::InlineTable(t) => {
                    for (k, v) in t.iter() {
                        walk(&toml_edit::Item::Value(v.clone()), &join(path, k), out);
                    }
                }
                _ => {}
            },
            toml_edit::Item::None => {}
        }
    }
    fn join(a: &str, b: &str) -> String {
        if a.is_empty() {
            b.to_string()
        } else {
            format!("{a}.{b}")
        }
    }
    let doc: toml_edit::DocumentMut = text.parse().expect("a preset parses");
    let mut out = Vec::new();
    walk(doc.as_item(), "", &mut out);
    out
}

/// The values that break programs, tried on every numeric field of every preset.
const BAD_VALUES: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "0",
    "0.0",
    "-1",
    "-1.0",
    "1e300",
    "-1e300",
    "1e-300",
    "5e-324",
    "1",
    "2",
    "1000000000",
];

/// Longest a case may run before it counts as a hang (each takes milliseconds).
const CASE_LIMIT: std::time::Duration = std::time::Duration::from_secs(30);

/// Runs `f` on a thread of its own and returns its result; fails the test, naming `what`,
/// if it panics or is still running after [`CASE_LIMIT`] (a hang).
fn within_limit<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("fuzz case".into())
        .spawn(move || {
            let _ = tx.send(f());
        })
        .unwrap();
    match rx.recv_timeout(CASE_LIMIT) {
        Ok(v) => v,
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
            panic!("{what}: still running after {CASE_LIMIT:?}: a hang")
        }
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => panic!("{what}: panicked"),
    }
}

/// Sets `path` of preset `p` to `value`: the file is refused with an error that names the
/// field or its line, or the model it gives is exercised without a panic or a hang.
fn check_one(p: &'static rotorscope::model::presets::Preset, path: &str, key: &str, value: &str) {
    let set = format!("{path}={value}");
    let what = format!("{}: {set}", p.name);
    let case = set.clone();
    let refused = within_limit(&what, move || {
        match parse_with_overrides(p.file, p.source, std::slice::from_ref(&case)) {
            Ok(model) => {
                exercise(&model);
                None
            }
            Err(e) => Some((e.line, e.to_string())),
        }
    });
    if let Some((line, text)) = refused {
        assert!(
            line.is_some() || text.contains(key),
            "{what}: the error names neither a line nor the field: {text}"
        );
    }
}

/// Runs what a command would: assembly, a Newmark start and a few steps.
fn exercise(model: &rotorscope::model::Model) {
    if System::assemble(model, AssemblyOptions::LINEAR).is_err() {
        return;
    }
    if model.check_time_step(model.rpm).is_err() {
        return;
    }
    if let Ok(mut integ) = Integrator::new(model, SpeedProfile::Constant { rpm: model.rpm }) {
        for _ in 0..20 {
            if integ.step().is_err() {
                break;
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn every_numeric_field_takes_arbitrary_floats(
        preset in 0..PRESETS.len(),
        pick in any::<prop::sample::Index>(),
        value in any::<f64>(),
    ) {
        let p = &PRESETS[preset];
        let paths = numeric_paths(p.source);
        prop_assume!(!paths.is_empty());
        let (path, key, _) = &paths[pick.index(paths.len())];
        check_one(p, path, key, &format!("{value:e}"));
    }

    #[test]
    fn mutated_scenario_files_never_panic(
        preset in 0..PRESETS.len(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..8),
    ) {
        let p = &PRESETS[preset];
        let mut bytes = p.source.as_bytes().to_vec();
        for (at, b, kind) in edits {
            if bytes.is_empty() {
                break;
            }
            let i = at.index(bytes.len());
            match kind {
                0 => bytes[i] = b,
                1 => bytes.insert(i, b),
                _ => {
                    bytes.remove(i);
                }
            }
        }
        let text = String::from_utf8_lossy(&bytes).into_owned();
        within_limit("a mutated scenario", move || {
            if let Ok(model) = parse("mutated.toml", &text) {
                exercise(&model);
            }
        });
    }
}

/// Every numeric field of every preset, set to each of the values that break programs (a
/// `repeat = 1000000000` once asked for 10⁹ elements and was killed for memory; a random
/// pick of fields and values found it only on some runs).
#[test]
fn every_numeric_field_takes_every_bad_value() {
    let mut tried = 0;
    for p in PRESETS {
        for (path, key, _) in numeric_paths(p.source) {
            for value in BAD_VALUES {
                check_one(p, &path, &key, value);
                tried += 1;
            }
        }
    }
    assert!(tried > 1000, "only {tried} cases tried");
}

/// The property tests above reach the fields: the walk finds the numeric fields of every
/// preset, and each path, set to its own value, is accepted (a path the override does not
/// understand would let the properties pass on "no such key" errors).
#[test]
fn the_walk_finds_fields_that_overrides_accept() {
    for p in PRESETS {
        let paths = numeric_paths(p.source);
        if p.name == "paper-study" {
            assert!(paths.len() > 60, "{} numeric fields found", paths.len());
        }
        for (path, _, value) in &paths {
            let set = format!("{path}={value}");
            let r = parse_with_overrides(p.file, p.source, std::slice::from_ref(&set));
            assert!(r.is_ok(), "{}: {set} is refused: {:?}", p.name, r.err());
        }
    }
}

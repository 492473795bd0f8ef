//! Which cases a study runs: each parameter's values (a list, a range and count, or a
//! distribution) and the design that combines them: the full grid, seeded random samples or
//! a seeded Latin hypercube. The random draws use ChaCha8 (the same numbers on every machine
//! and version) and statrs' inverse distribution functions.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand::{Rng, RngCore};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use statrs::distribution::{ContinuousCDF, Normal};

use super::spec::DesignFile;

/// Most values one parameter's list or range may have.
const MAX_VALUES: i64 = 100_000;

/// An error while reading a parameter or the design: (field, value, message).
pub type FieldError = (String, String, String);

/// A parameter as written in the study file (`[[parameter]]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterFile {
    /// The scenario path it sets (as `--set` takes it).
    pub path: String,
    /// A short name for tables and figures (default: the path).
    pub label: Option<String>,
    /// Its values (grid), or the values drawn from (random, lhs).
    pub values: Option<Vec<toml::Value>>,
    /// First value of a range (grid).
    pub from: Option<f64>,
    /// Last value of a range (grid).
    pub to: Option<f64>,
    /// Values in the range, ends included (grid).
    pub count: Option<i64>,
    /// `linear` (default) or `log` spacing of a range.
    pub spacing: Option<String>,
    /// `uniform` (low, high) or `normal` (mean, sd), for random and lhs designs.
    pub distribution: Option<String>,
    /// Lower bound of a uniform distribution.
    pub low: Option<f64>,
    /// Upper bound of a uniform distribution.
    pub high: Option<f64>,
    /// Mean of a normal distribution.
    pub mean: Option<f64>,
    /// Standard deviation of a normal distribution.
    pub sd: Option<f64>,
}

/// One value a parameter takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A whole number (a node, a count).
    Int(i64),
    /// A real number.
    Float(f64),
    /// Text.
    Text(String),
}

impl Value {
    /// The value as TOML (what `--set` and the case's scenario get).
    pub fn toml(&self) -> String {
        match self {
            Value::Int(i) => i.to_string(),
            Value::Float(f) => format!("{f:?}"),
            Value::Text(s) => toml_edit::Value::from(s.as_str()).to_string(),
        }
    }

    /// The value as a number, if it is one.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            Value::Text(_) => None,
        }
    }

    /// The value for a table cell: numbers in their shortest exact form, text as written.
    pub fn cell(&self) -> String {
        match self {
            Value::Int(i) => i.to_string(),
            Value::Float(f) => format!("{f:?}"),
            Value::Text(s) => s.clone(),
        }
    }
}

/// How a parameter's values are given.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// A list.
    List(Vec<Value>),
    /// Uniform between `low` and `high`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Normal with `mean` and standard deviation `sd`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sd: f64,
    },
}

/// A parameter, read.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// The scenario path.
    pub path: String,
    /// Its name in tables and figures.
    pub label: String,
    /// Its values.
    pub values: Values,
}

/// How the parameters are combined into cases.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Design {
    /// Every combination of the parameters' lists (the last parameter varies fastest).
    Grid,
    /// `samples` cases, each parameter drawn independently.
    Random {
        /// Cases.
        samples: usize,
        /// Seed.
        seed: u64,
    },
    /// `samples` cases in a Latin hypercube: each parameter's range cut into `samples`
    /// equally likely strata, each stratum used once.
    Lhs {
        /// Cases.
        samples: usize,
        /// Seed.
        seed: u64,
    },
}

/// One case: its number (from 0) and each parameter's value, in the parameters' order.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The case's number, from 0.
    pub index: usize,
    /// Each parameter's value.
    pub values: Vec<Value>,
}

fn fe(field: &str, value: impl ToString, message: impl Into<String>) -> FieldError {
    (field.to_string(), value.to_string(), message.into())
}

/// Reads `[design]` (the grid when absent).
pub fn design(d: Option<&DesignFile>) -> Result<Design, FieldError> {
    let Some(d) = d else {
        return Ok(Design::Grid);
    };
    let seed = d.seed.unwrap_or(1);
    let samples = || -> Result<usize, FieldError> {
        match d.samples {
            Some(n) if (1..=super::spec::MAX_CASES as i64).contains(&n) => Ok(n as usize),
            Some(n) => Err(fe(
                "design.samples",
                n,
                format!("give 1 to {} cases", super::spec::MAX_CASES),
            )),
            None => Err(fe(
                "design.samples",
                "",
                format!("a {} design needs samples = N", d.kind),
            )),
        }
    };
    match d.kind.as_str() {
        "grid" => {
            if d.samples.is_some() {
                return Err(fe(
                    "design.samples",
                    d.samples.unwrap_or(0),
                    "a grid runs every combination; samples is for random and lhs designs",
                ));
            }
            Ok(Design::Grid)
        }
        "random" => Ok(Design::Random {
            samples: samples()?,
            seed,
        }),
        "lhs" => Ok(Design::Lhs {
            samples: samples()?,
            seed,
        }),
        other => Err(fe(
            "design.kind",
            format!("\"{other}\""),
            "give grid, random or lhs",
        )),
    }
}

fn toml_value(v: &toml::Value) -> Option<Value> {
    match v {
        toml::Value::Integer(i) => Some(Value::Int(*i)),
        toml::Value::Float(f) if f.is_finite() => Some(Value::Float(*f)),
        toml::Value::String(s) => Some(Value::Text(s.clone())),
        _ => None,
    }
}

/// Reads one parameter for `design`; field names in errors are relative to the parameter.
pub fn parameter(p: &ParameterFile, design: &Design) -> Result<Parameter, FieldError> {
    // Figures need a unit on every axis: a label without one says the scenario's (SI).
    let label = p
        .label
        .clone()
        .filter(|l| !l.trim().is_empty())
        .unwrap_or_else(|| p.path.clone());
    let label = if crate::report::plot::has_unit(&label) {
        label
    } else {
        format!("{label}, SI unit")
    };
    let range = p.from.is_some() || p.to.is_some() || p.count.is_some();
    let dist = p.distribution.is_some()
        || p.low.is_some()
        || p.high.is_some()
        || p.mean.is_some()
        || p.sd.is_some();
    let ways = [p.values.is_some(), range, dist]
        .iter()
        .filter(|b| **b)
        .count();
    if ways != 1 {
        return Err(fe(
            "values",
            "",
            "give exactly one of: values = [...]; from, to and count; or a distribution \
             (uniform with low and high, normal with mean and sd)",
        ));
    }
    let values = if let Some(list) = &p.values {
        if list.is_empty() {
            return Err(fe("values", "[]", "the list is empty: no case to run"));
        }
        let mut out = Vec::with_capacity(list.len());
        for v in list {
            out.push(toml_value(v).ok_or_else(|| {
                fe(
                    "values",
                    v.to_string(),
                    "give numbers or text (a finite number)",
                )
            })?);
        }
        Values::List(out)
    } else if range {
        let (Some(from), Some(to), Some(count)) = (p.from, p.to, p.count) else {
            return Err(fe("from", "", "a range needs from, to and count"));
        };
        for (f, v) in [("from", from), ("to", to)] {
            if !v.is_finite() {
                return Err(fe(f, v, "give a finite number"));
            }
        }
        if count < 1 {
            return Err(fe(
                "count",
                count,
                "the range is empty: give 1 or more values",
            ));
        }
        if count > MAX_VALUES {
            return Err(fe("count", count, format!("at most {MAX_VALUES} values")));
        }
        let log = match p.spacing.as_deref() {
            None | Some("linear") => false,
            Some("log") => true,
            Some(s) => return Err(fe("spacing", format!("\"{s}\""), "give linear or log")),
        };
        if log && !(from > 0.0 && to > 0.0) {
            return Err(fe("from", from, "log spacing needs from and to above 0"));
        }
        let n = count as usize;
        let at = |i: usize| -> f64 {
            if n == 1 {
                return from;
            }
            let t = i as f64 / (n - 1) as f64;
            if i == n - 1 {
                to
            } else if log {
                (from.ln() + t * (to.ln() - from.ln())).exp()
            } else {
                from + t * (to - from)
            }
        };
        // Rounded to 13 significant digits, so 3e-5..9e-5 in 4 gives 7e-5, not
        // 7.000000000000001e-5 (the spacing is exact to far better than that).
        let clean = |x: f64| format!("{x:.12e}").parse::<f64>().unwrap_or(x);
        Values::List((0..n).map(|i| Value::Float(clean(at(i)))).collect())
    } else {
        match p.distribution.as_deref() {
            Some("uniform") => {
                let (Some(low), Some(high)) = (p.low, p.high) else {
                    return Err(fe("distribution", "\"uniform\"", "give low and high"));
                };
                if !(low.is_finite() && high.is_finite() && high > low) {
                    return Err(fe(
                        "high",
                        high,
                        format!("give finite low < high (low = {low})"),
                    ));
                }
                Values::Uniform { low, high }
            }
            Some("normal") => {
                let (Some(mean), Some(sd)) = (p.mean, p.sd) else {
                    return Err(fe("distribution", "\"normal\"", "give mean and sd"));
                };
                if !(mean.is_finite() && sd.is_finite() && sd > 0.0) {
                    return Err(fe("sd", sd, "give a finite mean and sd > 0"));
                }
                Values::Normal { mean, sd }
            }
            Some(other) => {
                return Err(fe(
                    "distribution",
                    format!("\"{other}\""),
                    "give uniform (low, high) or normal (mean, sd)",
                ));
            }
            None => {
                return Err(fe(
                    "distribution",
                    "",
                    "name the distribution: uniform or normal",
                ));
            }
        }
    };
    match (design, &values) {
        (Design::Grid, Values::Uniform { .. } | Values::Normal { .. }) => Err(fe(
            "distribution",
            p.distribution.as_deref().unwrap_or(""),
            "a grid needs values or a range; distributions are drawn by random and lhs designs \
             ([design] kind = \"random\" or \"lhs\", samples = N)",
        )),
        _ => Ok(Parameter {
            path: p.path.clone(),
            label,
            values,
        }),
    }
}

/// The value of `values` at the probability `u` in [0, 1).
fn draw(values: &Values, u: f64) -> Value {
    match values {
        Values::List(l) => l[((u * l.len() as f64) as usize).min(l.len() - 1)].clone(),
        Values::Uniform { low, high } => Value::Float(low + u * (high - low)),
        Values::Normal { mean, sd } => {
            // u = 0 would give −∞; the draws are in (0, 1).
            let u = u.clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON);
            match Normal::new(*mean, *sd) {
                Ok(n) => Value::Float(n.inverse_cdf(u)),
                Err(_) => Value::Float(*mean),
            }
        }
    }
}

/// A draw in (0, 1) (never exactly 0).
fn unit(rng: &mut ChaCha8Rng) -> f64 {
    // 53 random bits, offset by half a step: (k + 0.5) / 2⁵³.
    ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// Every case of `parameters` under `design`; an error says why there is none.
pub fn cases(parameters: &[Parameter], design: &Design) -> Result<Vec<Case>, String> {
    match *design {
        Design::Grid => {
            let lists: Vec<&Vec<Value>> = parameters
                .iter()
                .filter_map(|p| match &p.values {
                    Values::List(l) => Some(l),
                    _ => None,
                })
                .collect();
            let total = lists
                .iter()
                .try_fold(1usize, |acc, l| acc.checked_mul(l.len()))
                .filter(|n| *n <= super::spec::MAX_CASES)
                .ok_or_else(|| {
                    format!(
                        "the grid has more than {} cases ({})",
                        super::spec::MAX_CASES,
                        lists
                            .iter()
                            .map(|l| l.len().to_string())
                            .collect::<Vec<_>>()
                            .join(" × ")
                    )
                })?;
            Ok((0..total)
                .map(|index| {
                    let mut rest = index;
                    let mut values = vec![Value::Int(0); lists.len()];
                    for (j, l) in lists.iter().enumerate().rev() {
                        values[j] = l[rest % l.len()].clone();
                        rest /= l.len();
                    }
                    Case { index, values }
                })
                .collect())
        }
        Design::Random { samples, seed } => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            Ok((0..samples)
                .map(|index| Case {
                    index,
                    values: parameters
                        .iter()
                        .map(|p| draw(&p.values, unit(&mut rng)))
                        .collect(),
                })
                .collect())
        }
        Design::Lhs { samples, seed } => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let columns: Vec<Vec<Value>> = parameters
                .iter()
                .map(|p| {
                    let mut strata: Vec<usize> = (0..samples).collect();
                    strata.shuffle(&mut rng);
                    strata
                        .iter()
                        .map(|&k| {
                            let jitter: f64 = rng.random::<f64>();
                            let u = ((k as f64 + jitter) / samples as f64)
                                .clamp(f64::MIN_POSITIVE, 1.0 - f64::EPSILON);
                            draw(&p.values, u)
                        })
                        .collect()
                })
                .collect();
            Ok((0..samples)
                .map(|index| Case {
                    index,
                    values: columns.iter().map(|c| c[index].clone()).collect(),
                })
                .collect())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn list(path: &str, v: &[i64]) -> Parameter {
        Parameter {
            path: path.into(),
            label: path.into(),
            values: Values::List(v.iter().map(|&i| Value::Int(i)).collect()),
        }
    }

    #[test]
    fn a_grid_is_every_combination_with_the_last_parameter_fastest() {
        let c = cases(
            &[list("a", &[1, 2, 3]), list("b", &[10, 20])],
            &Design::Grid,
        )
        .unwrap();
        let got: Vec<(f64, f64)> = c
            .iter()
            .map(|c| (c.values[0].number().unwrap(), c.values[1].number().unwrap()))
            .collect();
        assert_eq!(
            got,
            vec![
                (1.0, 10.0),
                (1.0, 20.0),
                (2.0, 10.0),
                (2.0, 20.0),
                (3.0, 10.0),
                (3.0, 20.0)
            ]
        );
        assert_eq!(c[5].index, 5);
    }

    /// A Latin hypercube puts exactly one sample in each of the N equally likely strata of
    /// every parameter, and the same seed gives the same cases.
    #[test]
    fn a_latin_hypercube_fills_every_stratum_once_and_is_reproducible() {
        let n = 50;
        let ps = vec![
            Parameter {
                path: "u".into(),
                label: "u".into(),
                values: Values::Uniform {
                    low: 2.0,
                    high: 4.0,
                },
            },
            Parameter {
                path: "g".into(),
                label: "g".into(),
                values: Values::Normal { mean: 1.0, sd: 0.1 },
            },
        ];
        let d = Design::Lhs {
            samples: n,
            seed: 7,
        };
        let c = cases(&ps, &d).unwrap();
        assert_eq!(c, cases(&ps, &d).unwrap());
        let normal = Normal::new(1.0, 0.1).unwrap();
        let mut seen_u = vec![0; n];
        let mut seen_g = vec![0; n];
        for case in &c {
            let u = (case.values[0].number().unwrap() - 2.0) / 2.0;
            seen_u[(u * n as f64) as usize] += 1;
            let g = normal.cdf(case.values[1].number().unwrap());
            seen_g[(g * n as f64) as usize] += 1;
        }
        assert!(seen_u.iter().all(|&k| k == 1), "{seen_u:?}");
        assert!(seen_g.iter().all(|&k| k == 1), "{seen_g:?}");
        let other = cases(
            &ps,
            &Design::Lhs {
                samples: n,
                seed: 8,
            },
        )
        .unwrap();
        assert_ne!(c, other);
    }

    /// Random uniform draws: mean and variance of 20 000 samples within 4 standard errors of
    /// (a+b)/2 and (b−a)²/12.
    #[test]
    fn random_uniform_draws_have_the_right_mean_and_variance() {
        let ps = vec![Parameter {
            path: "u".into(),
            label: "u".into(),
            values: Values::Uniform {
                low: -1.0,
                high: 3.0,
            },
        }];
        let n = 20_000;
        let c = cases(
            &ps,
            &Design::Random {
                samples: n,
                seed: 3,
            },
        )
        .unwrap();
        let x: Vec<f64> = c.iter().map(|c| c.values[0].number().unwrap()).collect();
        let mean = x.iter().sum::<f64>() / n as f64;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let true_var = 16.0 / 12.0;
        assert!(
            (mean - 1.0).abs() < 4.0 * (true_var / n as f64).sqrt(),
            "{mean}"
        );
        // The variance of the sample variance of a uniform is (μ4 − σ⁴)/n, μ4 = (b−a)⁴/80.
        let se_var = ((256.0 / 80.0 - true_var * true_var) / n as f64).sqrt();
        assert!((var - true_var).abs() < 4.0 * se_var, "{var}");
        assert!(x.iter().all(|v| (-1.0..3.0).contains(v)));
    }

    #[test]
    fn a_range_ends_exactly_at_its_ends() {
        let p = ParameterFile {
            path: "x".into(),
            label: None,
            values: None,
            from: Some(3e-5),
            to: Some(9e-5),
            count: Some(3),
            spacing: None,
            distribution: None,
            low: None,
            high: None,
            mean: None,
            sd: None,
        };
        let got = parameter(&p, &Design::Grid).unwrap();
        assert_eq!(
            got.values,
            Values::List(vec![
                Value::Float(3e-5),
                Value::Float(6e-5),
                Value::Float(9e-5)
            ])
        );
        assert_eq!(Value::Float(6e-5).toml(), "6e-5");
    }
}

//! A `[[bearing]]` table: the nodes it joins (to ground, or an intershaft bearing to another
//! rotor), its kind (Hertzian ball bearing with clearance, or linear coefficients), damping
//! and mass; and a `[[support]]` (housing, pedestal) that bearings' outer races sit on; each
//! value checked, with the field and the line named.

use super::schema::{BearingKindSpec, BearingSpec, SupportSpec, TableSpec};
use super::{Ctx, ScenarioError, check_name, find_node, finite, non_negative, positive, required};
use crate::model::elements::Coeffs2;
use crate::model::table::SpeedTable;
use crate::model::{Bearing, BearingKind, HertzBearing, Rotor, Support};

/// Builds a support from `ss`; `before` are the supports already built (names are unique).
pub(super) fn build_support(
    ctx: &Ctx,
    ss: &toml::Spanned<SupportSpec>,
    before: &[Support],
) -> Result<Support, ScenarioError> {
    let span = ss.span();
    let s = ss.get_ref();
    check_name(ctx, Some(span.clone()), "support.name", &s.name)?;
    let f = format!("support[{}]", s.name);
    if before.iter().any(|o| o.name == s.name) {
        return Err(ctx.err(
            Some(span),
            format!("{f}.name"),
            &s.name,
            "support names must be unique",
        ));
    }
    if !(s.mass.is_finite() && s.mass > 0.0) {
        return Err(ctx.err(
            Some(span),
            format!("{f}.mass"),
            s.mass,
            "must be a finite mass in kg greater than 0 (a massless support is a spring in \
             series: fold it into the bearing's stiffness)",
        ));
    }
    let opt = |name: &str, v: Option<f64>| optional(ctx, &span, &f, name, v);
    let nn = |name: &str, v: f64| non_negative(ctx, &span, &format!("{f}.{name}"), v);
    Ok(Support {
        name: s.name.clone(),
        mass: s.mass,
        stiffness: Coeffs2 {
            xx: nn("kxx", s.kxx)?,
            xy: opt("kxy", s.kxy)?,
            yx: opt("kyx", s.kyx)?,
            yy: nn("kyy", s.kyy)?,
        },
        damping: Coeffs2 {
            xx: nn("cxx", s.cxx.unwrap_or(0.0))?,
            xy: opt("cxy", s.cxy)?,
            yx: opt("cyx", s.cyx)?,
            yy: nn("cyy", s.cyy.unwrap_or(0.0))?,
        },
    })
}

/// Refuses a support that no bearing sits on (its mass would hang on its springs alone, a
/// mode of its own that nothing excites: almost always a misspelt `support`).
pub(super) fn check_supports_connected(
    ctx: &Ctx,
    specs: &[toml::Spanned<SupportSpec>],
    bearings: &[Bearing],
) -> Result<(), ScenarioError> {
    for (i, ss) in specs.iter().enumerate() {
        if !bearings.iter().any(|b| b.support == Some(i)) {
            let name = &ss.get_ref().name;
            return Err(ctx.err(
                Some(ss.span()),
                format!("support[{name}]"),
                format!("\"{name}\""),
                "no bearing sits on this support: give a [[bearing]] support = \"NAME\", or \
                 remove the support",
            ));
        }
    }
    Ok(())
}

/// Builds a bearing from `bs` on `rotors` and `supports`; `before` are the bearings already
/// built (names are unique).
pub(super) fn build_bearing(
    ctx: &Ctx,
    bs: &toml::Spanned<BearingSpec>,
    rotors: &[Rotor],
    supports: &[Support],
    before: &[Bearing],
) -> Result<Bearing, ScenarioError> {
    let span = bs.span();
    let b = bs.get_ref();
    check_name(ctx, Some(span.clone()), "bearing.name", &b.name)?;
    let f = format!("bearing[{}]", b.name);
    if before.iter().any(|o: &Bearing| o.name == b.name) {
        return Err(ctx.err(
            Some(span),
            format!("{f}.name"),
            &b.name,
            "bearing names must be unique",
        ));
    }
    let inner = find_node(ctx, rotors, &span, &format!("{f}.node"), &b.rotor, b.node)?;
    let outer = match (&b.outer_rotor, b.outer_node) {
        (None, None) => None,
        (Some(r), Some(n)) => {
            let o = find_node(ctx, rotors, &span, &format!("{f}.outer_node"), r, n)?;
            if o.rotor == inner.rotor {
                return Err(ctx.err(
                    Some(span),
                    format!("{f}.outer_rotor"),
                    format!("\"{r}\""),
                    "a bearing between nodes joins two different rotors",
                ));
            }
            Some(o)
        }
        _ => {
            return Err(ctx.err(
                Some(span),
                format!("{f}.outer_rotor"),
                "",
                "give both outer_rotor and outer_node, or neither (a bearing to ground)",
            ));
        }
    };
    let support = match &b.support {
        None => None,
        Some(name) => {
            if outer.is_some() {
                return Err(ctx.err(
                    Some(span),
                    format!("{f}.support"),
                    format!("\"{name}\""),
                    "an outer race sits on another rotor (outer_rotor) or on a support, not both",
                ));
            }
            let Some(i) = supports.iter().position(|s| &s.name == name) else {
                let names: Vec<_> = supports.iter().map(|s| s.name.as_str()).collect();
                return Err(ctx.err(
                    Some(span),
                    format!("{f}.support"),
                    format!("\"{name}\""),
                    if names.is_empty() {
                        "no such support: the scenario has no [[support]]".to_string()
                    } else {
                        format!("no such support; the supports are {}", names.join(", "))
                    },
                ));
            };
            Some(i)
        }
    };
    let opt = |name: &str, v: Option<f64>| optional(ctx, &span, &f, name, v);
    let damping = Coeffs2 {
        xx: non_negative(ctx, &span, &format!("{f}.cxx"), b.cxx.unwrap_or(0.0))?,
        xy: opt("cxy", b.cxy)?,
        yx: opt("cyx", b.cyx)?,
        yy: non_negative(ctx, &span, &format!("{f}.cyy"), b.cyy.unwrap_or(0.0))?,
    };
    let mass = non_negative(ctx, &span, &format!("{f}.mass"), b.mass.unwrap_or(0.0))?;
    let kind = bearing_kind(ctx, &span, &f, b)?;
    let table = match (&b.table, &kind) {
        (None, _) => None,
        (Some(t), BearingKind::Linear { stiffness }) => {
            Some(speed_table(ctx, &span, &f, t, *stiffness, damping)?)
        }
        (Some(_), BearingKind::Hertz(_)) => {
            return Err(ctx.err(
                Some(span),
                format!("{f}.table"),
                "",
                "only a kind = \"linear\" bearing or seal takes a speed table (a Hertz \
                 bearing's stiffness follows from its contacts)",
            ));
        }
    };
    Ok(Bearing {
        name: b.name.clone(),
        inner,
        outer,
        kind,
        damping,
        mass,
        table,
        support,
    })
}

/// A linear bearing's speed table (field prefix `f`): knot speeds strictly increasing, at
/// least two, every series as long and finite; a coefficient without a series keeps the
/// constant (`k`, `c`). Negative direct coefficients are taken (seal codes give them).
fn speed_table(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    f: &str,
    t: &TableSpec,
    k: Coeffs2,
    c: Coeffs2,
) -> Result<SpeedTable, ScenarioError> {
    let err =
        |field: String, value: String, why: &str| ctx.err(Some(span.clone()), field, value, why);
    let n = t.rpm.len();
    if n < 2 {
        return Err(err(
            format!("{f}.table.rpm"),
            format!("{:?}", t.rpm),
            "give at least two knot speeds",
        ));
    }
    for (i, w) in t.rpm.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite() && w[0] >= 0.0 && w[1] > w[0]) {
            return Err(err(
                format!("{f}.table.rpm[{}]", i + 2),
                crate::model::show(w[1]),
                &format!(
                    "knot speeds must be finite, 0 or more and strictly increasing (it follows \
                     {})",
                    crate::model::show(w[0])
                ),
            ));
        }
    }
    let constants = [k.xx, k.xy, k.yx, k.yy, c.xx, c.xy, c.yx, c.yy];
    let given = [
        &t.kxx, &t.kxy, &t.kyx, &t.kyy, &t.cxx, &t.cxy, &t.cyx, &t.cyy,
    ];
    let names = ["kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy"];
    let mut series: [Vec<f64>; 8] = Default::default();
    for i in 0..8 {
        series[i] = match given[i] {
            None => vec![constants[i]; n],
            Some(v) => {
                if v.len() != n {
                    return Err(err(
                        format!("{f}.table.{}", names[i]),
                        format!("{} values", v.len()),
                        &format!("give one value per knot speed ({n})"),
                    ));
                }
                if let Some((j, bad)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                    return Err(err(
                        format!("{f}.table.{}[{}]", names[i], j + 1),
                        bad.to_string(),
                        "must be finite",
                    ));
                }
                v.clone()
            }
        };
    }
    Ok(SpeedTable::new(t.rpm.clone(), series))
}

/// The kind of bearing `b` (field prefix `f`, at `span`): Hertzian with its geometry, contact
/// stiffness and clearance, or linear with its coefficients; the fields of the other kind are
/// refused.
fn bearing_kind(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    f: &str,
    b: &BearingSpec,
) -> Result<BearingKind, ScenarioError> {
    let span = span.clone();
    let opt = |name: &str, v: Option<f64>| optional(ctx, &span, f, name, v);
    let hertz_fields = [
        ("n_balls", b.n_balls.is_some()),
        ("outer_race_radius", b.outer_race_radius.is_some()),
        ("inner_race_radius", b.inner_race_radius.is_some()),
        ("kc", b.kc.is_some()),
        ("clearance", b.clearance.is_some()),
        ("linearize_at", b.linearize_at.is_some()),
    ];
    Ok(match b.kind {
        BearingKindSpec::Linear => {
            if let Some((name, _)) = hertz_fields.iter().find(|(_, p)| *p) {
                return Err(ctx.err(
                    Some(span),
                    format!("{f}.{name}"),
                    "",
                    "only a kind = \"hertz\" bearing takes this field",
                ));
            }
            // A speed table's series stand for the constants they replace.
            let from_table = |series: Option<&Vec<f64>>| series.and_then(|v| v.first().copied());
            let table = b.table.as_ref();
            let kxx = required(
                ctx,
                &span,
                &format!("{f}.kxx"),
                b.kxx
                    .or_else(|| from_table(table.and_then(|t| t.kxx.as_ref())).map(f64::abs)),
                "for a linear bearing (N/m)",
            )?;
            let kyy = required(
                ctx,
                &span,
                &format!("{f}.kyy"),
                b.kyy
                    .or_else(|| from_table(table.and_then(|t| t.kyy.as_ref())).map(f64::abs)),
                "for a linear bearing (N/m)",
            )?;
            BearingKind::Linear {
                stiffness: Coeffs2 {
                    xx: non_negative(ctx, &span, &format!("{f}.kxx"), kxx)?,
                    xy: opt("kxy", b.kxy)?,
                    yx: opt("kyx", b.kyx)?,
                    yy: non_negative(ctx, &span, &format!("{f}.kyy"), kyy)?,
                },
            }
        }
        BearingKindSpec::Hertz => hertz(ctx, &span, f, b)?,
    })
}

/// An optional coefficient `f.name` (0 when absent), which must be finite.
fn optional(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    f: &str,
    name: &str,
    v: Option<f64>,
) -> Result<f64, ScenarioError> {
    finite(ctx, span, &format!("{f}.{name}"), v.unwrap_or(0.0))
}

/// A Hertzian ball bearing's fields: ball count, race radii, contact stiffness, clearance and
/// where its linearisation is taken; the linear coefficients are refused.
fn hertz(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    f: &str,
    b: &BearingSpec,
) -> Result<BearingKind, ScenarioError> {
    let span = span.clone();
    for (name, v) in [
        ("kxx", b.kxx),
        ("kyy", b.kyy),
        ("kxy", b.kxy),
        ("kyx", b.kyx),
    ] {
        if v.is_some() {
            return Err(ctx.err(
                Some(span.clone()),
                format!("{f}.{name}"),
                "",
                "a Hertz bearing's stiffness follows from kc, the balls and the clearance",
            ));
        }
    }
    let nb = required(
        ctx,
        &span,
        &format!("{f}.n_balls"),
        b.n_balls,
        "for a Hertz bearing",
    )?;
    if nb < 3 {
        return Err(ctx.err(
            Some(span),
            format!("{f}.n_balls"),
            nb,
            "needs at least 3 balls",
        ));
    }
    let ro = required(
        ctx,
        &span,
        &format!("{f}.outer_race_radius"),
        b.outer_race_radius,
        "(m)",
    )?;
    let ro = positive(ctx, &span, &format!("{f}.outer_race_radius"), ro)?;
    let ri = required(
        ctx,
        &span,
        &format!("{f}.inner_race_radius"),
        b.inner_race_radius,
        "(m)",
    )?;
    let ri = positive(ctx, &span, &format!("{f}.inner_race_radius"), ri)?;
    if ri >= ro {
        return Err(ctx.err(
            Some(span),
            format!("{f}.inner_race_radius"),
            ri,
            format!("must be below the outer race radius ({ro} m)"),
        ));
    }
    let kc = required(ctx, &span, &format!("{f}.kc"), b.kc, "(N/m^1.5)")?;
    let kc = positive(ctx, &span, &format!("{f}.kc"), kc)?;
    let gap = required(ctx, &span, &format!("{f}.clearance"), b.clearance, "(m)")?;
    let gap = non_negative(ctx, &span, &format!("{f}.clearance"), gap)?;
    let lin = b.linearize_at.unwrap_or(2.0 * gap + 1e-6);
    let lin = positive(ctx, &span, &format!("{f}.linearize_at"), lin)?;
    if lin <= gap {
        return Err(ctx.err(
            Some(span),
            format!("{f}.linearize_at"),
            lin,
            format!("must exceed the clearance ({gap} m), or the bearing has no stiffness there"),
        ));
    }
    Ok(BearingKind::Hertz(HertzBearing {
        n_balls: nb,
        outer_race_radius: ro,
        inner_race_radius: ri,
        kc,
        clearance: gap,
        linearize_at: lin,
    }))
}

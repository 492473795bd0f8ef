//! A `[[rotor]]` table: its name, speed ratio, material and damping, its shaft elements and
//! bolted joints in order along the axis, and its disks; each value checked, with the field
//! and the line named.

use super::schema::{DampingSpec, DiskSpec, ElementKind, ElementSpec, MaterialSpec, RotorSpec};
use super::{Ctx, ScenarioError, check_name, finite, non_negative, positive, required};
use crate::model::elements::{Material, RigidDisk, ShaftElement, Taper};
use crate::model::{BoltedJoint, DampingModel, Disk, Rotor, Segment, Sleeve};

/// Shortest beam element, as a fraction of its outer diameter.
const MIN_LENGTH_PER_DIAMETER: f64 = 0.05;

/// Most elements (beams and joints, repeats counted) in one rotor. The integrator keeps a
/// dense inverse of each rotor's effective stiffness, so memory grows as the square of this
/// and a factorisation as its cube: 400 elements are 1604 DOF, 20 MiB per dense matrix;
/// a mesh study of the paper's rotors converges long before (see tests/physics).
pub const MAX_ELEMENTS_PER_ROTOR: usize = 400;

/// Builds rotor `ri` of the file from `rs`; `before` are the rotors already built (names
/// are unique) and `node_offset` the global index of its first node.
pub(super) fn build_rotor(
    ctx: &Ctx,
    ri: usize,
    rs: &toml::Spanned<RotorSpec>,
    before: &[Rotor],
    node_offset: usize,
) -> Result<Rotor, ScenarioError> {
    let span = rs.span();
    let r = rs.get_ref();
    check_name(
        ctx,
        Some(span.clone()),
        &format!("rotor[{ri}].name"),
        &r.name,
    )?;
    let rname = format!("rotor[{}]", r.name);
    if before.iter().any(|o| o.name == r.name) {
        return Err(ctx.err(
            Some(span),
            format!("rotor[{ri}].name"),
            &r.name,
            "rotor names must be unique",
        ));
    }
    let ratio = finite(ctx, &span, &format!("{rname}.speed_ratio"), r.speed_ratio)?;
    let z_start = finite(ctx, &span, &format!("{rname}.z_start"), r.z_start)?;
    let mat = material(ctx, &span, &format!("{rname}.material"), &r.material)?;
    let damping = damping(ctx, &span, &rname, &r.damping)?;
    if r.element.is_empty() {
        return Err(ctx.err(
            Some(span),
            format!("{rname}.element"),
            "",
            "a rotor needs at least one [[rotor.element]]",
        ));
    }
    let mut segments = Vec::new();
    let mut sleeves = Vec::new();
    let mut z = vec![z_start];
    for (ei, es) in r.element.iter().enumerate() {
        let (seg, repeat) = element_segment(ctx, &rname, ei, es, mat)?;
        let sleeve = sleeve(ctx, &rname, ei, es, &seg)?;
        if repeat > MAX_ELEMENTS_PER_ROTOR - segments.len() {
            return Err(ctx.err(
                Some(key_span(ctx, es.span(), "repeat")),
                format!("{rname}.element[{}].repeat", ei + 1),
                repeat,
                format!(
                    "would give the rotor more than {MAX_ELEMENTS_PER_ROTOR} elements \
                     ({} before this entry); the solver is dense per rotor, so a finer \
                     mesh than that costs memory and time without changing the answer",
                    segments.len()
                ),
            ));
        }
        for _ in 0..repeat {
            if let Some((element, stiffness)) = sleeve {
                sleeves.push(Sleeve {
                    segment: segments.len(),
                    element,
                    stiffness,
                });
            }
            let last = *z.last().unwrap_or(&z_start);
            z.push(last + seg.length());
            segments.push(seg);
        }
    }
    let n_nodes = segments.len() + 1;
    let mut disks = Vec::new();
    for (di, ds) in r.disk.iter().enumerate() {
        disks.push(disk(ctx, &rname, &r.name, (di, ds), n_nodes, &disks)?);
    }
    Ok(Rotor {
        name: r.name.clone(),
        speed_ratio: ratio,
        material: mat,
        damping,
        segments,
        node_z: z,
        disks,
        sleeves,
        first_node: node_offset,
    })
}

/// The span of the line `key = ...` in the table whose header spans `header` (up to the
/// next header), or the header's span where the key is not written on a line of its own.
fn key_span(ctx: &Ctx, header: std::ops::Range<usize>, key: &str) -> std::ops::Range<usize> {
    let body_start = ctx
        .src
        .get(header.end..)
        .and_then(|rest| rest.find('\n'))
        .map_or(ctx.src.len(), |i| header.end + i + 1);
    let mut at = body_start;
    for line in ctx.src[body_start..].split_inclusive('\n') {
        let t = line.trim_start();
        if t.starts_with('[') {
            break;
        }
        if t.strip_prefix(key)
            .is_some_and(|rest| rest.trim_start().starts_with('='))
        {
            return at..at + line.len();
        }
        at += line.len();
    }
    header
}

/// Element `ei` (0-based) of rotor `rname`, whose material is `mat` unless the element names
/// its own: its segment (a Timoshenko beam or a bolted joint) and how many times it repeats.
fn element_segment(
    ctx: &Ctx,
    rname: &str,
    ei: usize,
    es: &toml::Spanned<ElementSpec>,
    mat: Material,
) -> Result<(Segment, usize), ScenarioError> {
    let espan = es.span();
    let e = es.get_ref();
    let f = format!("{rname}.element[{}]", ei + 1);
    if e.repeat == 0 {
        return Err(ctx.err(Some(espan), format!("{f}.repeat"), 0, "must be 1 or more"));
    }
    let seg = match e.kind {
        ElementKind::Beam => {
            for (name, v) in [
                ("ks", e.ks),
                ("k_theta1", e.k_theta1),
                ("k_theta2", e.k_theta2),
                ("phi0", e.phi0),
                ("cs", e.cs),
                ("c_theta", e.c_theta),
            ] {
                if v.is_some() {
                    return Err(ctx.err(
                        Some(espan.clone()),
                        format!("{f}.{name}"),
                        "",
                        "only a kind = \"bolted_joint\" element takes this field",
                    ));
                }
            }
            let l = required(ctx, &espan, &format!("{f}.length"), e.length, "(m)")?;
            let l = positive(ctx, &espan, &format!("{f}.length"), l)?;
            let od = required(
                ctx,
                &espan,
                &format!("{f}.outer_diameter"),
                e.outer_diameter,
                "(m)",
            )?;
            let od = positive(ctx, &espan, &format!("{f}.outer_diameter"), od)?;
            if l < MIN_LENGTH_PER_DIAMETER * od {
                return Err(ctx.err(
                    Some(espan),
                    format!("{f}.length"),
                    crate::model::show(l),
                    format!(
                        "is below {MIN_LENGTH_PER_DIAMETER} of its outer diameter ({od} m): a beam \
                         element this short is a disk, not a shaft, and its stiffness (∝ 1/L³) \
                         would swamp the model's; join it to a neighbour or model it as a disk"
                    ),
                ));
            }
            let id = inner_diameter(
                ctx,
                &espan,
                &format!("{f}.inner_diameter"),
                e.inner_diameter,
                od,
            )?;
            let material = match &e.material {
                Some(m) => material(ctx, &espan, &format!("{f}.material"), m)?,
                None => mat,
            };
            let taper = taper(ctx, &espan, &f, e, (od, id))?;
            if let Some(t) = taper
                && l < MIN_LENGTH_PER_DIAMETER * t.outer_diameter
            {
                return Err(ctx.err(
                    Some(espan),
                    format!("{f}.length"),
                    crate::model::show(l),
                    format!(
                        "is below {MIN_LENGTH_PER_DIAMETER} of its right-hand outer diameter \
                         ({} m)",
                        t.outer_diameter
                    ),
                ));
            }
            Segment::Beam(ShaftElement {
                length: l,
                outer_diameter: od,
                inner_diameter: id,
                material,
                shear: true,
                rotary_inertia: true,
                taper,
            })
        }
        ElementKind::BoltedJoint => bolted_joint(ctx, espan, &f, e)?,
    };
    Ok((seg, e.repeat))
}

/// An inner diameter `field` (default 0): at least 0 and below the outer diameter `od`
/// it goes with, m.
fn inner_diameter(
    ctx: &Ctx,
    espan: &std::ops::Range<usize>,
    field: &str,
    value: Option<f64>,
    od: f64,
) -> Result<f64, ScenarioError> {
    let id = non_negative(ctx, espan, field, value.unwrap_or(0.0))?;
    if id >= od {
        return Err(ctx.err(
            Some(espan.clone()),
            field,
            id,
            format!("must be below the outer diameter it goes with ({od} m)"),
        ));
    }
    Ok(id)
}

/// The right-hand diameters of a conical beam (field prefix `f`), whose left-hand ones are
/// `(od, id)`: `None` for a cylinder (neither right-hand field, or both equal to the left).
fn taper(
    ctx: &Ctx,
    espan: &std::ops::Range<usize>,
    f: &str,
    e: &ElementSpec,
    (od, id): (f64, f64),
) -> Result<Option<Taper>, ScenarioError> {
    if e.outer_diameter_right.is_none() && e.inner_diameter_right.is_none() {
        return Ok(None);
    }
    let odr = positive(
        ctx,
        espan,
        &format!("{f}.outer_diameter_right"),
        e.outer_diameter_right.unwrap_or(od),
    )?;
    let idr = inner_diameter(
        ctx,
        espan,
        &format!("{f}.inner_diameter_right"),
        Some(e.inner_diameter_right.unwrap_or(id)),
        odr,
    )?;
    Ok((odr != od || idr != id).then_some(Taper {
        outer_diameter: odr,
        inner_diameter: idr,
    }))
}

/// The sleeve of element `ei` of rotor `rname`, if it has one: a section of the host beam's
/// length and (unless given) material, and whether it adds stiffness.
fn sleeve(
    ctx: &Ctx,
    rname: &str,
    ei: usize,
    es: &toml::Spanned<ElementSpec>,
    seg: &Segment,
) -> Result<Option<(ShaftElement, bool)>, ScenarioError> {
    let espan = es.span();
    let Some(sl) = &es.get_ref().sleeve else {
        return Ok(None);
    };
    let f = format!("{rname}.element[{}].sleeve", ei + 1);
    let Segment::Beam(host) = seg else {
        return Err(ctx.err(
            Some(espan),
            f,
            "",
            "a bolted joint has no section to sleeve; put the sleeve on a beam element",
        ));
    };
    let od = positive(
        ctx,
        &espan,
        &format!("{f}.outer_diameter"),
        sl.outer_diameter,
    )?;
    let id = inner_diameter(
        ctx,
        &espan,
        &format!("{f}.inner_diameter"),
        sl.inner_diameter,
        od,
    )?;
    let material = match &sl.material {
        Some(m) => material(ctx, &espan, &format!("{f}.material"), m)?,
        None => host.material,
    };
    Ok(Some((
        ShaftElement {
            outer_diameter: od,
            inner_diameter: id,
            material,
            taper: None,
            ..*host
        },
        sl.stiffness,
    )))
}

/// A bolted-joint element (field prefix `f`, at `espan`): length, the bilinear law's
/// stiffnesses kθ1 > kθ2 and Φ0, the shear stiffness and the dampings; a beam's fields are
/// refused.
fn bolted_joint(
    ctx: &Ctx,
    espan: std::ops::Range<usize>,
    f: &str,
    e: &ElementSpec,
) -> Result<Segment, ScenarioError> {
    for (name, present) in [
        ("outer_diameter", e.outer_diameter.is_some()),
        ("inner_diameter", e.inner_diameter.is_some()),
        ("outer_diameter_right", e.outer_diameter_right.is_some()),
        ("inner_diameter_right", e.inner_diameter_right.is_some()),
        ("material", e.material.is_some()),
        ("sleeve", e.sleeve.is_some()),
    ] {
        if present {
            return Err(ctx.err(
                Some(espan.clone()),
                format!("{f}.{name}"),
                "",
                "a bolted joint has no section; describe the joined parts as disks",
            ));
        }
    }
    let gap = non_negative(ctx, &espan, &format!("{f}.length"), e.length.unwrap_or(0.0))?;
    let need = |name: &str, v: Option<f64>| -> Result<f64, ScenarioError> {
        let v = required(ctx, &espan, &format!("{f}.{name}"), v, "for a bolted joint")?;
        non_negative(ctx, &espan, &format!("{f}.{name}"), v)
    };
    let ks = need("ks", e.ks)?;
    let k1 = need("k_theta1", e.k_theta1)?;
    let k2 = need("k_theta2", e.k_theta2)?;
    let phi0 = required(
        ctx,
        &espan,
        &format!("{f}.phi0"),
        e.phi0,
        "for a bolted joint (rad)",
    )?;
    let phi0 = positive(ctx, &espan, &format!("{f}.phi0"), phi0)?;
    let cs = non_negative(ctx, &espan, &format!("{f}.cs"), e.cs.unwrap_or(0.0))?;
    let ct = non_negative(
        ctx,
        &espan,
        &format!("{f}.c_theta"),
        e.c_theta.unwrap_or(0.0),
    )?;
    if e.repeat != 1 {
        return Err(ctx.err(
            Some(espan),
            format!("{f}.repeat"),
            e.repeat,
            "a bolted joint cannot be repeated",
        ));
    }
    Ok(Segment::Joint {
        gap,
        joint: BoltedJoint {
            ks,
            k_theta1: k1,
            k_theta2: k2,
            phi0,
            cs,
            c_theta: ct,
        },
    })
}

/// Disk `di` (0-based, its spec `ds`) of rotor `rname` (named `rotor`, with `n_nodes` nodes);
/// `before` are its disks already built (names are unique within a rotor).
fn disk(
    ctx: &Ctx,
    rname: &str,
    rotor: &str,
    (di, ds): (usize, &toml::Spanned<DiskSpec>),
    n_nodes: usize,
    before: &[Disk],
) -> Result<Disk, ScenarioError> {
    let dspan = ds.span();
    let d = ds.get_ref();
    check_name(
        ctx,
        Some(dspan.clone()),
        &format!("{rname}.disk[{}].name", di + 1),
        &d.name,
    )?;
    let f = format!("{rname}.disk[{}]", d.name);
    if d.node == 0 || d.node > n_nodes {
        return Err(ctx.err(
            Some(dspan),
            format!("{f}.node"),
            d.node,
            format!("rotor {rotor} has nodes 1 to {n_nodes}"),
        ));
    }
    if before.iter().any(|o: &Disk| o.name == d.name) {
        return Err(ctx.err(
            Some(dspan),
            format!("{rname}.disk[{}].name", di + 1),
            &d.name,
            "disk names must be unique within a rotor",
        ));
    }
    let mass = positive(ctx, &dspan, &format!("{f}.mass"), d.mass)?;
    let jd = non_negative(ctx, &dspan, &format!("{f}.jd"), d.jd)?;
    let jp = non_negative(ctx, &dspan, &format!("{f}.jp"), d.jp)?;
    let ecc = non_negative(ctx, &dspan, &format!("{f}.eccentricity"), d.eccentricity)?;
    let phase = finite(ctx, &dspan, &format!("{f}.phase_deg"), d.phase_deg)?;
    Ok(Disk {
        name: d.name.clone(),
        node: d.node - 1,
        body: RigidDisk { mass, jd, jp },
        eccentricity: ecc,
        phase: phase.to_radians(),
    })
}

/// A `[rotor.material]` table (field prefix `field`): E, ρ and G (or ν).
fn material(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    field: &str,
    m: &MaterialSpec,
) -> Result<Material, ScenarioError> {
    let e = positive(ctx, span, &format!("{field}.E"), m.e)?;
    let rho = positive(ctx, span, &format!("{field}.rho"), m.rho)?;
    let g = match (m.nu, m.g) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                Some(span.clone()),
                field,
                "",
                "give either nu or G, not both",
            ));
        }
        (None, None) => {
            return Err(ctx.err(
                Some(span.clone()),
                field,
                "",
                "needs nu (Poisson's ratio) or G (shear modulus, Pa)",
            ));
        }
        (Some(nu), None) => {
            if !(nu > -1.0 && nu < 0.5) {
                return Err(ctx.err(
                    Some(span.clone()),
                    format!("{field}.nu"),
                    nu,
                    "Poisson's ratio must lie in (-1, 0.5)",
                ));
            }
            e / (2.0 * (1.0 + nu))
        }
        (None, Some(g)) => positive(ctx, span, &format!("{field}.G"), g)?,
    };
    Ok(Material { e, g, rho })
}

/// A rotor's `[rotor.damping]` table: Rayleigh coefficients or modal ratios.
fn damping(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    rname: &str,
    d: &DampingSpec,
) -> Result<DampingModel, ScenarioError> {
    let f = format!("{rname}.damping");
    match (d.xi1, d.xi2, d.alpha, d.beta) {
        (None, None, None, None) => Ok(DampingModel::None),
        (Some(x1), Some(x2), None, None) => {
            for (n, v) in [("xi1", x1), ("xi2", x2)] {
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    return Err(ctx.err(
                        Some(span.clone()),
                        format!("{f}.{n}"),
                        v,
                        "a damping ratio must lie in [0, 1)",
                    ));
                }
            }
            Ok(DampingModel::Modal { xi1: x1, xi2: x2 })
        }
        (None, None, Some(a), Some(b)) => Ok(DampingModel::Rayleigh {
            alpha: non_negative(ctx, span, &format!("{f}.alpha"), a)?,
            beta: non_negative(ctx, span, &format!("{f}.beta"), b)?,
        }),
        _ => Err(ctx.err(
            Some(span.clone()),
            f,
            "",
            "give either xi1 and xi2 (ratios of the rotor's first two modes) or alpha and beta",
        )),
    }
}

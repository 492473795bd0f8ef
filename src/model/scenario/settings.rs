//! The `[integrator]` and `[record]` tables: Newmark's parameters and the Newton settings,
//! and what a `simulate` run records.

use super::schema::{IntegratorSpec, RecordSpec};
use super::{Ctx, ScenarioError, find_node, positive};
use crate::model::{IntegratorSettings, RecordSettings, Rotor};

/// Checks `[integrator]`: dt and duration positive, γ ≥ ½ and β within the unconditionally
/// stable range, a Newton tolerance and iteration count that can converge.
pub(super) fn integrator(
    ctx: &Ctx,
    it: &IntegratorSpec,
) -> Result<IntegratorSettings, ScenarioError> {
    let whole = 0..0;
    let dt = positive(ctx, &whole, "integrator.dt", it.dt)?;
    let duration = positive(ctx, &whole, "integrator.duration", it.duration)?;
    if !(it.gamma >= 0.5 && it.gamma.is_finite()) {
        return Err(ctx.err(
            None,
            "integrator.gamma",
            it.gamma,
            "Newmark γ must be at least 0.5 (γ = 0.5: no numerical damping)",
        ));
    }
    let beta_min = 0.25 * (it.gamma + 0.5).powi(2);
    if !(it.beta >= beta_min - 1e-12 && it.beta <= 0.5) {
        return Err(ctx.err(
            None,
            "integrator.beta",
            it.beta,
            format!("Newmark β must lie in [(γ+½)²/4, ½] = [{beta_min}, 0.5] for unconditional stability"),
        ));
    }
    if !(it.newton_tol > 0.0 && it.newton_tol < 1e-2) {
        return Err(ctx.err(
            None,
            "integrator.newton_tol",
            it.newton_tol,
            "must lie in (0, 0.01)",
        ));
    }
    if it.max_iterations == 0 {
        return Err(ctx.err(None, "integrator.max_iterations", 0, "must be 1 or more"));
    }
    Ok(IntegratorSettings {
        dt,
        duration,
        gamma: it.gamma,
        beta: it.beta,
        newton_tol: it.newton_tol,
        max_iterations: it.max_iterations,
    })
}

/// Checks `[record]`: the nodes (`ROTOR:NODE`, on `rotors`), the DOF and the stride.
pub(super) fn record(
    ctx: &Ctx,
    spec: &RecordSpec,
    rotors: &[Rotor],
) -> Result<RecordSettings, ScenarioError> {
    let mut record_nodes = Vec::new();
    for s in &spec.nodes {
        let (r, n) = s.split_once(':').ok_or_else(|| {
            ctx.err(
                None,
                "record.nodes",
                format!("\"{s}\""),
                "write nodes as \"ROTOR:NODE\", e.g. \"HP:3\"",
            )
        })?;
        let n: usize = n.trim().parse().map_err(|_| {
            ctx.err(
                None,
                "record.nodes",
                format!("\"{s}\""),
                "the node after ':' must be a whole number",
            )
        })?;
        let node =
            find_node(ctx, rotors, &(0..0), "record.nodes", r.trim(), n).map_err(|mut e| {
                e.line = None;
                e
            })?;
        if record_nodes.contains(&node) {
            return Err(ctx.err(
                None,
                "record.nodes",
                format!("\"{s}\""),
                "listed twice: each node is recorded once (its columns would repeat)",
            ));
        }
        record_nodes.push(node);
    }
    let mut dofs = Vec::new();
    for d in spec
        .dof
        .clone()
        .unwrap_or_else(|| vec!["x".into(), "y".into()])
    {
        let i = ["x", "y", "alpha", "beta"]
            .iter()
            .position(|n| *n == d)
            .ok_or_else(|| {
                ctx.err(
                    None,
                    "record.dof",
                    format!("\"{d}\""),
                    "allowed: \"x\", \"y\", \"alpha\", \"beta\"",
                )
            })?;
        if !dofs.contains(&i) {
            dofs.push(i);
        }
    }
    let stride = spec.stride.unwrap_or(1);
    if stride == 0 {
        return Err(ctx.err(None, "record.stride", 0, "must be 1 or more"));
    }

    Ok(RecordSettings {
        nodes: record_nodes,
        stride,
        dofs,
    })
}

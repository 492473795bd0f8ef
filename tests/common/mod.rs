//! Scenarios shared by several test files.

use rotorscope::model::Model;

/// A shaft with no bearing under gravity: it falls, and a run of it must diverge.
pub fn unsupported_rotor() -> Model {
    rotorscope::model::scenario::parse(
        "free.toml",
        r#"
name = "free"
[gravity]
enabled = true
[[rotor]]
name = "R"
material = { E = 2.1e11, nu = 0.3, rho = 7800.0 }
[[rotor.element]]
length = 0.1
outer_diameter = 0.02
repeat = 2
[integrator]
dt = 1e-3
duration = 1.0
"#,
    )
    .expect("the unsupported-rotor scenario")
}

//! The built-in scenarios: the paper's figures, embedded in the binary.

/// `(name, what it shows, TOML text)` of every built-in scenario.
pub const SCENARIOS: &[(&str, &str, &str)] = &[
    ("paper/fig01a", "Fig. 1 (left): one cylinder in a uniform flow", include_str!("../scenarios/paper/fig01a.toml")),
    ("paper/fig01b", "Fig. 1 (right): one cylinder in a sink flow", include_str!("../scenarios/paper/fig01b.toml")),
    ("paper/fig02", "Fig. 2: three obstacles, uniform flow and a sink as the goal", include_str!("../scenarios/paper/fig02.toml")),
    ("paper/fig04a", "Fig. 4 (a): circulation C < 2aU, stagnation points on the body", include_str!("../scenarios/paper/fig04a.toml")),
    ("paper/fig04b", "Fig. 4 (b): C = 2aU, one double stagnation point", include_str!("../scenarios/paper/fig04b.toml")),
    ("paper/fig04c", "Fig. 4 (c): C > 2aU, the stagnation point leaves the body", include_str!("../scenarios/paper/fig04c.toml")),
];

/// The text of the built-in scenario `name`.
pub fn get(name: &str) -> Option<&'static str> {
    let name = name.strip_suffix(".toml").unwrap_or(name);
    SCENARIOS.iter().find(|(n, _, _)| *n == name).map(|(_, _, t)| *t)
}

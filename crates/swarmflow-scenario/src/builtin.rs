//! The built-in scenarios: the paper's figures, embedded in the binary.

/// `(name, what it shows, TOML text)` of every built-in scenario.
pub const SCENARIOS: &[(&str, &str, &str)] = &[
    (
        "paper/fig01a",
        "Fig. 1 (left): one cylinder in a uniform flow",
        include_str!("../scenarios/paper/fig01a.toml"),
    ),
    (
        "paper/fig01b",
        "Fig. 1 (right): one cylinder in a sink flow",
        include_str!("../scenarios/paper/fig01b.toml"),
    ),
    (
        "paper/fig02",
        "Fig. 2: three obstacles, uniform flow and a sink as the goal",
        include_str!("../scenarios/paper/fig02.toml"),
    ),
    (
        "paper/fig03a",
        "Fig. 3 (left): a robot stuck on a stagnation point",
        include_str!("../scenarios/paper/fig03a.toml"),
    ),
    (
        "paper/fig03b",
        "Fig. 3 (right): the escape vortex frees it",
        include_str!("../scenarios/paper/fig03b.toml"),
    ),
    (
        "paper/fig04a",
        "Fig. 4 (a): circulation C < 2aU, stagnation points on the body",
        include_str!("../scenarios/paper/fig04a.toml"),
    ),
    (
        "paper/fig04b",
        "Fig. 4 (b): C = 2aU, one double stagnation point",
        include_str!("../scenarios/paper/fig04b.toml"),
    ),
    (
        "paper/fig04c",
        "Fig. 4 (c): C > 2aU, the stagnation point leaves the body",
        include_str!("../scenarios/paper/fig04c.toml"),
    ),
    (
        "paper/fig07",
        "Fig. 7: simple superposition of flow and swarm",
        include_str!("../scenarios/paper/fig07.toml"),
    ),
    (
        "paper/fig08",
        "Fig. 8: superposition with switching",
        include_str!("../scenarios/paper/fig08.toml"),
    ),
    (
        "paper/fig09",
        "Fig. 9: repellent obstacle profiles",
        include_str!("../scenarios/paper/fig09.toml"),
    ),
    (
        "paper/fig10",
        "Fig. 10: line-of-sight connectivity, five obstacles",
        include_str!("../scenarios/paper/fig10.toml"),
    ),
    (
        "paper/fig10all",
        "Figs. 10-11 comparison: the same starts, all connected",
        include_str!("../scenarios/paper/fig10all.toml"),
    ),
    (
        "paper/fig11",
        "Fig. 11: random connectivity, five obstacles",
        include_str!("../scenarios/paper/fig11.toml"),
    ),
    (
        "paper/moving",
        "Ours, beyond the paper: a swarm crossing the paths of two moving obstacles",
        include_str!("../scenarios/paper/moving.toml"),
    ),
];

/// The text of the built-in scenario `name`.
pub fn get(name: &str) -> Option<&'static str> {
    let name = name.strip_suffix(".toml").unwrap_or(name);
    SCENARIOS.iter().find(|(n, _, _)| *n == name).map(|(_, _, t)| *t)
}

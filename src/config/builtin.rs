//! The built-in scenarios: the files of `assets/scenarios/`, embedded so that `pixytrack run`
//! works from any folder.

/// The scenario files shipped in `assets/scenarios/`, embedded so that `pixytrack run` works
/// from any folder. `(name, TOML text)`.
pub const BUILTIN_SCENARIOS: &[(&str, &str)] = &[
    (
        "paper-fig5",
        include_str!("../../assets/scenarios/paper-fig5.toml"),
    ),
    (
        "paper-fig9",
        include_str!("../../assets/scenarios/paper-fig9.toml"),
    ),
    (
        "paper-fig10",
        include_str!("../../assets/scenarios/paper-fig10.toml"),
    ),
    (
        "paper-fig11",
        include_str!("../../assets/scenarios/paper-fig11.toml"),
    ),
    (
        "paper-inside",
        include_str!("../../assets/scenarios/paper-inside.toml"),
    ),
    (
        "paper-far",
        include_str!("../../assets/scenarios/paper-far.toml"),
    ),
    (
        "slip-patch",
        include_str!("../../assets/scenarios/slip-patch.toml"),
    ),
    (
        "low-friction",
        include_str!("../../assets/scenarios/low-friction.toml"),
    ),
];

/// The names of the built-in scenarios, in the order of [`BUILTIN_SCENARIOS`].
pub fn names() -> Vec<&'static str> {
    BUILTIN_SCENARIOS.iter().map(|(n, _)| *n).collect()
}

/// The TOML text of the built-in scenario `name`, if there is one.
pub fn text(name: &str) -> Option<&'static str> {
    BUILTIN_SCENARIOS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
}

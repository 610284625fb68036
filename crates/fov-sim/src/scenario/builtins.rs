//! The built-in scenarios, embedded in the binary.

use super::Scenario;

/// Built-in scenarios: (name, TOML).
pub const BUILTINS: &[(&str, &str)] = &[
    ("paper", include_str!("../../scenarios/paper.toml")),
    (
        "paper-nominal",
        include_str!("../../scenarios/paper-nominal.toml"),
    ),
    (
        "paper-adaptive",
        include_str!("../../scenarios/paper-adaptive.toml"),
    ),
    (
        "paper-relative",
        include_str!("../../scenarios/paper-relative.toml"),
    ),
    (
        "paper-detector",
        include_str!("../../scenarios/paper-detector.toml"),
    ),
    (
        "paper-seed-observer",
        include_str!("../../scenarios/paper-seed-observer.toml"),
    ),
    (
        "adaptive-diamond",
        include_str!("../../scenarios/adaptive-diamond.toml"),
    ),
    ("matlab-n5", include_str!("../../scenarios/matlab-n5.toml")),
    ("matlab-n4", include_str!("../../scenarios/matlab-n4.toml")),
    ("matlab-n3", include_str!("../../scenarios/matlab-n3.toml")),
];

/// The TOML text of a built-in.
pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|b| b.0 == name).map(|b| b.1)
}

/// Names and one-line descriptions of the built-ins.
pub fn builtin_list() -> Vec<(&'static str, String)> {
    BUILTINS
        .iter()
        .map(|(name, text)| {
            let s: Scenario = toml::from_str(text).expect("built-in scenarios parse");
            (*name, s.description)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_validates_and_builds() {
        for (name, _) in BUILTINS {
            let s = Scenario::builtin(name).unwrap();
            let b = s.build().unwrap();
            assert_eq!(b.name, *name);
            assert!(b.steps >= 1);
            assert!(b.warnings.is_empty(), "{name}: {:?}", b.warnings);
        }
    }
}

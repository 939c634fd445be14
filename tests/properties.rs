//! Property tests with kdray's own kit: hostile soups of 1 to 3,000
//! triangles, rays aimed at them, and any valid configuration.

use kdray::build::{BuildConfig, Builder};
use kdray::testing::{assert_tree_matches_brute_force, build_config, rays_for, soup};
use proptest::prelude::*;

/// Cases per property: `PROPTEST_CASES` when set, else 48, or 256 in the
/// full campaign (`KDRAY_TEST_FULL`, as `.ci/run` sets it).
fn cases() -> u32 {
    let full = std::env::var_os("KDRAY_TEST_FULL").is_some_and(|v| v != "0");
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|c| c.parse().ok())
        .unwrap_or(if full { 256 } else { 48 })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn serial_trees_match_brute_force(
        (mesh, rays) in soup(1..3000).prop_flat_map(|m| (Just(m.clone()), rays_for(m, 300)))
    ) {
        let tree = Builder::new(BuildConfig::default().with_threads(1)).build(&mesh).unwrap();
        assert_tree_matches_brute_force(&mesh, &tree, &rays);
    }

    #[test]
    fn any_config_matches_brute_force(
        (mesh, rays) in soup(1..1500).prop_flat_map(|m| (Just(m.clone()), rays_for(m, 200))),
        config in build_config(),
    ) {
        let tree = Builder::new(config).build(&mesh).unwrap();
        assert_tree_matches_brute_force(&mesh, &tree, &rays);
    }
}

//! Property tests with kdray's own kit: hostile soups of 1 to 3,000
//! triangles, rays aimed at them, and any valid configuration.

use kdray::build::{BuildConfig, Builder};
use kdray::testing::{assert_tree_matches_brute_force, build_config, rays_for, soup};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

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

//! The `cargo fuzz` crate: the target bodies of `mmpipe-fuzz-targets`, with
//! every shipped plugin linked in as a Rust library (their `linked` feature
//! leaves out the unmangled entry symbols that would collide) and registered
//! through its `mmpipe_linked_entry`, so coverage reaches the operators.

use mmpipe_host::Registry;
use mmpipe_plugin_api::abi::EntryFn;
use std::sync::OnceLock;

/// Every shipped plugin, linked in.
pub fn registry() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(|| {
        let plugins: [(&str, EntryFn); 11] = [
            ("io", mmpipe_io::mmpipe_linked_entry),
            ("filters", mmpipe_filters::mmpipe_linked_entry),
            ("morphology", mmpipe_morphology::mmpipe_linked_entry),
            ("distance", mmpipe_distance::mmpipe_linked_entry),
            ("pointwise", mmpipe_pointwise::mmpipe_linked_entry),
            ("segmentation", mmpipe_segmentation::mmpipe_linked_entry),
            ("planning", mmpipe_planning::mmpipe_linked_entry),
            ("geodesic", mmpipe_geodesic::mmpipe_linked_entry),
            ("thinning", mmpipe_thinning::mmpipe_linked_entry),
            ("edges", mmpipe_edges::mmpipe_linked_entry),
            ("synth", mmpipe_synth::mmpipe_linked_entry),
        ];
        let mut registry = Registry::default();
        for (name, entry) in plugins {
            registry.add_linked(name, entry);
        }
        assert!(
            registry.errors.is_empty(),
            "linked plugins refused: {:?}",
            registry.errors
        );
        assert_eq!(registry.plugins.len(), 8, "every linked plugin registers");
        registry
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_linked_registry_has_every_plugin() {
        let registry = super::registry();
        assert_eq!(registry.providers("gaussian").len(), 1);
        assert_eq!(registry.providers("landmap").len(), 1);
    }
}

//! Which shipped plugin provides which operator.
//!
//! The host loads whatever plugins it finds and knows nothing about them in
//! advance; this table exists only for error messages. When a pipeline (or
//! `--input`, which adds a `load` node) uses an operator that no loaded
//! plugin provides, the user is told which of mmpipe's own plugins has it,
//! which crate builds it, and where plugins were looked for, instead of just
//! "unknown operator". A test checks the table against the shipped plugins.

/// A plugin that ships with mmpipe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShippedPlugin {
    /// The plugin's name (`mmpipe plugins`).
    pub name: &'static str,
    /// The crate that builds it (a dev-dependency to add in a plugin's tests).
    pub crate_name: &'static str,
    /// Its operators.
    pub operators: &'static [&'static str],
}

/// The plugins in `plugins/`.
pub const SHIPPED: &[ShippedPlugin] = &[
    ShippedPlugin {
        name: "distance",
        crate_name: "mmpipe-distance",
        operators: &["delta_p", "distance_transform"],
    },
    ShippedPlugin {
        name: "edges",
        crate_name: "mmpipe-edges",
        operators: &["canny", "sobel"],
    },
    ShippedPlugin {
        name: "filters",
        crate_name: "mmpipe-filters",
        operators: &["gaussian", "variance"],
    },
    ShippedPlugin {
        name: "io",
        crate_name: "mmpipe-io",
        operators: &["load", "save"],
    },
    ShippedPlugin {
        name: "morphology",
        crate_name: "mmpipe-morphology",
        operators: &[
            "blackhat",
            "closing",
            "dilate",
            "erode",
            "gradient",
            "laplacian",
            "opening",
            "tophat",
        ],
    },
    ShippedPlugin {
        name: "geodesic",
        crate_name: "mmpipe-geodesic",
        operators: &["fill_holes", "h_maxima", "h_minima", "hysteresis", "reconstruct"],
    },
    ShippedPlugin {
        name: "planning",
        crate_name: "mmpipe-planning",
        operators: &[
            "astar",
            "hill_climb",
            "landmap",
            "load_map",
            "load_occupancy",
            "render_3d",
            "render_path",
            "save_path",
            "scenario",
            "warp_perspective",
            "weighted_planner",
        ],
    },
    ShippedPlugin {
        name: "pointwise",
        crate_name: "mmpipe-pointwise",
        operators: &["combine", "invert", "threshold"],
    },
    ShippedPlugin {
        name: "segmentation",
        crate_name: "mmpipe-segmentation",
        operators: &["binarize_symbols", "boundary", "symbol_map", "zero_crossings"],
    },
    ShippedPlugin {
        name: "thinning",
        crate_name: "mmpipe-thinning",
        operators: &["skeletonize", "thin"],
    },
    ShippedPlugin {
        name: "synth",
        crate_name: "mmpipe-synth",
        operators: &["room", "scene"],
    },
];

/// The shipped plugin that provides operator `op`, if any.
pub fn shipped_provider(op: &str) -> Option<&'static ShippedPlugin> {
    SHIPPED.iter().find(|p| p.operators.contains(&op))
}

/// The file name of a plugin crate's shared library on this platform
/// (`libmmpipe_io.so`).
pub fn library_file(crate_name: &str) -> String {
    format!(
        "{}{}{}",
        std::env::consts::DLL_PREFIX,
        crate_name.replace('-', "_"),
        std::env::consts::DLL_SUFFIX
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_operator_has_one_provider() {
        let mut all: Vec<&str> = SHIPPED.iter().flat_map(|p| p.operators.iter().copied()).collect();
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n, "an operator listed twice");
        assert_eq!(shipped_provider("load").unwrap().name, "io");
        assert!(library_file("mmpipe-io").contains("mmpipe_io"));
    }
}

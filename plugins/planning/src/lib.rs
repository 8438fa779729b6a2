//! # mmpipe-planning
//!
//! Vision-based path planning, Section 3 of the reference paper, as mmpipe
//! operators:
//!
//! | operator | what | paper |
//! |---|---|---|
//! | `landmap` | grey level rising with the number of obstacle dilations needed to reach a pixel | Table 1, Table 3 step 5 |
//! | `hill_climb` | climb the land map to its 3×3 maximum while not descending | Table 2 |
//! | `weighted_planner` | steepest ascent of `L(q)·exp(a·(‖p−g‖ − ‖q−g‖))` | Eq. 3 |
//! | `astar` | complete, clearance-aware shortest paths | beyond the paper |
//! | `warp_perspective` | perspective correction from four point pairs | Section 3.4 |
//! | `load_map`, `load_occupancy`, `scenario` | Moving AI and ROS map_server maps | — |
//! | `render_path`, `render_3d` | path overlays (Figs. 3, 5) and the 3-D view (Fig. 2) | — |
//!
//! Why it is built this way:
//!
//! * The land map is a distance transform in the structuring element's own
//!   metric ([`landmap`]): the paper's iterated dilation costs one image
//!   pass per grey level, the transform a fixed handful of passes, and both
//!   give the same pixels (a property test holds the fast kernels to the
//!   literal algorithm, which stays in the crate as the reference).
//! * The paper's planners are local and may stop short of the goal; that is
//!   their documented behaviour (Fig. 5), reproduced exactly ([`weighted`],
//!   [`hill`]), and a complete planner ([`astar`]) sits beside them for a
//!   robot that must arrive.
//! * Every planner shares one move rule ([`grid`]: 8-connected, no corner
//!   cutting, row-major tie order) and one path format ([`path`]), so their
//!   results compare and render alike.
//! * Semantics follow `SPEC.md` where it speaks and are written into each
//!   operator's schema where it does not; the fixtures computed
//!   independently with numpy (`shared/fixtures`) are matched exactly.
//!
//! Kernels take a [`Parallel`](mmpipe_plugin_api::parallel::Parallel)
//! instead of the host context, so benchmarks and tests run them without a
//! host, and every parallel split is fixed by the image size: results never
//! depend on the thread count.
#![forbid(unsafe_code)]

pub mod astar;
pub mod grid;
pub mod hill;
pub mod landmap;
pub mod maps;
pub mod path;
pub mod render;
pub mod save;
pub mod warp;
pub mod weighted;

#[cfg(test)]
mod fixtures;
#[cfg(test)]
mod scen_tests;
#[cfg(test)]
mod testutil;

mmpipe_plugin_api::export_plugin! {
    name: "planning",
    version: env!("CARGO_PKG_VERSION"),
    operators: [
        landmap::Landmap,
        hill::HillClimb,
        weighted::WeightedPlanner,
        astar::AStar,
        warp::WarpPerspective,
        maps::LoadMap,
        maps::LoadOccupancy,
        maps::Scenario,
        render::RenderPath,
        render::Render3d,
        save::SavePath,
    ],
    unmangled_entry_unless: "linked",
}

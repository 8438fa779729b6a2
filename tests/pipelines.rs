//! Every shipped pipeline validates, runs end to end, and matches its
//! reviewed snapshot: the resolved graph (operators, plugins, every
//! parameter with its default, edges, the sweep) and digests of every file
//! it writes (decoded pixels for images, bytes otherwise, Markdown tables
//! verbatim). This is the `mmpipe-testing` crate used as a user would; a
//! pipeline added to `pipelines/` is picked up without editing this file.

#[test]
fn shipped_pipelines_match_their_snapshots() {
    mmpipe_testing::assert_pipeline_snapshots!("pipelines");
}

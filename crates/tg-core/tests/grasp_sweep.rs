//! The grasp sweep of `examples/grasp_sweep.rs` at a small N: every built-in object and
//! every shared mesh (when `../shared/meshes` exists) grasped by the Barrett hand from
//! random unbiased pregrasps, without a panic or an error, with some ok grasps on each.

#[allow(dead_code)]
#[path = "../examples/grasp_sweep.rs"]
mod sweep;

/// Grasps per built-in object and per shared mesh: small enough for a debug build (the
/// shared meshes are large, so they get fewer), large enough to find an ok grasp.
const N: usize = 30;
const N_SHARED: usize = 12;

#[test]
fn every_object_is_grasped_without_panic_or_error() {
    if sweep::shared_meshes().is_none() {
        eprintln!(
            "no shared mesh folder (../shared/meshes or $TGRASP_SHARED_MESHES): built-in objects only"
        );
    }
    let all = sweep::sweep_all(N, N_SHARED, 7, |_| {});
    assert!(all.len() >= tg_core::objects::catalogue().len());
    let mut bad = Vec::new();
    for t in &all {
        let counted: usize = t.status.iter().sum::<usize>() + t.errors + t.panics;
        assert_eq!(counted, t.n, "{}", t.name);
        if t.setup_error.is_some() || t.panics > 0 || t.errors > 0 || t.status[0] == 0 {
            bad.push(sweep::row(t));
        }
    }
    assert!(
        bad.is_empty(),
        "objects failing the sweep:\n{}",
        bad.join("\n")
    );
}

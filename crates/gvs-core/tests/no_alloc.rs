//! A solve into a reused workspace allocates nothing after the first call
//! (a counting global allocator proves it), so a controller can loop on it.

use gvs_core::kinematics::PointLoad;
use gvs_core::{solve_statics, Model, SolveOptions, StaticsInput, Workspace};
use nalgebra::Vector3;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn warm_solves_allocate_nothing() {
    let model = Model::from_toml_str(include_str!("../robots/rdsr_2module.toml")).unwrap();
    let mut ws = Workspace::new(&model);
    let loads = [PointLoad::at(&model, model.length, Vector3::new(0.0, 1.0, 2.0), Vector3::zeros()).unwrap()];
    let opts = SolveOptions::default();
    let mut act = model.actuation_from_rod_lengths(&[0.15, 0.163, 0.163, 0.319, 0.313, 0.319]).unwrap();
    // First call: cold, may size internal buffers.
    solve_statics(
        &model,
        &mut ws,
        &StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity },
        false,
        &opts,
    )
    .unwrap();
    let mut counts = Vec::new();
    for step in 0..20 {
        act[0] += 2e-4;
        act[4] -= 1e-4;
        let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let report = solve_statics(&model, &mut ws, &input, true, &opts).unwrap();
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        counts.push(after - before);
        assert!(report.iterations >= 1, "step {step} did no work");
    }
    // A cold solve into the same workspace allocates nothing either.
    let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    solve_statics(&model, &mut ws, &input, false, &opts).unwrap();
    counts.push(ALLOCATIONS.load(Ordering::SeqCst) - before);
    assert!(counts.iter().all(|&c| c == 0), "allocations per solve: {counts:?}");
}

//! The memory check's count of the gradient step's buffers is what they take: the bytes
//! `HiuSac::new` and the batch allocate, counted by a global allocator, grow with the batch
//! by exactly `bytes_per_batch_row` per row.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use hiu_algo::{Batch, HiuSac};
use hiu_config::Hyper;
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::Rng;

/// The system allocator, counting the bytes it hands out.
struct Counting;

static ALLOCATED: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATED.fetch_add(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded as received.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded as received.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Bytes allocated to build the agent and a batch of `rows` for `policy`.
fn allocated_for(policy: &PolicyNet, rows: usize) -> usize {
    let before = ALLOCATED.load(Ordering::Relaxed);
    let agent = HiuSac::<f32>::new(policy.clone(), rows, Hyper::default(), &mut Rng::new(1));
    let batch = Batch::<f32>::new(rows, policy.obs_dim, policy.action_dim, agent.n_tasks());
    let bytes = ALLOCATED.load(Ordering::Relaxed) - before;
    drop((agent, batch));
    bytes
}

#[test]
fn the_step_buffers_grow_by_bytes_per_batch_row() {
    // One test in this file: the counter is global, and another test's allocations would
    // land in it.
    let shapes = [
        // Navigation2D's sizes, HIU-SAC with two composable tasks.
        PolicyNet::new(2, 2, 64, 2, Some(Composition::WeightedSum)).unwrap(),
        // TrayBalance's with HIUSAC-2, and single-task SAC.
        PolicyNet::new(23, 7, 256, 2, Some(Composition::Product)).unwrap(),
        PolicyNet::new(17, 3, 128, 0, None).unwrap(),
    ];
    for policy in &shapes {
        let per_row = HiuSac::<f32>::bytes_per_batch_row(policy);
        let (small, large) = (allocated_for(policy, 64), allocated_for(policy, 256));
        println!(
            "{} obs, hidden {}: {per_row} bytes per row",
            policy.obs_dim, policy.hidden
        );
        assert_eq!(large - small, 192 * per_row);
    }
}

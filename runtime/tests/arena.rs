//! The chunk allocators: LIFO release, growth only when full, reuse after
//! reset.

use kdray_runtime::{ChunkPool, ChunkStack};

#[test]
fn lifo_release_reuses_the_same_elements() {
    let mut stack = ChunkStack::<u32>::new(100);
    let a = stack.alloc(10);
    stack.get_mut(a).fill(1);
    let b = stack.alloc(20);
    stack.get_mut(b).fill(2);
    assert_eq!(stack.used(), 30);
    stack.release(b);
    let c = stack.alloc(20);
    assert_eq!(c, b, "a released span is handed out again");
    assert_eq!(stack.get(c), &[2; 20][..], "alloc returns stale values");
    stack.release(c);
    stack.release(a);
    assert_eq!(
        (stack.used(), stack.peak_used(), stack.chunk_count()),
        (0, 30, 1)
    );
    stack.reset_peak();
    assert_eq!(stack.peak_used(), 0);
}

#[test]
#[cfg(debug_assertions)]
#[should_panic(expected = "not the most recent live allocation")]
fn out_of_order_release_panics_in_debug() {
    let mut stack = ChunkStack::<u32>::new(100);
    let a = stack.alloc(10);
    let _b = stack.alloc(10);
    stack.release(a);
}

#[test]
#[cfg(debug_assertions)]
#[should_panic(expected = "not the most recent live allocation")]
fn shrinking_an_older_span_panics_in_debug() {
    let mut stack = ChunkStack::<u32>::new(100);
    let mut a = stack.alloc(10);
    let _b = stack.alloc(10);
    stack.shrink(&mut a, 5);
}

#[test]
fn chunks_are_added_only_when_full() {
    let mut stack = ChunkStack::<u32>::new(1000);
    assert_eq!(
        (stack.chunk_count(), stack.capacity_bytes()),
        (0, 0),
        "new allocates nothing"
    );
    let spans: Vec<_> = (0..10).map(|_| stack.alloc(100)).collect();
    assert_eq!(
        stack.chunk_count(),
        1,
        "ten 100-element spans fill one 1000-element chunk"
    );
    let next = stack.alloc(1);
    assert_eq!(
        stack.chunk_count(),
        2,
        "the 1001st element needs a new chunk"
    );
    // A request larger than the chunk length gets a chunk of its own size.
    let big = stack.alloc(5000);
    assert_eq!(stack.chunk_count(), 3);
    assert_eq!(stack.capacity_bytes(), (1000 + 1000 + 5000) * 4);
    assert_eq!(stack.get(big).len(), 5000);
    // Releasing steps back into earlier chunks.
    stack.release(big);
    stack.release(next);
    for span in spans.into_iter().rev() {
        stack.release(span);
    }
    assert_eq!(stack.used(), 0);
}

/// One "frame": a left-first recursion that allocates a worst-case list per
/// child, shrinks it, recurses and releases in LIFO order.
fn frame(stack: &mut ChunkStack<u32>, nodes: &mut ChunkPool<[u32; 2]>, prims: usize) -> u64 {
    fn recurse(
        stack: &mut ChunkStack<u32>,
        nodes: &mut ChunkPool<[u32; 2]>,
        list: kdray_runtime::Span,
        depth: u32,
    ) -> u64 {
        nodes.push([depth, list.len() as u32]);
        if list.len() <= 4 || depth > 20 {
            return stack.get(list).iter().map(|&p| u64::from(p)).sum::<u64>();
        }
        let pivot = {
            let items = stack.get(list);
            (items.iter().map(|&p| u64::from(p)).sum::<u64>() / items.len() as u64) as u32
        };
        let mut left = stack.alloc(list.len());
        let (read, write) = stack.read_write(list, left);
        let mut n = 0;
        for &p in read.iter().filter(|&&p| p <= pivot) {
            write[n] = p;
            n += 1;
        }
        stack.shrink(&mut left, n);
        let sum_left = recurse(stack, nodes, left, depth + 1);
        stack.release(left);
        let mut right = stack.alloc(list.len());
        let (read, write) = stack.read_write(list, right);
        let mut n = 0;
        for &p in read.iter().filter(|&&p| p > pivot) {
            write[n] = p;
            n += 1;
        }
        stack.shrink(&mut right, n);
        let sum_right = recurse(stack, nodes, right, depth + 1);
        stack.release(right);
        sum_left + sum_right
    }
    let root = stack.alloc(prims);
    for (i, p) in stack.get_mut(root).iter_mut().enumerate() {
        *p = (i as u32).wrapping_mul(2_654_435_761) % 100_000;
    }
    let expected: u64 = stack.get(root).iter().map(|&p| u64::from(p)).sum();
    let sum = recurse(stack, nodes, root, 0);
    assert_eq!(sum, expected);
    stack.release(root);
    sum
}

#[test]
fn after_reset_a_same_sized_workload_adds_no_chunk() {
    let mut stack = ChunkStack::<u32>::new(4096);
    let mut nodes = ChunkPool::new(8);
    frame(&mut stack, &mut nodes, 20_000);
    let (chunks, bytes, node_chunks, node_count) = (
        stack.chunk_count(),
        stack.capacity_bytes(),
        nodes.chunk_count(),
        nodes.len(),
    );
    assert!(
        chunks > 1 && node_chunks > 1,
        "the workload spans several chunks"
    );
    for _ in 0..3 {
        stack.reset();
        nodes.reset();
        assert!(nodes.is_empty());
        frame(&mut stack, &mut nodes, 20_000);
        assert_eq!(
            (stack.chunk_count(), stack.capacity_bytes()),
            (chunks, bytes)
        );
        assert_eq!(
            (nodes.chunk_count(), nodes.len()),
            (node_chunks, node_count)
        );
    }
}

#[test]
fn read_write_works_across_chunks() {
    let mut stack = ChunkStack::<u32>::new(8);
    let a = stack.alloc(6);
    stack.get_mut(a).copy_from_slice(&[1, 2, 3, 4, 5, 6]);
    let b = stack.alloc(6); // does not fit: the next chunk
    let (read, write) = stack.read_write(a, b);
    write.copy_from_slice(read);
    assert_eq!(stack.get(b), &[1, 2, 3, 4, 5, 6]);
    // And the other way round (the write span in the earlier chunk).
    let (read, write) = stack.read_write(b, a);
    write[0] = read[5];
    assert_eq!(stack.get(a)[0], 6);
    // Within one chunk, write span first.
    stack.release(b);
    let c = stack.alloc(2);
    let (read, write) = stack.read_write(c, a);
    write[1] = read.len() as u32;
    assert_eq!(stack.get(a)[1], 2);
}

#[test]
#[should_panic(expected = "the spans overlap")]
fn read_write_of_overlapping_spans_panics() {
    let mut stack = ChunkStack::<u32>::new(8);
    let a = stack.alloc(4);
    let _ = stack.read_write(a, a);
}

#[test]
fn shrink_gives_back_the_tail() {
    let mut stack = ChunkStack::<u32>::new(64);
    let mut a = stack.alloc(40);
    stack.shrink(&mut a, 10);
    assert_eq!((a.len(), stack.used()), (10, 10));
    let b = stack.alloc(54);
    assert_eq!(stack.chunk_count(), 1, "the shrunk tail is reused");
    stack.release(b);
    stack.release(a);
}

#[test]
fn a_list_shrunk_to_nothing_in_a_fresh_chunk_leaves_the_one_below_on_top() {
    // A left-first build: a parent's list fills most of chunk 0, its
    // child's worst-case list opens chunk 1 and the splitting pass writes
    // nothing into it. The parent's list is then the most recent live
    // allocation (a debug build checks each release below).
    let mut stack = ChunkStack::<u32>::new(64);
    let a = stack.alloc(40);
    let mut b = stack.alloc(40);
    assert_eq!(stack.chunk_count(), 2);
    stack.shrink(&mut b, 0);
    let c = stack.alloc(10);
    stack.get_mut(c).fill(7);
    assert_eq!(stack.get(a).len() + stack.get(c).len(), stack.used());
    stack.release(c);
    stack.release(b);
    stack.release(a);
    assert_eq!((stack.used(), stack.chunk_count()), (0, 2));
    // And the same with the empty list released first.
    let a = stack.alloc(40);
    let mut b = stack.alloc(40);
    stack.shrink(&mut b, 0);
    stack.release(b);
    stack.release(a);
    assert_eq!(stack.used(), 0);
}

#[test]
#[should_panic(expected = "exceeds")]
fn shrink_cannot_grow() {
    let mut stack = ChunkStack::<u32>::new(64);
    let mut a = stack.alloc(4);
    stack.shrink(&mut a, 5);
}

#[test]
fn chunk_pool_grows_by_whole_chunks_and_keeps_them() {
    let mut pool = ChunkPool::<u64>::new(4);
    assert_eq!(pool.chunk_count(), 0);
    for i in 0..16 {
        assert_eq!(pool.push(i), i as usize);
    }
    assert_eq!(pool.chunk_count(), 1, "16 elements fill one 2^4 chunk");
    pool.push(16);
    assert_eq!(pool.chunk_count(), 2);
    assert_eq!(
        pool.iter().copied().collect::<Vec<_>>(),
        (0..17).collect::<Vec<_>>()
    );
    *pool.get_mut(3) = 99;
    assert_eq!(*pool.get(3), 99);
    pool.reset();
    assert_eq!((pool.len(), pool.chunk_count()), (0, 2));
    for i in 0..32 {
        pool.push(i);
    }
    assert_eq!(pool.chunk_count(), 2, "32 elements fit the two kept chunks");
    assert_eq!(pool.capacity_bytes(), 2 * 16 * 8);
}

#[test]
#[should_panic(expected = "out of bounds")]
fn chunk_pool_get_past_len_panics() {
    let mut pool = ChunkPool::<u8>::new(4);
    pool.push(1);
    pool.reset();
    let _ = pool.get(0);
}

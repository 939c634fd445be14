//! A hint to the memory system: start loading a value that a loop will
//! read soon, so that its cache miss overlaps the work before it (the
//! builders read primitive boxes through index lists, addresses the
//! hardware prefetcher cannot guess).

/// Ask for the cache line holding `value` to be loaded into every cache
/// level. Only a hint: it changes no value and costs one instruction; on
/// targets other than x86_64 it does nothing.
///
/// ```
/// let boxes = vec![[0.0f32; 8]; 1000];
/// let order = [7usize, 900, 3, 512];
/// let mut sum = 0.0;
/// for (i, &b) in order.iter().enumerate() {
///     if let Some(&next) = order.get(i + 1) {
///         kdray_runtime::prefetch(&boxes[next]);
///     }
///     sum += boxes[b][0];
/// }
/// assert_eq!(sum, 0.0);
/// ```
#[inline(always)]
pub fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: `_mm_prefetch` needs SSE, which every x86_64 CPU has (it
        // is in the target's baseline features), and it reads no memory
        // architecturally and cannot fault, whatever the address; here
        // the address is even that of a live reference.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((value as *const T).cast::<i8>()) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

//! A stack of `Copy` values in a fixed array whose slots stay uninitialised
//! until pushed: the traversal stacks, made once per ray or packet, where
//! zeroing the whole array (780 bytes a ray, 9 KiB a packet) was a
//! measurable share of a query.

use std::mem::MaybeUninit;

/// At most `N` values of `T`, last in first out; pushing onto a full stack
/// panics (an index out of bounds), as an array stack would.
///
/// ```
/// let mut s = kdray_runtime::FixedStack::<u32, 4>::new();
/// s.push(1);
/// s.push(2);
/// assert_eq!((s.len(), s.pop(), s.pop(), s.pop()), (2, Some(2), Some(1), None));
/// assert!(s.is_empty());
/// ```
pub struct FixedStack<T: Copy, const N: usize> {
    entries: [MaybeUninit<T>; N],
    len: usize,
}

impl<T: Copy, const N: usize> FixedStack<T, N> {
    /// An empty stack (nothing is written to its slots).
    #[inline(always)]
    pub fn new() -> Self {
        FixedStack {
            entries: [const { MaybeUninit::uninit() }; N],
            len: 0,
        }
    }

    /// Pushes `value`; panics when the stack holds `N` values already.
    #[inline(always)]
    pub fn push(&mut self, value: T) {
        self.entries[self.len].write(value);
        self.len += 1;
    }

    /// The most recently pushed value not yet popped.
    #[inline(always)]
    pub fn pop(&mut self) -> Option<T> {
        self.len = self.len.checked_sub(1)?;
        // SAFETY: every slot below the old `len` was written by `push`
        // (which writes slot `len`, then increments it; a panic on a full
        // stack leaves `len` as it was) and has not been popped since, as
        // `pop` is the only other place `len` changes; `T` is `Copy`, so
        // reading it out leaves nothing to drop twice.
        Some(unsafe { self.entries[self.len].assume_init_read() })
    }

    /// How many values the stack holds.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the stack holds no value.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl<T: Copy, const N: usize> Default for FixedStack<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::FixedStack;

    #[test]
    fn stack_pops_what_was_pushed_last_first() {
        let mut s = FixedStack::<[u64; 3], 5>::new();
        for round in 0..3u64 {
            for k in 0..5 {
                s.push([round, k, k * k]);
            }
            assert_eq!(s.len(), 5);
            for k in (2..5).rev() {
                assert_eq!(s.pop(), Some([round, k, k * k]));
            }
            s.push([9, 9, 9]);
            assert_eq!(s.pop(), Some([9, 9, 9]));
            assert_eq!(s.pop(), Some([round, 1, 1]));
            assert_eq!(s.pop(), Some([round, 0, 0]));
            assert_eq!(s.pop(), None);
            assert!(s.is_empty());
        }
    }

    #[test]
    fn full_stack_panics_on_push_and_keeps_its_values() {
        let mut s = FixedStack::<u8, 2>::new();
        s.push(1);
        s.push(2);
        let pushed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| s.push(3)));
        assert!(pushed.is_err());
        assert_eq!((s.pop(), s.pop(), s.pop()), (Some(2), Some(1), None));
    }
}

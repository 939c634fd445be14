//! Chunk allocators for per-worker build memory (Shevtsov et al. 2007,
//! section 4.3): memory is a list of large chunks, a request moves an end
//! index, and [`reset`](ChunkStack::reset) keeps every chunk for the next
//! frame, so after the first frame a same-sized build allocates nothing.
//!
//! Both allocators hand out indices, not references: a [`Span`] names a run of
//! elements in a [`ChunkStack`], a `usize` names one element of a
//! [`ChunkPool`]. Nothing borrowed from an allocator outlives a call, so
//! `reset(&mut self)` is trivially safe, and the code is safe Rust on boxed
//! slices.
//!
//! - [`ChunkStack`]: a LIFO stack of runs, for primitive-index lists. A
//!   left-first build allocates a node's child lists, recurses into the left
//!   child, and releases lists in reverse order; a worst-case-sized list is
//!   [`shrink`](ChunkStack::shrink)ed once it is written.
//! - [`ChunkPool`]: grow-only, for tree nodes; indices are dense (0, 1, 2, ...).
//! - [`ChunkReserve`]: the spare chunks of several workers' pools, so that a
//!   worker that makes more nodes this frame takes more chunks, and no
//!   worker needs a new one because the work fell to it this time.
//!
//! What a moving input needs changes from frame to frame;
//! [`ChunkStack::reserve`] (one chunk for the high-water mark) and
//! [`ChunkReserve::reserve`] (chunks for what all pools hold together) size
//! the memory between frames, so a frame within those sizes allocates
//! nothing whatever the order and sizes of its requests.
//!
//! ```
//! use kdray_runtime::{ChunkPool, ChunkStack};
//!
//! let mut lists = ChunkStack::<u32>::new(1 << 16);
//! let mut parent = lists.alloc(4);
//! lists.get_mut(parent).copy_from_slice(&[7, 3, 9, 1]);
//! let mut left = lists.alloc(4); // worst case: every primitive goes left
//! let (read, write) = lists.read_write(parent, left);
//! let mut n = 0;
//! for &prim in read.iter().filter(|&&p| p < 8) {
//!     write[n] = prim;
//!     n += 1;
//! }
//! lists.shrink(&mut left, n);
//! assert_eq!(lists.get(left), &[7, 3, 1]);
//! lists.release(left); // LIFO: the most recent allocation first
//! lists.release(parent);
//!
//! let mut nodes = ChunkPool::<u64>::new(10);
//! let root = nodes.push(42);
//! assert_eq!((root, *nodes.get(root)), (0, 42));
//! lists.reset(); // the chunks stay for the next frame
//! nodes.reset();
//! ```

use std::fmt;
use std::sync::Arc;

use parking_lot::Mutex;

use crate::Error;

/// A run of elements allocated from a [`ChunkStack`]: chunk, start and length.
/// It never crosses chunks. Valid until it is released or the stack is reset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Span {
    /// The chunk the run lies in.
    chunk: u32,
    /// The index of the run's first element in its chunk.
    start: u32,
    /// The number of elements.
    len: u32,
}

impl Span {
    /// The number of elements.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the span has no elements.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The `len` elements of this span from its element `offset` on: a view
    /// of part of it, to read and write through the stack that made it.
    /// Only the whole span is released, never a part.
    ///
    /// # Panics
    ///
    /// If the part does not lie within the span.
    pub fn sub(&self, offset: u32, len: u32) -> Span {
        assert!(
            offset.checked_add(len).is_some_and(|end| end <= self.len),
            "Span::sub: {offset}+{len} is not within a span of {}",
            self.len
        );
        Span {
            chunk: self.chunk,
            start: self.start + offset,
            len,
        }
    }

    /// The span's element range within its chunk.
    fn range(&self) -> std::ops::Range<usize> {
        self.start as usize..self.start as usize + self.len as usize
    }
}

/// One chunk of a [`ChunkStack`]: elements `0..end` are in use.
struct StackChunk<T> {
    /// The chunk's elements (its size is `data.len()`).
    data: Box<[T]>,
    /// One past the last element in use.
    end: usize,
}

/// A LIFO stack allocator of `T` over a list of large chunks.
///
/// [`alloc`](Self::alloc) moves the current chunk's end forward;
/// [`release`](Self::release) moves it back and must be given the most recent
/// live allocation. When the current chunk cannot hold a request, the next
/// chunk is used, or one of `max(chunk_len, request)` elements is created;
/// that is the only time it allocates heap memory. [`reset`](Self::reset)
/// frees every span and keeps every chunk.
///
/// Chunks are filled with `T::default()` once, when created; later
/// allocations return whatever the elements last held.
pub struct ChunkStack<T: Copy + Default> {
    /// The chunks, in the order they are used.
    chunks: Vec<StackChunk<T>>,
    /// The chunk allocations come from; chunks after it hold nothing, and
    /// it holds something unless it is the first.
    current: usize,
    /// The size of a new chunk (unless a request is larger).
    chunk_len: usize,
    /// Elements in live spans.
    used: usize,
    /// The most elements live at once since `new` or `reset_peak`.
    peak_used: usize,
}

impl<T: Copy + Default> ChunkStack<T> {
    /// An empty stack whose chunks will hold `chunk_len` elements (at least 1);
    /// it allocates nothing until the first [`alloc`](Self::alloc).
    pub fn new(chunk_len: usize) -> Self {
        ChunkStack {
            chunks: Vec::new(),
            current: 0,
            chunk_len: chunk_len.max(1),
            used: 0,
            peak_used: 0,
        }
    }

    /// Allocates a span of `len` elements holding stale values.
    ///
    /// # Panics
    ///
    /// If `len > u32::MAX` or a new chunk cannot be allocated (see
    /// [`try_alloc`](Self::try_alloc)).
    pub fn alloc(&mut self, len: usize) -> Span {
        match self.try_alloc(len) {
            Ok(span) => span,
            Err(err) => panic!("ChunkStack::alloc: {err}"),
        }
    }

    /// Allocates a span of `len` elements holding stale values.
    ///
    /// # Errors
    ///
    /// [`Error::Capacity`] if `len > u32::MAX` or a new chunk cannot be
    /// allocated; the stack is unchanged then.
    pub fn try_alloc(&mut self, len: usize) -> Result<Span, Error> {
        let len32 = u32::try_from(len).map_err(|_| Error::Capacity { requested: len })?;
        if len == 0 {
            // An empty span at the current position; touches no chunk.
            let start = self.chunks.get(self.current).map_or(0, |c| c.end);
            return Ok(Span {
                chunk: self.current as u32,
                start: start as u32,
                len: 0,
            });
        }

        // Find the chunk: the current one, the next (kept from an earlier
        // frame) if it is large enough, or a new one inserted after the current.
        let fits = |chunk: &StackChunk<T>| chunk.data.len() - chunk.end >= len;
        let chunk = match self.chunks.get(self.current) {
            None => {
                self.chunks.push(Self::new_chunk(self.chunk_len.max(len))?);
                self.current
            }
            Some(current) if fits(current) => self.current,
            Some(_) => {
                let next = self.current + 1;
                let next_fits = match self.chunks.get(next) {
                    Some(chunk) => chunk.data.len() >= len,
                    None => false,
                };
                if !next_fits {
                    // Chunks after the current one hold no live span, so
                    // inserting here moves no live span's chunk index.
                    let chunk = Self::new_chunk(self.chunk_len.max(len))?;
                    self.chunks.insert(next, chunk);
                }
                next
            }
        };
        self.current = chunk;
        let target = &mut self.chunks[chunk];
        debug_assert!(
            fits(target),
            "ChunkStack picked a chunk that cannot hold the request"
        );
        let start = target.end;
        target.end += len;
        self.used += len;
        self.peak_used = self.peak_used.max(self.used);
        Ok(Span {
            chunk: chunk as u32,
            start: start as u32,
            len: len32,
        })
    }

    /// A chunk of `len` default elements.
    fn new_chunk(len: usize) -> Result<StackChunk<T>, Error> {
        u32::try_from(len).map_err(|_| Error::Capacity { requested: len })?;
        let mut data = Vec::new();
        data.try_reserve_exact(len)
            .map_err(|_| Error::Capacity { requested: len })?;
        data.resize(len, T::default());
        Ok(StackChunk {
            data: data.into_boxed_slice(),
            end: 0,
        })
    }

    /// Whether `span` ends where the current chunk's used part ends, i.e. it
    /// is the most recent live allocation.
    fn is_top(&self, span: Span) -> bool {
        // An empty span holds nothing: freeing it frees nothing, in any order.
        if span.is_empty() {
            return true;
        }
        let end = span.start as usize + span.len as usize;
        match self.chunks.get(span.chunk as usize) {
            Some(chunk) => span.chunk as usize == self.current && chunk.end == end,
            None => self.chunks.is_empty() && span.start == 0,
        }
    }

    /// Shrinks the most recent allocation to `new_len` elements in place,
    /// giving the rest back (used after writing a worst-case-sized list).
    ///
    /// # Panics
    ///
    /// If `new_len > span.len()`; in debug builds, if `span` is not the most
    /// recent live allocation.
    pub fn shrink(&mut self, span: &mut Span, new_len: usize) {
        assert!(
            new_len <= span.len(),
            "ChunkStack::shrink: new length {new_len} exceeds the span's {}",
            span.len()
        );
        debug_assert!(
            self.is_top(*span),
            "ChunkStack::shrink: {span:?} is not the most recent live allocation"
        );
        let freed = span.len() - new_len;
        if let Some(chunk) = self.chunks.get_mut(span.chunk as usize) {
            chunk.end -= freed;
        }
        self.used -= freed;
        span.len = new_len as u32;
        self.step_back_over_empty_chunks();
    }

    /// Frees `span`, which must be the most recent live allocation (LIFO).
    ///
    /// # Panics
    ///
    /// In debug builds, if `span` is not the most recent live allocation.
    /// Release builds do not check; a wrong order then frees the wrong
    /// elements (never memory unsafety).
    pub fn release(&mut self, span: Span) {
        debug_assert!(
            self.is_top(span),
            "ChunkStack::release: {span:?} is not the most recent live allocation \
             (spans must be released in reverse order of allocation)"
        );
        if span.is_empty() {
            return;
        }
        if let Some(chunk) = self.chunks.get_mut(span.chunk as usize) {
            chunk.end = span.start as usize;
        }
        self.used -= span.len();
        self.step_back_over_empty_chunks();
    }

    /// Step back over chunks left empty, to the one the next span follows,
    /// so that the current chunk holds the most recent live allocation: a
    /// list shrunk to nothing at the start of a fresh chunk leaves that
    /// chunk empty, and the span below it is then the top.
    fn step_back_over_empty_chunks(&mut self) {
        while self.current > 0 && self.chunks[self.current].end == 0 {
            self.current -= 1;
        }
    }

    /// Debug check that `span` lies in the used part of its chunk.
    fn debug_check_live(&self, span: Span) {
        debug_assert!(
            span.is_empty()
                || (span.chunk as usize <= self.current
                    && span.range().end <= self.chunks[span.chunk as usize].end),
            "ChunkStack: {span:?} is not live (released, or from before a reset)"
        );
    }

    /// The elements of `span`.
    ///
    /// # Panics
    ///
    /// If `span` lies outside every chunk (it came from another stack); in
    /// debug builds, if it is not live.
    pub fn get(&self, span: Span) -> &[T] {
        if span.is_empty() {
            return &[];
        }
        self.debug_check_live(span);
        &self.chunks[span.chunk as usize].data[span.range()]
    }

    /// The elements of `span`, to write.
    ///
    /// # Panics
    ///
    /// As [`get`](Self::get).
    pub fn get_mut(&mut self, span: Span) -> &mut [T] {
        if span.is_empty() {
            return &mut [];
        }
        self.debug_check_live(span);
        &mut self.chunks[span.chunk as usize].data[span.range()]
    }

    /// The elements of `read`, to read, and of `write`, to write, at once (a
    /// splitting pass reads the parent's list and writes a child's).
    ///
    /// # Panics
    ///
    /// If the spans overlap; otherwise as [`get`](Self::get).
    pub fn read_write(&mut self, read: Span, write: Span) -> (&[T], &mut [T]) {
        let (read, write) = self.two_mut(read, write);
        (read, write)
    }

    /// The elements of two spans, both to write, at once (a splitting pass
    /// that writes one child's list over its parent's and the other's
    /// above it).
    ///
    /// # Panics
    ///
    /// If the spans overlap; otherwise as [`get`](Self::get).
    pub fn two_mut(&mut self, a: Span, b: Span) -> (&mut [T], &mut [T]) {
        if a.is_empty() {
            return (&mut [], self.get_mut(b));
        }
        if b.is_empty() {
            return (self.get_mut(a), &mut []);
        }
        self.debug_check_live(a);
        self.debug_check_live(b);
        let (ra, rb) = (a.range(), b.range());
        let (ca, cb) = (a.chunk as usize, b.chunk as usize);
        if ca == cb {
            assert!(
                ra.end <= rb.start || rb.end <= ra.start,
                "ChunkStack::two_mut: the spans overlap ({a:?} and {b:?})"
            );
            let data = &mut self.chunks[ca].data;
            if ra.end <= rb.start {
                let (low, high) = data.split_at_mut(rb.start);
                (&mut low[ra], &mut high[..rb.len()])
            } else {
                let (low, high) = data.split_at_mut(ra.start);
                (&mut high[..ra.len()], &mut low[rb])
            }
        } else if ca < cb {
            let (low, high) = self.chunks.split_at_mut(cb);
            (&mut low[ca].data[ra], &mut high[0].data[rb])
        } else {
            let (low, high) = self.chunks.split_at_mut(ca);
            (&mut high[0].data[ra], &mut low[cb].data[rb])
        }
    }

    /// Frees every span and keeps every chunk for the next frame.
    pub fn reset(&mut self) {
        for chunk in &mut self.chunks {
            chunk.end = 0;
        }
        self.current = 0;
        self.used = 0;
    }

    /// The most elements that can be live at once, in any order of requests,
    /// without a new chunk: the first chunk's size (a span never crosses
    /// chunks, so the others only help some orders).
    pub fn room(&self) -> usize {
        self.chunks.first().map_or(0, |c| c.data.len())
    }

    /// Makes [`room`](Self::room) at least `len`: if the first chunk is
    /// smaller, every chunk is freed and replaced by one of `len` elements.
    /// A stack reserved for its [`peak_used`](Self::peak_used) between
    /// frames allocates nothing in a frame that stays under that peak,
    /// whatever the sizes and order of its requests.
    ///
    /// # Panics
    ///
    /// If a span is live (call it after [`reset`](Self::reset)), or the
    /// chunk cannot be allocated (see [`try_reserve`](Self::try_reserve)).
    pub fn reserve(&mut self, len: usize) {
        if let Err(err) = self.try_reserve(len) {
            panic!("ChunkStack::reserve: {err}");
        }
    }

    /// [`reserve`](Self::reserve), with allocation failure as an error. The
    /// old chunks are freed before the new one is allocated, so the two are
    /// never held at once.
    ///
    /// # Errors
    ///
    /// [`Error::Capacity`] if `len > u32::MAX` (the stack is unchanged
    /// then) or the chunk cannot be allocated (the stack then holds no
    /// chunk: it is empty, and its next allocation makes one).
    ///
    /// # Panics
    ///
    /// If a span is live.
    pub fn try_reserve(&mut self, len: usize) -> Result<(), Error> {
        assert_eq!(
            self.used, 0,
            "ChunkStack::reserve: {} elements are live (reserve after reset)",
            self.used
        );
        if self.room() >= len {
            return Ok(());
        }
        u32::try_from(len).map_err(|_| Error::Capacity { requested: len })?;
        self.chunks.clear();
        self.current = 0;
        self.chunks.push(Self::new_chunk(len)?);
        Ok(())
    }

    /// Restarts the high-water mark at the elements live now.
    pub fn reset_peak(&mut self) {
        self.peak_used = self.used;
    }

    /// The number of chunks allocated.
    pub fn chunk_count(&self) -> usize {
        self.chunks.len()
    }

    /// The bytes of all chunks together.
    pub fn capacity_bytes(&self) -> usize {
        self.chunks.iter().map(|c| c.data.len()).sum::<usize>() * std::mem::size_of::<T>()
    }

    /// The number of elements in live spans.
    pub fn used(&self) -> usize {
        self.used
    }

    /// The most elements live at once since [`new`](Self::new) or
    /// [`reset_peak`](Self::reset_peak) ([`reset`](Self::reset) keeps it).
    pub fn peak_used(&self) -> usize {
        self.peak_used
    }
}

impl<T: Copy + Default> fmt::Debug for ChunkStack<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ChunkStack")
            .field("chunks", &self.chunks.len())
            .field("current", &self.current)
            .field("chunk_len", &self.chunk_len)
            .field("used", &self.used)
            .field("peak_used", &self.peak_used)
            .finish()
    }
}

/// A grow-only pool of `T` in equal chunks of `2^chunk_len_log2` elements
/// (tree nodes). [`push`](Self::push) returns dense indices 0, 1, 2, ...;
/// index `i` lives at chunk `i >> chunk_len_log2`, offset
/// `i & (2^chunk_len_log2 - 1)`. [`reset`](Self::reset) keeps every chunk,
/// or, for a pool made [`with_reserve`](Self::with_reserve), hands them back
/// to the reserve it shares with other pools.
pub struct ChunkPool<T> {
    /// The chunks, each of `1 << shift` elements.
    chunks: Vec<Box<[T]>>,
    /// log2 of the chunk length.
    shift: u32,
    /// Elements pushed since `new` or `reset`.
    len: usize,
    /// Where chunks come from and go back to, if shared.
    reserve: Option<Arc<ChunkReserve<T>>>,
}

/// Spare chunks shared by the [`ChunkPool`]s of several workers, so that the
/// chunks follow the work: whichever worker pushes more in a frame takes
/// more of them, and the chunks kept depend on how much all the pools hold
/// together, not on how the work fell to the workers.
///
/// A pool made [`with_reserve`](ChunkPool::with_reserve) takes a spare chunk
/// when it is full (a new one only when none is spare; that is the only
/// heap allocation) and gives every chunk back on
/// [`reset`](ChunkPool::reset). Between frames,
/// [`try_reserve`](Self::try_reserve) keeps enough chunks for what the
/// pools will hold; a frame that stays within it allocates nothing.
///
/// ```
/// use std::sync::Arc;
/// use kdray_runtime::{ChunkPool, ChunkReserve};
///
/// let reserve = Arc::new(ChunkReserve::<u64>::new(4)); // 16 elements a chunk
/// let mut a = ChunkPool::with_reserve(reserve.clone());
/// let mut b = ChunkPool::with_reserve(reserve.clone());
/// // Room for 40 elements in the two pools together, however they split.
/// reserve.reserve(40, 2);
/// assert_eq!(reserve.chunk_count(), 4);
/// for i in 0..40 {
///     a.push(i); // all in one pool this frame
/// }
/// a.reset();
/// for i in 0..40 {
///     if i % 2 == 0 { a.push(i); } else { b.push(i); }
/// }
/// assert_eq!(reserve.chunk_count(), 4); // no new chunk either way
/// ```
pub struct ChunkReserve<T> {
    /// log2 of the chunk length.
    shift: u32,
    /// The spare chunks and the count of all.
    state: Mutex<ReserveState<T>>,
}

/// What a [`ChunkReserve`] keeps under its lock.
struct ReserveState<T> {
    /// Chunks no pool holds; its capacity holds every chunk, so giving them
    /// all back never grows it.
    spare: Vec<Box<[T]>>,
    /// Chunks made by this reserve and not freed: spare or in a pool.
    count: usize,
}

impl<T: Copy + Default> ChunkReserve<T> {
    /// An empty reserve of chunks of `2^chunk_len_log2` elements; it
    /// allocates nothing until a pool needs a chunk or
    /// [`try_reserve`](Self::try_reserve) is called.
    ///
    /// # Panics
    ///
    /// If `chunk_len_log2 > 31`.
    pub fn new(chunk_len_log2: u32) -> Self {
        assert!(
            chunk_len_log2 <= 31,
            "ChunkReserve::new: chunk_len_log2 = {chunk_len_log2}, at most 31 is supported"
        );
        ChunkReserve {
            shift: chunk_len_log2,
            state: Mutex::new(ReserveState {
                spare: Vec::new(),
                count: 0,
            }),
        }
    }

    /// The elements per chunk.
    pub fn chunk_len(&self) -> usize {
        1 << self.shift
    }

    /// The chunks made so far and not freed, spare or in a pool.
    pub fn chunk_count(&self) -> usize {
        self.state.lock().count
    }

    /// The chunks no pool holds now.
    pub fn spare_count(&self) -> usize {
        self.state.lock().spare.len()
    }

    /// The bytes of all chunks, spare or in a pool.
    pub fn capacity_bytes(&self) -> usize {
        self.chunk_count() * self.chunk_len() * std::mem::size_of::<T>()
    }

    /// The most elements `pools` pools (at least 1) can hold together, split
    /// among them in any way, with the chunks made so far: each pool may
    /// leave a chunk partly empty.
    pub fn room(&self, pools: usize) -> usize {
        (self.chunk_count() + 1).saturating_sub(pools.max(1)) << self.shift
    }

    /// Makes [`room`](Self::room)`(pools)` at least `len`, making spare
    /// chunks if needed: then `pools` pools holding no more than `len`
    /// elements together never need a new chunk.
    ///
    /// # Panics
    ///
    /// If a chunk cannot be allocated (see [`try_reserve`](Self::try_reserve)).
    pub fn reserve(&self, len: usize, pools: usize) {
        if let Err(err) = self.try_reserve(len, pools) {
            panic!("ChunkReserve::reserve: {err}");
        }
    }

    /// [`reserve`](Self::reserve), with allocation failure as an error.
    ///
    /// # Errors
    ///
    /// [`Error::Capacity`] if a chunk cannot be allocated; the chunks made
    /// before it stay.
    pub fn try_reserve(&self, len: usize, pools: usize) -> Result<(), Error> {
        let chunks = match len {
            0 => 0,
            _ => len.div_ceil(self.chunk_len()) + pools.max(1) - 1,
        };
        let len = self.chunk_len();
        let mut state = self.state.lock();
        while state.count < chunks {
            let mut data = Vec::new();
            data.try_reserve_exact(len)
                .map_err(|_| Error::Capacity { requested: len })?;
            data.resize(len, T::default());
            // Room in the spare list for every chunk, as `take` keeps it.
            let count = state.count + 1;
            let spare = &mut state.spare;
            spare
                .try_reserve(count - spare.len())
                .map_err(|_| Error::Capacity { requested: count })?;
            spare.push(data.into_boxed_slice());
            state.count = count;
        }
        Ok(())
    }

    /// A spare chunk, or a new one when none is spare.
    fn take(&self) -> Box<[T]> {
        let mut state = self.state.lock();
        if let Some(chunk) = state.spare.pop() {
            return chunk;
        }
        state.count += 1;
        // Room in the (empty) spare list to take every chunk back.
        let count = state.count;
        state.spare.reserve(count);
        drop(state);
        vec![T::default(); self.chunk_len()].into_boxed_slice()
    }
}

impl<T> ChunkReserve<T> {
    /// Takes every chunk of `chunks` back (it has room for them all, see
    /// `take`); returns how many chunks exist.
    fn give_back(&self, chunks: &mut Vec<Box<[T]>>) -> usize {
        let mut state = self.state.lock();
        debug_assert!(
            state.spare.capacity() - state.spare.len() >= chunks.len(),
            "ChunkReserve: the spare list would grow"
        );
        state.spare.append(chunks);
        state.count
    }
}

impl<T> fmt::Debug for ChunkReserve<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let state = self.state.lock();
        f.debug_struct("ChunkReserve")
            .field("chunk_len", &(1usize << self.shift))
            .field("chunks", &state.count)
            .field("spare", &state.spare.len())
            .finish()
    }
}

impl<T: Copy + Default> ChunkPool<T> {
    /// An empty pool with chunks of `2^chunk_len_log2` elements; it allocates
    /// nothing until the first [`push`](Self::push).
    ///
    /// # Panics
    ///
    /// If `chunk_len_log2 > 31`.
    pub fn new(chunk_len_log2: u32) -> Self {
        assert!(
            chunk_len_log2 <= 31,
            "ChunkPool::new: chunk_len_log2 = {chunk_len_log2}, at most 31 is supported"
        );
        ChunkPool {
            chunks: Vec::new(),
            shift: chunk_len_log2,
            len: 0,
            reserve: None,
        }
    }

    /// An empty pool that takes its chunks from `reserve` (and their size)
    /// and gives them back on [`reset`](Self::reset) and when dropped.
    pub fn with_reserve(reserve: Arc<ChunkReserve<T>>) -> Self {
        ChunkPool {
            chunks: Vec::new(),
            shift: reserve.shift,
            len: 0,
            reserve: Some(reserve),
        }
    }

    /// The elements per chunk.
    fn chunk_len(&self) -> usize {
        1 << self.shift
    }

    /// Appends `value` and returns its index (the previous [`len`](Self::len)).
    /// Allocates only when every chunk is full.
    pub fn push(&mut self, value: T) -> usize {
        let index = self.len;
        let (chunk, offset) = (index >> self.shift, index & (self.chunk_len() - 1));
        if chunk == self.chunks.len() {
            self.grow();
        }
        self.chunks[chunk][offset] = value;
        self.len += 1;
        index
    }

    /// Appends every element of `values` in order, as [`push`](Self::push)
    /// of each would, a chunk's part at a time.
    ///
    /// ```
    /// let mut pool = kdray_runtime::ChunkPool::new(2);
    /// pool.push(7u32);
    /// pool.extend_from_slice(&[1, 2, 3, 4, 5]);
    /// assert_eq!(pool.iter().copied().collect::<Vec<_>>(), [7, 1, 2, 3, 4, 5]);
    /// assert_eq!(pool.chunk_count(), 2);
    /// ```
    pub fn extend_from_slice(&mut self, mut values: &[T]) {
        while !values.is_empty() {
            let (chunk, offset) = (self.len >> self.shift, self.len & (self.chunk_len() - 1));
            if chunk == self.chunks.len() {
                self.grow();
            }
            let part = (self.chunk_len() - offset).min(values.len());
            let (now, later) = values.split_at(part);
            self.chunks[chunk][offset..offset + part].copy_from_slice(now);
            self.len += part;
            values = later;
        }
    }

    /// One more chunk, from the reserve if there is one.
    fn grow(&mut self) {
        let fresh = match &self.reserve {
            Some(reserve) => reserve.take(),
            None => vec![T::default(); self.chunk_len()].into_boxed_slice(),
        };
        self.chunks.push(fresh);
    }

    /// The element at `index`.
    ///
    /// # Panics
    ///
    /// If `index >= len()`.
    pub fn get(&self, index: usize) -> &T {
        assert!(
            index < self.len,
            "ChunkPool::get: index {index} out of bounds (len {})",
            self.len
        );
        &self.chunks[index >> self.shift][index & (self.chunk_len() - 1)]
    }

    /// The elements in index order, as one slice a chunk.
    ///
    /// ```
    /// let mut pool = kdray_runtime::ChunkPool::new(2);
    /// pool.extend_from_slice(&[1u32, 2, 3, 4, 5]);
    /// let parts: Vec<&[u32]> = pool.slices().collect();
    /// assert_eq!(parts, [&[1, 2, 3, 4][..], &[5][..]]);
    /// ```
    pub fn slices(&self) -> impl Iterator<Item = &[T]> + '_ {
        let full = self.len >> self.shift;
        let rest = self.len & (self.chunk_len() - 1);
        self.chunks[..full]
            .iter()
            .map(|c| &c[..])
            .chain((rest > 0).then(|| &self.chunks[full][..rest]))
    }

    /// Copies the elements `start..start + out.len()` into `out`, a chunk's
    /// part at a time.
    ///
    /// ```
    /// let mut pool = kdray_runtime::ChunkPool::new(2);
    /// pool.extend_from_slice(&[1u32, 2, 3, 4, 5, 6]);
    /// let mut out = [0; 4];
    /// pool.copy_range_to(1, &mut out);
    /// assert_eq!(out, [2, 3, 4, 5]);
    /// ```
    ///
    /// # Panics
    ///
    /// If `start + out.len() > len()`.
    pub fn copy_range_to(&self, start: usize, out: &mut [T])
    where
        T: Copy,
    {
        assert!(
            start
                .checked_add(out.len())
                .is_some_and(|end| end <= self.len),
            "ChunkPool::copy_range_to: {start}+{} out of bounds (len {})",
            out.len(),
            self.len
        );
        let mask = self.chunk_len() - 1;
        let (mut at, mut out) = (start, out);
        while !out.is_empty() {
            let offset = at & mask;
            let take = (self.chunk_len() - offset).min(out.len());
            let (head, rest) = out.split_at_mut(take);
            head.copy_from_slice(&self.chunks[at >> self.shift][offset..offset + take]);
            (at, out) = (at + take, rest);
        }
    }

    /// The element at `index`, to write.
    ///
    /// # Panics
    ///
    /// If `index >= len()`.
    pub fn get_mut(&mut self, index: usize) -> &mut T {
        assert!(
            index < self.len,
            "ChunkPool::get_mut: index {index} out of bounds (len {})",
            self.len
        );
        let mask = self.chunk_len() - 1;
        &mut self.chunks[index >> self.shift][index & mask]
    }

    /// The number of elements pushed since creation or [`reset`](Self::reset).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no element has been pushed since creation or reset.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The elements in index order.
    pub fn iter(&self) -> impl Iterator<Item = &T> + '_ {
        self.chunks
            .iter()
            .flat_map(|chunk| chunk.iter())
            .take(self.len)
    }

    /// Forgets every element and keeps every chunk for the next frame: in
    /// this pool, or in its reserve (which then holds them for any of its
    /// pools).
    pub fn reset(&mut self) {
        self.len = 0;
        if let Some(reserve) = &self.reserve {
            let count = reserve.give_back(&mut self.chunks);
            // Room to take every chunk there is without growing the list.
            self.chunks.reserve(count);
        }
    }

    /// The number of chunks the pool holds.
    pub fn chunk_count(&self) -> usize {
        self.chunks.len()
    }

    /// The bytes of the chunks the pool holds.
    pub fn capacity_bytes(&self) -> usize {
        self.chunks.len() * self.chunk_len() * std::mem::size_of::<T>()
    }
}

impl<T> Drop for ChunkPool<T> {
    fn drop(&mut self) {
        if let Some(reserve) = self.reserve.take() {
            reserve.give_back(&mut self.chunks);
        }
    }
}

impl<T> fmt::Debug for ChunkPool<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ChunkPool")
            .field("len", &self.len)
            .field("chunks", &self.chunks.len())
            .field("chunk_len", &(1usize << self.shift))
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn span_len() {
        let span = Span {
            chunk: 0,
            start: 3,
            len: 4,
        };
        assert_eq!(
            (span.len(), span.is_empty(), span.range()),
            (4, false, 3..7)
        );
        assert!(Span::default().is_empty());
    }

    #[test]
    fn spans_follow_each_other_in_a_chunk() {
        let mut stack = ChunkStack::<u32>::new(10);
        let a = stack.alloc(4);
        let b = stack.alloc(6);
        assert_eq!((a.chunk, a.start, b.chunk, b.start), (0, 0, 0, 4));
        let c = stack.alloc(1);
        assert_eq!((c.chunk, c.start), (1, 0));
        assert_eq!(stack.chunk_count(), 2);
        stack.release(c);
        assert_eq!(stack.current, 0);
        stack.release(b);
        stack.release(a);
        assert_eq!(stack.used(), 0);
        assert_eq!(stack.peak_used(), 11);
    }

    #[test]
    fn two_spans_are_written_at_once_in_either_order() {
        // Spans in one chunk, and in two (the second does not fit the first).
        for chunk_len in [16, 6] {
            let mut stack = ChunkStack::<u32>::new(chunk_len);
            let (a, b) = (stack.alloc(5), stack.alloc(4));
            for (first, second) in [(a, b), (b, a)] {
                let (x, y) = stack.two_mut(first, second);
                x.fill(first.len() as u32);
                y.fill(10 + second.len() as u32);
                assert_eq!(stack.get(first), vec![first.len() as u32; first.len()]);
                assert_eq!(
                    stack.get(second),
                    vec![10 + second.len() as u32; second.len()]
                );
            }
            let part = a.sub(1, 3);
            let (x, y) = stack.two_mut(part, b);
            assert_eq!((x.len(), y.len()), (3, 4));
            stack.release(b);
            stack.release(a);
        }
    }

    #[test]
    #[should_panic(expected = "overlap")]
    fn two_spans_that_overlap_are_refused() {
        let mut stack = ChunkStack::<u32>::new(16);
        let a = stack.alloc(8);
        let _ = stack.two_mut(a.sub(0, 4), a.sub(3, 4));
    }

    #[test]
    fn a_reserve_replaces_the_chunks_by_one_of_the_room() {
        let mut stack = ChunkStack::<u64>::new(4);
        let a = stack.alloc(3);
        let b = stack.alloc(3);
        stack.release(b);
        stack.release(a);
        stack.reset();
        assert_eq!(stack.chunk_count(), 2);
        stack.reserve(10);
        assert_eq!((stack.chunk_count(), stack.room()), (1, 10));
        assert_eq!(stack.capacity_bytes(), 80);
    }

    #[test]
    fn empty_spans_touch_nothing() {
        let mut stack = ChunkStack::<u32>::new(8);
        let empty = stack.alloc(0);
        assert_eq!(stack.chunk_count(), 0);
        assert!(stack.get(empty).is_empty());
        stack.release(empty);
        let a = stack.alloc(8);
        let e = stack.alloc(0);
        assert!(stack.get_mut(e).is_empty());
        let (read, write) = stack.read_write(a, e);
        assert_eq!((read.len(), write.len()), (8, 0));
        stack.release(e);
        stack.release(a);
    }

    #[test]
    fn oversized_span_is_refused_cleanly() {
        let mut stack = ChunkStack::<u8>::new(8);
        let too_big = u32::MAX as usize + 1;
        assert!(
            matches!(stack.try_alloc(too_big), Err(Error::Capacity { requested }) if requested == too_big)
        );
        assert_eq!((stack.chunk_count(), stack.used()), (0, 0));
    }

    #[test]
    fn reserve_keeps_one_chunk_for_the_high_water_mark() {
        let mut stack = ChunkStack::<u32>::new(8);
        // A frame that spills into three chunks.
        let spans = [stack.alloc(6), stack.alloc(6), stack.alloc(6)];
        assert_eq!((stack.chunk_count(), stack.room()), (3, 8));
        for span in spans.into_iter().rev() {
            stack.release(span);
        }
        stack.reset();
        stack.reserve(stack.peak_used());
        assert_eq!((stack.chunk_count(), stack.room()), (1, 18));
        // The same frame now fits the one chunk, in any order of requests.
        let a = stack.alloc(12);
        let b = stack.alloc(6);
        assert_eq!((a.chunk, b.chunk, stack.chunk_count()), (0, 0, 1));
        stack.release(b);
        stack.release(a);
        // Reserving less than the room changes nothing.
        stack.reserve(5);
        assert_eq!((stack.chunk_count(), stack.room()), (1, 18));
    }

    #[test]
    #[should_panic(expected = "are live")]
    fn reserve_with_a_live_span_panics() {
        let mut stack = ChunkStack::<u32>::new(8);
        let _a = stack.alloc(3);
        stack.reserve(100);
    }

    #[test]
    fn pools_share_the_reserve_whoever_pushes() {
        let reserve = Arc::new(ChunkReserve::<u32>::new(2));
        let mut pools: Vec<ChunkPool<u32>> = (0..3)
            .map(|_| ChunkPool::with_reserve(reserve.clone()))
            .collect();
        // 10 elements in 3 pools: 3 chunks for 12 elements, plus 2 partly
        // empty ones at worst.
        reserve.reserve(10, 3);
        assert_eq!((reserve.chunk_count(), reserve.room(3)), (5, 12));
        for frame in 0..3 {
            for i in 0..10 {
                // Frame 0 all in pool 0, then spread out.
                let p = if frame == 0 { 0 } else { i % (frame + 1) };
                let index = pools[p].push(i as u32);
                assert_eq!(*pools[p].get(index), i as u32);
            }
            assert_eq!(reserve.chunk_count(), 5, "frame {frame} made a chunk");
            for p in &mut pools {
                p.reset();
            }
            assert_eq!(reserve.spare_count(), 5);
        }
        // Past the room, the reserve makes chunks; a dropped pool gives its
        // chunks back.
        for i in 0..30 {
            pools[1].push(i);
        }
        assert_eq!((reserve.chunk_count(), reserve.spare_count()), (8, 0));
        pools.truncate(1);
        assert_eq!(reserve.spare_count(), 8);
        assert_eq!(reserve.capacity_bytes(), 8 * 4 * 4);
    }

    #[test]
    fn pool_indices_are_dense_across_chunks() {
        let mut pool = ChunkPool::<u32>::new(2);
        for i in 0..10 {
            assert_eq!(pool.push(i as u32 * 3), i);
        }
        assert_eq!(pool.chunk_count(), 3);
        assert_eq!(*pool.get(9), 27);
        *pool.get_mut(5) = 1;
        assert_eq!(pool.iter().copied().nth(5), Some(1));
        assert_eq!(pool.iter().count(), 10);
        assert_eq!(pool.capacity_bytes(), 3 * 4 * 4);
    }
}

//! Exact SAH for small nodes (paper, 3.2): every clipped box boundary inside
//! the cell is a candidate, evaluated by a sweep over sorted bounds, so a
//! node of `n` primitives costs `O(n log n)` per axis.

use super::prims::PrimBoxes;
use super::split::{Params, Split};
use crate::geometry::Aabb;

/// Scratch arrays of the sweep, kept between nodes.
#[derive(Debug, Default, Clone)]
pub struct ExactScratch {
    lows: Vec<u32>,
    highs: Vec<u32>,
    planar: Vec<u32>,
}

/// A `u32` whose order is the order of the float (for non-NaN values, with
/// -0 taken as +0), so the sweep sorts integers.
#[inline]
fn order_key(f: f32) -> u32 {
    let b = (f + 0.0).to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 1 << 31
    }
}

/// The float of an [`order_key`].
#[inline]
fn from_order_key(k: u32) -> f32 {
    if k >> 31 == 1 {
        f32::from_bits(k & !(1 << 31))
    } else {
        f32::from_bits(!k)
    }
}

impl ExactScratch {
    /// Room for a sweep over `n` primitives without growing.
    pub fn reserve(&mut self, n: usize) {
        for v in [&mut self.lows, &mut self.highs, &mut self.planar] {
            v.clear();
            v.reserve(n);
        }
    }

    /// Heap bytes held.
    pub fn capacity_bytes(&self) -> usize {
        (self.lows.capacity() + self.highs.capacity() + self.planar.capacity()) * 4
    }
}

/// The best split over every box boundary of `prims` within `cell`, with
/// the counts the splitting pass will find: left = `lo < pos` or lying in
/// the plane, right = `hi > pos`.
pub fn find_split_exact(
    params: &Params,
    boxes: &PrimBoxes,
    prims: &[u32],
    cell: &Aabb,
    scratch: &mut ExactScratch,
) -> Split {
    let n = prims.len();
    let inv_area = 1.0 / cell.surface_area();
    let mut best = Split::INVALID;
    for a in 0..3 {
        let (cmin, cmax) = (cell.min[a], cell.max[a]);
        scratch.lows.clear();
        scratch.highs.clear();
        scratch.planar.clear();
        for &p in prims {
            let lo = boxes.min[a][p as usize].max(cmin);
            let hi = boxes.max[a][p as usize].min(cmax);
            scratch.lows.push(order_key(lo));
            scratch.highs.push(order_key(hi));
            if lo == hi {
                scratch.planar.push(order_key(lo));
            }
        }
        scratch.lows.sort_unstable();
        scratch.highs.sort_unstable();
        scratch.planar.sort_unstable();
        let (lows, highs, planar) = (&scratch.lows, &scratch.highs, &scratch.planar);
        // Sweep the candidates in increasing order: every low and high.
        let (mut il, mut ih, mut ip) = (0usize, 0usize, 0usize);
        while il < n || ih < n {
            let pos = match (lows.get(il), highs.get(ih)) {
                (Some(&l), Some(&h)) => l.min(h),
                (Some(&l), None) => l,
                (None, Some(&h)) => h,
                (None, None) => break,
            };
            // Lows strictly below pos are left.
            while il < n && lows[il] < pos {
                il += 1;
            }
            let below = il;
            // Highs at or below pos are not right.
            while ih < n && highs[ih] <= pos {
                ih += 1;
            }
            while ip < planar.len() && planar[ip] < pos {
                ip += 1;
            }
            let mut in_plane = 0;
            while ip + in_plane < planar.len() && planar[ip + in_plane] == pos {
                in_plane += 1;
            }
            let left = below + in_plane;
            let right = n - ih;
            best.keep_better(params.candidate(
                cell,
                inv_area,
                a,
                from_order_key(pos),
                left as f32,
                right as f32,
            ));
            // Step past every low equal to pos.
            while il < n && lows[il] <= pos {
                il += 1;
            }
        }
    }
    best
}

/// The exact best split by brute force, `O(n^2)` per axis: the reference
/// the sweep is tested against.
#[cfg(test)]
pub fn find_split_exact_brute(
    params: &Params,
    boxes: &PrimBoxes,
    prims: &[u32],
    cell: &Aabb,
) -> Split {
    let inv_area = 1.0 / cell.surface_area();
    let mut best = Split::INVALID;
    for a in 0..3 {
        let clip = |p: u32| {
            let p = p as usize;
            (
                boxes.min[a][p].max(cell.min[a]),
                boxes.max[a][p].min(cell.max[a]),
            )
        };
        for &q in prims {
            let (qlo, qhi) = clip(q);
            for pos in [qlo, qhi] {
                let left = prims
                    .iter()
                    .filter(|&&p| {
                        let (lo, hi) = clip(p);
                        lo < pos || (lo == pos && hi == pos)
                    })
                    .count();
                let right = prims.iter().filter(|&&p| clip(p).1 > pos).count();
                best.keep_better(params.candidate(
                    cell,
                    inv_area,
                    a,
                    pos,
                    left as f32,
                    right as f32,
                ));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::BuildConfig;
    use glam::Vec3;

    #[test]
    fn sweep_matches_brute_force() {
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            // Coarse values so boundaries coincide often.
            ((seed >> 40) % 16) as f32 / 4.0
        };
        let params = Params::new(&BuildConfig::default(), 100);
        for trial in 0..200 {
            let n = 1 + trial % 32;
            let mut boxes = PrimBoxes::default();
            let cell = Aabb::new(Vec3::splat(0.5), Vec3::splat(3.5));
            boxes.fill(n, |_| {
                let a = Vec3::new(rnd(), rnd(), rnd());
                let b = if trial % 3 == 0 {
                    a
                } else {
                    Vec3::new(rnd(), rnd(), rnd())
                };
                Aabb::new(a.min(b), a.max(b))
            });
            let prims: Vec<u32> = (0..n as u32).collect();
            let mut s = ExactScratch::default();
            let fast = find_split_exact(&params, &boxes, &prims, &cell, &mut s);
            let slow = find_split_exact_brute(&params, &boxes, &prims, &cell);
            assert_eq!(fast.cost, slow.cost, "trial {trial}: {fast:?} vs {slow:?}");
        }
    }
}

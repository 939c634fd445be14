//! How a library's closest hits compare with the brute-force reference.

use crate::accel::PrimHit;

/// Relative difference in `t` under which two different triangles tie.
const TIE_REL: f32 = 1e-5;

/// How a library's hits compare with brute force.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Agreement {
    pub(crate) rays: usize,
    pub(crate) same: usize,
    pub(crate) ties: usize,
    pub(crate) both_miss: usize,
    pub(crate) missed: usize,
    pub(crate) extra: usize,
    pub(crate) other: usize,
}

impl Agreement {
    pub(crate) fn of(reference: &[Option<PrimHit>], hits: &[Option<PrimHit>]) -> Agreement {
        let mut a = Agreement {
            rays: reference.len(),
            ..Agreement::default()
        };
        for (r, h) in reference.iter().zip(hits) {
            match (r, h) {
                (None, None) => a.both_miss += 1,
                (Some(_), None) => a.missed += 1,
                (None, Some(_)) => a.extra += 1,
                (Some(r), Some(h)) if r.prim == h.prim => a.same += 1,
                (Some(r), Some(h)) if (r.t - h.t).abs() <= TIE_REL * r.t.abs() => a.ties += 1,
                _ => a.other += 1,
            }
        }
        a
    }

    pub(crate) fn percent(&self) -> f64 {
        100.0 * (self.same + self.ties + self.both_miss) as f64 / self.rays.max(1) as f64
    }
}

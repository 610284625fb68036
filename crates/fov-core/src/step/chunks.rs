//! Splitting per-robot and per-edge outputs into chunks for the parallel phases, so that
//! every chunk is computed by the same sequential code whatever the split.

use super::CHUNK;

/// Slices that split into two at a robot or edge index, for the parallel phases.
pub(super) trait Split: Sized + Send {
    fn split_at(self, mid: usize) -> (Self, Self);
}

impl<T: Send> Split for &mut [T] {
    #[inline]
    fn split_at(self, mid: usize) -> (Self, Self) {
        self.split_at_mut(mid)
    }
}

/// Splits a slice at item `at` (an empty slice stays empty).
#[inline(always)]
pub(super) fn split_per<T>(v: &mut [T], at: usize) -> (&mut [T], &mut [T]) {
    let at = at.min(v.len());
    v.split_at_mut(at)
}

/// A slice of `S` values per robot; an empty slice stays empty.
pub(super) struct Strided<'a, const S: usize>(pub(super) &'a mut [f64]);

impl<const S: usize> Split for Strided<'_, S> {
    #[inline]
    fn split_at(self, mid: usize) -> (Self, Self) {
        let at = (S * mid).min(self.0.len());
        let (a, b) = self.0.split_at_mut(at);
        (Strided(a), Strided(b))
    }
}

macro_rules! split_tuple {
    ($($t:ident $i:tt),+) => {
        impl<$($t: Split),+> Split for ($($t,)+) {
            #[inline]
            #[allow(non_snake_case)]
            fn split_at(self, mid: usize) -> (Self, Self) {
                $(let $t = self.$i.split_at(mid);)+
                (($($t.0,)+), ($($t.1,)+))
            }
        }
    };
}
split_tuple!(A 0, B 1);
split_tuple!(A 0, B 1, C 2);
split_tuple!(A 0, B 1, C 2, D 3);
split_tuple!(A 0, B 1, C 2, D 3, E 4);
split_tuple!(A 0, B 1, C 2, D 3, E 4, F 5);
split_tuple!(A 0, B 1, C 2, D 3, E 4, F 5, G 6);

/// Runs `f(start, part)` over `data` (covering indices `0..len`): whole when sequential, in
/// chunks of [`CHUNK`] split by `rayon::join` when parallel. Allocates nothing.
pub(super) fn for_chunks<T: Split>(
    parallel: bool,
    len: usize,
    data: T,
    f: &(impl Fn(usize, T) + Sync),
) {
    fn rec<T: Split>(start: usize, len: usize, data: T, f: &(impl Fn(usize, T) + Sync)) {
        if len <= CHUNK {
            f(start, data);
            return;
        }
        let mid = (len / 2).div_ceil(CHUNK) * CHUNK;
        let (a, b) = data.split_at(mid);
        rayon::join(
            || rec(start, mid, a, f),
            || rec(start + mid, len - mid, b, f),
        );
    }
    if parallel && len > CHUNK {
        rec(0, len, data, f);
    } else {
        f(0, data);
    }
}

/// Runs `f(start, part)` over `data` (covering indices `0..len`) and folds the results with
/// `join` in index order: whole when sequential; when parallel, halved by `rayon::join` down to
/// parts of about `len / (4 · threads)` (at least [`CHUNK`] / 4), so that two threads get equal
/// shares. Every per-index output is written by one part only, so the results do not depend on
/// the split. Allocates nothing.
pub(super) fn map_chunks<T: Split, R: Send>(
    parallel: bool,
    len: usize,
    data: T,
    f: &(impl Fn(usize, T) -> R + Sync),
    join: &(impl Fn(R, R) -> R + Sync),
) -> R {
    fn rec<T: Split, R: Send>(
        start: usize,
        len: usize,
        leaf: usize,
        data: T,
        f: &(impl Fn(usize, T) -> R + Sync),
        join: &(impl Fn(R, R) -> R + Sync),
    ) -> R {
        if len <= leaf {
            return f(start, data);
        }
        let mid = len / 2;
        let (a, b) = data.split_at(mid);
        let (ra, rb) = rayon::join(
            || rec(start, mid, leaf, a, f, join),
            || rec(start + mid, len - mid, leaf, b, f, join),
        );
        join(ra, rb)
    }
    if !parallel {
        return f(0, data);
    }
    let leaf = (len / (4 * rayon::current_num_threads().max(1))).max(CHUNK / 4);
    if len > leaf {
        rec(0, len, leaf, data, f, join)
    } else {
        f(0, data)
    }
}

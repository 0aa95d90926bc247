//! Run-time choice of the instruction set for the matcher's kernels, and its AVX2 kernels (the
//! only `unsafe` code of the workspace).
//!
//! The x86-64 baseline that Rust compiles for has SSE2 only: no hardware popcount for the
//! census costs, and 16-bit lanes of 128 bits. [`dispatch`] runs a kernel through a copy
//! compiled for AVX2 and POPCNT (every x86-64 CPU since about 2013) when the CPU reports both
//! at run time, and through the baseline build otherwise; other architectures always take the
//! baseline (NEON is part of aarch64's). A kernel reaches the AVX2 copy only as far as it is
//! inlined into it, so the functions the kernels call are `#[inline(always)]`, and their
//! loops over a row are plain loops: an iterator adapter (`map(..).collect()`) may be compiled
//! out of line, for the baseline. The other loops are written so that they vectorise there:
//! branch-free, with selects or masks instead of conditional stores, and reductions to the
//! first minimum as the smallest `cost << 16 | index` key (`select`).
//!
//! Within it, the loop that the compiler does not vectorise well has an explicit kernel over
//! blocks of 16 disparities: the SGM recurrence ([`path_step_blocks`]). It is integer
//! arithmetic with the same wrapping as the portable loop that finishes its rows, so the
//! results are bit-identical (test `path_step_matches_the_recurrence` in `sgm`).
#![allow(unsafe_code)]

use super::sgm::Step;

/// Whether the AVX2 copies may run: the CPU has AVX2 and POPCNT (the check of "avx2" includes
/// the operating system's support for the AVX register state). Cached by the standard
/// library after the first call.
#[inline(always)]
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Runs `kernel`, compiled for AVX2 and POPCNT where the CPU has them (module doc).
#[inline(always)]
pub(super) fn dispatch<R>(kernel: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: `avx2::run` is compiled for AVX2 and POPCNT; executing those instructions
        // is sound exactly when the running CPU supports them, which `has_avx2` has just
        // confirmed.
        return unsafe { avx2::run(kernel) };
    }
    kernel()
}

/// The whole blocks of 16 disparities of one SGM path step (`sgm::path_step`, whose loop
/// does the rest): writes `out[1 + d]` and adds it to `total[d]` (or writes it there unless
/// `step.accumulate`) for `d < done`, and returns
/// `(done, min L over them)`; `(0, i16::MAX)` without AVX2.
#[inline(always)]
pub(super) fn path_step_blocks(step: Step<'_>, out: &mut [i16], total: &mut [u16]) -> (usize, i16) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: as in `dispatch`: the CPU has AVX2, which `has_avx2` has just confirmed.
        return unsafe { avx2::path_step_blocks(step, out, total) };
    }
    let _ = (step, out, total);
    (0, i16::MAX)
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::{
        __m256i, _mm_extract_epi16, _mm_loadu_si128, _mm_min_epu16, _mm_minpos_epu16,
        _mm256_add_epi16, _mm256_castsi256_si128, _mm256_cvtepu8_epi16, _mm256_extracti128_si256,
        _mm256_loadu_si256, _mm256_min_epi16, _mm256_set1_epi16, _mm256_storeu_si256,
        _mm256_sub_epi16,
    };

    use super::Step;

    /// Disparities per block: 16 `i16` fill a 256-bit register.
    const LANES: usize = 16;

    /// `kernel()` inlined into a function compiled for AVX2 and POPCNT.
    #[target_feature(enable = "avx2,popcnt")]
    pub(super) fn run<R>(kernel: impl FnOnce() -> R) -> R {
        kernel()
    }

    /// 16 values of a block.
    #[target_feature(enable = "avx2")]
    fn load(block: &[i16; LANES]) -> __m256i {
        // SAFETY: `block` is 32 readable bytes, and `loadu` accepts any alignment.
        unsafe { _mm256_loadu_si256(block.as_ptr().cast()) }
    }

    /// Stores 16 values into a block.
    #[target_feature(enable = "avx2")]
    fn store(block: &mut [i16; LANES], value: __m256i) {
        // SAFETY: `block` is 32 writable bytes, and `storeu` accepts any alignment.
        unsafe { _mm256_storeu_si256(block.as_mut_ptr().cast(), value) }
    }

    /// 16 sums of a block.
    #[target_feature(enable = "avx2")]
    fn load_total(block: &[u16; LANES]) -> __m256i {
        // SAFETY: `block` is 32 readable bytes, and `loadu` accepts any alignment.
        unsafe { _mm256_loadu_si256(block.as_ptr().cast()) }
    }

    /// Stores 16 sums into a block.
    #[target_feature(enable = "avx2")]
    fn store_total(block: &mut [u16; LANES], value: __m256i) {
        // SAFETY: `block` is 32 writable bytes, and `storeu` accepts any alignment.
        unsafe { _mm256_storeu_si256(block.as_mut_ptr().cast(), value) }
    }

    /// 16 matching costs widened to `i16`.
    #[target_feature(enable = "avx2")]
    fn load_costs(block: &[u8; LANES]) -> __m256i {
        // SAFETY: `block` is 16 readable bytes, and `loadu` accepts any alignment.
        _mm256_cvtepu8_epi16(unsafe { _mm_loadu_si128(block.as_ptr().cast()) })
    }

    /// The smallest of 16 lanes of unsigned values.
    #[target_feature(enable = "avx2")]
    fn lane_min(lanes: __m256i) -> u16 {
        let halves = _mm_min_epu16(
            _mm256_castsi256_si128(lanes),
            _mm256_extracti128_si256::<1>(lanes),
        );
        _mm_extract_epi16::<0>(_mm_minpos_epu16(halves)) as u16
    }

    /// [`super::path_step_blocks`] with AVX2: the recurrence of `sgm::path_step` on 16
    /// disparities at a time.
    #[target_feature(enable = "avx2")]
    pub(super) fn path_step_blocks(
        step: Step<'_>,
        out: &mut [i16],
        total: &mut [u16],
    ) -> (usize, i16) {
        let nd = step.cost.len();
        let done = nd / LANES * LANES;
        let (costs, _) = step.cost.as_chunks::<LANES>();
        let (below, _) = step.prev[..done].as_chunks::<LANES>();
        let (here, _) = step.prev[1..done + 1].as_chunks::<LANES>();
        let (above, _) = step.prev[2..done + 2].as_chunks::<LANES>();
        let (outs, _) = out[1..done + 1].as_chunks_mut::<LANES>();
        let (totals, _) = total[..done].as_chunks_mut::<LANES>();
        let p1 = _mm256_set1_epi16(step.p1);
        let jump = _mm256_set1_epi16(step.prev_min.wrapping_add(step.p2));
        let prev_min = _mm256_set1_epi16(step.prev_min);
        let mut least = _mm256_set1_epi16(i16::MAX);
        let blocks = outs
            .iter_mut()
            .zip(totals.iter_mut())
            .zip(costs.iter().zip(here.iter().zip(below.iter().zip(above))));
        for ((o, t), (c, (h, (b, a)))) in blocks {
            let neighbour = _mm256_add_epi16(_mm256_min_epi16(load(b), load(a)), p1);
            let best = _mm256_min_epi16(_mm256_min_epi16(load(h), neighbour), jump);
            let value = _mm256_add_epi16(load_costs(c), _mm256_sub_epi16(best, prev_min));
            store(o, value);
            let sum = if step.accumulate {
                _mm256_add_epi16(load_total(t), value)
            } else {
                value
            };
            store_total(t, sum);
            least = _mm256_min_epi16(least, value);
        }
        // Path costs are never negative, so their unsigned minimum is theirs.
        (done, lane_min(least) as i16)
    }
}

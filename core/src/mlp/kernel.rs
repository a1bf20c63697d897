//! Dot-product kernels for row-major matrices stored as f32, f16 ([`F16`]) or int8 with per-row
//! scales: a portable one (any target) and an AVX2+FMA one on x86_64 (F16C for f16), picked at
//! run time from `cpuid` (no std needed). Reduced-precision weights are converted to f32 in the
//! kernel, so activations and accumulation stay f32.
//!
//! A control step is memory-bound: 7.3 MB of weights stream through once per tick. The kernels
//! therefore walk eight rows at a time: each load of `x` serves eight weight rows, and eight
//! independent weight streams keep the memory system busy.

/// Which dot-product implementation a layer uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Plain Rust with 8 independent accumulators; auto-vectorised on every target.
    Portable,
    /// 256-bit AVX2 with FMA (x86_64 only; chosen only when the CPU and OS support it).
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
}

impl Kernel {
    /// The fastest kernel this CPU supports.
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if x86::avx2_fma_available() {
                return Kernel::Avx2Fma;
            }
        }
        Kernel::Portable
    }

    /// Sum of `v`, reading it once at full vector width: the memory floor of a matrix-vector
    /// product over the same bytes (used by the `weight_stream_floor` benchmark).
    pub fn sum(self, v: &[f32]) -> f32 {
        match self {
            Kernel::Portable => portable_sum(v),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => {
                if x86::avx2_fma_available() {
                    // SAFETY: AVX2 is available (checked; cached).
                    unsafe { x86::sum(v) }
                } else {
                    portable_sum(v)
                }
            }
        }
    }

    /// `y[j] = bias[j] + Σ_i rows[j·n + i]·x[i]` for `x = head ‖ tail`, `n = head.len() + tail.len()`.
    ///
    /// Callers guarantee `rows.len() == y.len()·n` and `bias.len() == y.len()`; the layer type
    /// checks this once at load time. Any mismatch here only shortens the loops (no panic).
    pub fn matvec(self, rows: &[f32], head: &[f32], tail: &[f32], bias: &[f32], y: &mut [f32]) {
        let n = head.len() + tail.len();
        if n == 0 || rows.len() < y.len() * n || bias.len() < y.len() {
            y.iter_mut().for_each(|v| *v = f32::NAN);
            return;
        }
        match self {
            Kernel::Portable => portable_matvec(rows, head, tail, bias, y, n),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => {
                if x86::avx2_fma_available() {
                    // SAFETY: the CPU supports AVX2 and FMA (checked just above; cached).
                    unsafe { x86::matvec(rows, head, tail, bias, y, n) }
                } else {
                    portable_matvec(rows, head, tail, bias, y, n)
                }
            }
        }
    }
}

impl Kernel {
    /// [`Kernel::matvec`] with f16 weights (converted to f32 in registers: F16C
    /// `vcvtph2ps` on x86_64 when the CPU has it, else the software conversion).
    pub fn matvec_f16(self, rows: &[F16], head: &[f32], tail: &[f32], bias: &[f32], y: &mut [f32]) {
        let n = head.len() + tail.len();
        if n == 0 || rows.len() < y.len() * n || bias.len() < y.len() {
            y.iter_mut().for_each(|v| *v = f32::NAN);
            return;
        }
        match self {
            Kernel::Portable => portable_matvec_f16(rows, head, tail, bias, y, n),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => {
                if x86::avx2_fma_f16c_available() {
                    // SAFETY: the CPU supports AVX2, FMA and F16C (checked just above; cached).
                    unsafe { x86::matvec_f16(rows, head, tail, bias, y, n) }
                } else {
                    portable_matvec_f16(rows, head, tail, bias, y, n)
                }
            }
        }
    }

    /// [`Kernel::matvec`] with int8 weights and one f32 scale per row:
    /// `y[j] = bias[j] + scales[j]·Σ_i rows[j·n + i]·x[i]`.
    pub fn matvec_i8(
        self,
        rows: &[i8],
        scales: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
    ) {
        let n = head.len() + tail.len();
        if n == 0 || rows.len() < y.len() * n || bias.len() < y.len() || scales.len() < y.len() {
            y.iter_mut().for_each(|v| *v = f32::NAN);
            return;
        }
        match self {
            Kernel::Portable => portable_matvec_i8(rows, scales, head, tail, bias, y, n),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2Fma => {
                if x86::avx2_fma_available() {
                    // SAFETY: the CPU supports AVX2 and FMA (checked just above; cached).
                    unsafe { x86::matvec_i8(rows, scales, head, tail, bias, y, n) }
                } else {
                    portable_matvec_i8(rows, scales, head, tail, bias, y, n)
                }
            }
        }
    }
}

/// An IEEE 754 binary16 value, stored as its bits (little-endian in blobs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(transparent)]
pub struct F16(pub u16);

impl F16 {
    /// Round to nearest, ties to even (what `vcvtps2ph` with rounding mode 0 does); values beyond
    /// ±65504 become ±∞, NaN stays NaN.
    pub fn from_f32(x: f32) -> F16 {
        let bits = x.to_bits();
        let sign = bits & 0x8000_0000;
        let a = bits ^ sign;
        let h = if a >= 0x4780_0000 {
            // |x| ≥ 65536, ∞ or NaN.
            if a > 0x7f80_0000 {
                0x7e00
            } else {
                0x7c00
            }
        } else if a < 0x3880_0000 {
            // Subnormal or zero in f16: adding 0.5 aligns the 10 mantissa bits at the bottom
            // of the f32 and lets the FPU round (to nearest even).
            let magic = f32::from_bits(126 << 23);
            (f32::from_bits(a) + magic).to_bits() - magic.to_bits()
        } else {
            let odd = (a >> 13) & 1;
            // Rebias the exponent and round the 13 dropped bits (a carry may reach ∞: correct).
            (a.wrapping_add(0xc800_0000u32.wrapping_add(0xfff))
                .wrapping_add(odd))
                >> 13
        };
        F16((h as u16) | (sign >> 16) as u16)
    }

    /// Exact widening (every f16 is an f32), branch-free apart from ∞/NaN.
    #[inline]
    pub fn to_f32(self) -> f32 {
        let h = self.0 as u32;
        let sign = (h & 0x8000) << 16;
        let em = h & 0x7fff;
        // Exponent and mantissa shifted into place, then scaled by 2^112 to rebias; this also
        // turns f16 subnormals (read as f32 subnormals) into the right normal f32.
        let v = (f32::from_bits(em << 13) * f32::from_bits(0x7780_0000)).to_bits();
        let bits = if em >= 0x7c00 {
            0x7f80_0000 | ((em & 0x3ff) << 13)
        } else {
            v
        };
        f32::from_bits(bits | sign)
    }
}

/// Symmetric per-row int8 quantisation of `row`: returns `scale = max|w|/127` and writes
/// `q[i] = round(w[i]/scale)` (so `w ≈ scale·q`). An all-zero row gets scale 0.
pub fn quantize_row_i8(row: &[f32], q: &mut [i8]) -> f32 {
    let max = row.iter().fold(0.0f32, |m, &w| m.max(libm::fabsf(w)));
    if max == 0.0 || !max.is_finite() {
        q.iter_mut().for_each(|v| *v = 0);
        return 0.0;
    }
    let scale = max / 127.0;
    for (qi, &w) in q.iter_mut().zip(row) {
        *qi = libm::roundf(w / scale).clamp(-127.0, 127.0) as i8;
    }
    scale
}

fn dot_f16_portable(a: &[F16], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (xa, xb) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += xa[k].to_f32() * xb[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x.to_f32() * y;
    }
    s
}

fn dot_i8_portable(a: &[i8], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (xa, xb) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += xa[k] as f32 * xb[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += *x as f32 * y;
    }
    s
}

fn portable_matvec_f16(
    rows: &[F16],
    head: &[f32],
    tail: &[f32],
    bias: &[f32],
    y: &mut [f32],
    n: usize,
) {
    let h = head.len();
    if n == 0 {
        return; // `Kernel::matvec_f16` has written NaN already; no zero-size chunks
    }
    for ((yj, row), bj) in y.iter_mut().zip(rows.chunks_exact(n)).zip(bias) {
        if let Some((rh, rt)) = row.split_at_checked(h) {
            *yj = bj + dot_f16_portable(rh, head) + dot_f16_portable(rt, tail);
        }
    }
}

fn portable_matvec_i8(
    rows: &[i8],
    scales: &[f32],
    head: &[f32],
    tail: &[f32],
    bias: &[f32],
    y: &mut [f32],
    n: usize,
) {
    let h = head.len();
    if n == 0 {
        return;
    }
    for (((yj, row), bj), sj) in y.iter_mut().zip(rows.chunks_exact(n)).zip(bias).zip(scales) {
        if let Some((rh, rt)) = row.split_at_checked(h) {
            *yj = bj + sj * (dot_i8_portable(rh, head) + dot_i8_portable(rt, tail));
        }
    }
}

/// Portable dot product with 8 accumulators (vectorises to two SSE or one AVX register).
#[inline]
pub fn dot_portable(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ca = a.chunks_exact(8);
    let cb = b.chunks_exact(8);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (xa, xb) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += xa[k] * xb[k];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

fn portable_sum(v: &[f32]) -> f32 {
    let mut acc = [0.0f32; 16];
    let chunks = v.chunks_exact(16);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..16 {
            acc[k] += c[k];
        }
    }
    acc.iter().sum::<f32>() + rest.iter().sum::<f32>()
}

fn portable_matvec(
    rows: &[f32],
    head: &[f32],
    tail: &[f32],
    bias: &[f32],
    y: &mut [f32],
    n: usize,
) {
    let h = head.len();
    if n == 0 {
        return;
    }
    for ((yj, row), bj) in y.iter_mut().zip(rows.chunks_exact(n)).zip(bias) {
        if let Some((rh, rt)) = row.split_at_checked(h) {
            *yj = bj + dot_portable(rh, head) + dot_portable(rt, tail);
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_op_in_unsafe_fn)] // the intrinsics below are the whole body of each unsafe fn
mod x86 {
    use super::F16;
    use core::arch::x86_64::*;
    use core::sync::atomic::{AtomicU8, Ordering};

    /// 0 = not yet probed; else `PROBED | AVX2_FMA_BIT? | F16C_BIT?`.
    static FEATURES: AtomicU8 = AtomicU8::new(0);
    const PROBED: u8 = 1;
    const AVX2_FMA_BIT: u8 = 2;
    const F16C_BIT: u8 = 4;

    fn features() -> u8 {
        match FEATURES.load(Ordering::Relaxed) {
            0 => {
                let f = probe();
                FEATURES.store(f, Ordering::Relaxed);
                f
            }
            f => f,
        }
    }

    pub fn avx2_fma_available() -> bool {
        features() & AVX2_FMA_BIT != 0
    }

    /// AVX2 + FMA + F16C (`vcvtph2ps`), for the f16 kernel.
    pub fn avx2_fma_f16c_available() -> bool {
        let f = features();
        f & AVX2_FMA_BIT != 0 && f & F16C_BIT != 0
    }

    fn probe() -> u8 {
        let leaf1 = __cpuid(1);
        let fma = leaf1.ecx & (1 << 12) != 0;
        let osxsave = leaf1.ecx & (1 << 27) != 0;
        let avx = leaf1.ecx & (1 << 28) != 0;
        let f16c = leaf1.ecx & (1 << 29) != 0;
        if !(fma && osxsave && avx) {
            return PROBED;
        }
        // Leaf 0 gives the highest leaf; leaf 7 is read only if present.
        let max_leaf = __cpuid(0).eax;
        if max_leaf < 7 {
            return PROBED;
        }
        let avx2 = __cpuid_count(7, 0).ebx & (1 << 5) != 0;
        // The OS must save the YMM state on context switches (XCR0 bits 1 and 2).
        // SAFETY: OSXSAVE is set, so xgetbv is available.
        let xcr0 = unsafe { xgetbv0() };
        if !(avx2 && (xcr0 & 0b110) == 0b110) {
            return PROBED;
        }
        PROBED | AVX2_FMA_BIT | if f16c { F16C_BIT } else { 0 }
    }

    #[target_feature(enable = "xsave")]
    unsafe fn xgetbv0() -> u64 {
        _xgetbv(0)
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn hsum(v: __m256) -> f32 {
        let lo = _mm256_castps256_ps128(v);
        let hi = _mm256_extractf128_ps(v, 1);
        let s = _mm_add_ps(lo, hi);
        let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
        let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 0b01));
        _mm_cvtss_f32(s)
    }

    /// The eight-row FMA loop shared by every weight storage type: `load8` widens eight weights
    /// at a pointer into f32 lanes, `widen` one weight (for the tail shorter than 8).
    /// Inlined into each target-feature kernel, so the loads and FMAs compile with its features.
    #[inline(always)]
    unsafe fn dot8_by<T: Copy>(
        r: [*const T; 8],
        x: &[f32],
        load8: impl Fn(*const T) -> __m256,
        widen: impl Fn(T) -> f32,
    ) -> [f32; 8] {
        let n = x.len();
        let xp = x.as_ptr();
        let mut acc = [_mm256_setzero_ps(); 8];
        let mut i = 0;
        while i + 8 <= n {
            let xv = _mm256_loadu_ps(xp.add(i));
            for k in 0..8 {
                acc[k] = _mm256_fmadd_ps(load8(r[k].add(i)), xv, acc[k]);
            }
            i += 8;
        }
        let mut out = [0.0f32; 8];
        for k in 0..8 {
            out[k] = hsum(acc[k]);
        }
        while i < n {
            let xi = *xp.add(i);
            for (k, o) in out.iter_mut().enumerate() {
                *o += widen(*r[k].add(i)) * xi;
            }
            i += 1;
        }
        out
    }

    /// Eight dot products of `x` with rows r0..r7: eight weight streams in flight at once, which
    /// is what keeps a memory-bound matrix-vector product near the machine's read bandwidth.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dot8(r: [*const f32; 8], x: &[f32]) -> [f32; 8] {
        dot8_by(r, x, |p| _mm256_loadu_ps(p), |w| w)
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dot1(r: *const f32, x: &[f32]) -> f32 {
        let n = x.len();
        let xp = x.as_ptr();
        let mut a = _mm256_setzero_ps();
        let mut b = _mm256_setzero_ps();
        let mut i = 0;
        while i + 16 <= n {
            a = _mm256_fmadd_ps(_mm256_loadu_ps(r.add(i)), _mm256_loadu_ps(xp.add(i)), a);
            b = _mm256_fmadd_ps(
                _mm256_loadu_ps(r.add(i + 8)),
                _mm256_loadu_ps(xp.add(i + 8)),
                b,
            );
            i += 16;
        }
        let mut s = hsum(_mm256_add_ps(a, b));
        while i < n {
            s += *r.add(i) * *xp.add(i);
            i += 1;
        }
        s
    }

    /// SAFETY: AVX2 must be available.
    /// Reads `v` as eight interleaved streams (like [`dot8`] reads eight rows), so the floor
    /// gets the same memory-level parallelism as the matrix kernel.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn sum(v: &[f32]) -> f32 {
        let lane = (v.len() / 64) * 8; // floats per stream, a multiple of 8
        let p = v.as_ptr();
        let mut acc = [_mm256_setzero_ps(); 8];
        let mut i = 0;
        while i < lane {
            for k in 0..8 {
                acc[k] = _mm256_add_ps(acc[k], _mm256_loadu_ps(p.add(k * lane + i)));
            }
            i += 8;
        }
        let mut total = _mm256_setzero_ps();
        for a in acc {
            total = _mm256_add_ps(total, a);
        }
        let mut s = hsum(total);
        for &x in v.get(8 * lane..).unwrap_or(&[]) {
            s += x;
        }
        s
    }

    /// Drives an 8-row dot kernel over eight long streams: group g takes rows g, g + m/8,
    /// g + 2m/8, …, so each weight stream walks m/8 consecutive rows (what hardware prefetchers
    /// follow best) instead of all eight restarting at every 8-row block. `emit(row, sum)` gets
    /// each row's dot product with `head ‖ tail`; returns the rows covered, 8·⌊m/8⌋.
    ///
    /// SAFETY: `base` points to `m` rows of `n` elements; `n == head.len() + tail.len()`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)] // the streams' shared geometry; always inlined
    unsafe fn eight_streams<T>(
        base: *const T,
        m: usize,
        n: usize,
        h: usize,
        head: &[f32],
        tail: &[f32],
        dot: impl Fn([*const T; 8], &[f32]) -> [f32; 8],
        mut emit: impl FnMut(usize, f32),
    ) -> usize {
        let groups = m / 8;
        for g in 0..groups {
            let r: [*const T; 8] = core::array::from_fn(|k| base.add((g + k * groups) * n));
            let mut s = dot(r, head);
            if !tail.is_empty() {
                let t = dot(r.map(|p| p.add(h)), tail);
                for k in 0..8 {
                    s[k] += t[k];
                }
            }
            for (k, sum) in s.into_iter().enumerate() {
                emit(g + k * groups, sum);
            }
        }
        8 * groups
    }

    /// SAFETY: AVX2 and FMA must be available; `rows.len() >= y.len()·n`, `bias.len() >= y.len()`,
    /// `n == head.len() + tail.len()` (checked by the caller).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn matvec(
        rows: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
        n: usize,
    ) {
        let h = head.len();
        let m = y.len();
        let base = rows.as_ptr();
        let mut j = eight_streams(
            base,
            m,
            n,
            h,
            head,
            tail,
            |r, x| dot8(r, x),
            |row, sum| {
                if let (Some(yr), Some(b)) = (y.get_mut(row), bias.get(row)) {
                    *yr = b + sum;
                }
            },
        );
        while let (Some(yj), Some(b)) = (y.get_mut(j), bias.get(j)) {
            let r = base.add(j * n);
            *yj = b + dot1(r, head) + dot1(r.add(h), tail);
            j += 1;
        }
    }

    /// Eight f16 rows against `x`: like [`dot8`], each 8-lane load widened with `vcvtph2ps`.
    #[inline]
    #[target_feature(enable = "avx2,fma,f16c")]
    unsafe fn dot8_f16(r: [*const F16; 8], x: &[f32]) -> [f32; 8] {
        dot8_by(
            r,
            x,
            |p| _mm256_cvtph_ps(_mm_loadu_si128(p as *const __m128i)),
            |w| w.to_f32(),
        )
    }

    /// Eight int8 rows against `x` (unscaled sums): `vpmovsxbd` + `vcvtdq2ps` per 8 weights.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn dot8_i8(r: [*const i8; 8], x: &[f32]) -> [f32; 8] {
        dot8_by(
            r,
            x,
            |p| _mm256_cvtepi32_ps(_mm256_cvtepi8_epi32(_mm_loadl_epi64(p as *const __m128i))),
            |w| w as f32,
        )
    }

    /// SAFETY: AVX2, FMA and F16C must be available; lengths as for [`matvec`].
    #[target_feature(enable = "avx2,fma,f16c")]
    pub unsafe fn matvec_f16(
        rows: &[F16],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
        n: usize,
    ) {
        let h = head.len();
        let m = y.len();
        let base = rows.as_ptr();
        let j = eight_streams(
            base,
            m,
            n,
            h,
            head,
            tail,
            |r, x| dot8_f16(r, x),
            |row, sum| {
                if let (Some(yr), Some(b)) = (y.get_mut(row), bias.get(row)) {
                    *yr = b + sum;
                }
            },
        );
        if let (Some(r), Some(b), Some(y)) =
            (rows.get(j * n..m * n), bias.get(j..m), y.get_mut(j..m))
        {
            super::portable_matvec_f16(r, head, tail, b, y, n);
        }
    }

    /// SAFETY: AVX2 and FMA must be available; lengths as for [`matvec`], `scales.len() >= y.len()`.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn matvec_i8(
        rows: &[i8],
        scales: &[f32],
        head: &[f32],
        tail: &[f32],
        bias: &[f32],
        y: &mut [f32],
        n: usize,
    ) {
        let h = head.len();
        let m = y.len();
        let base = rows.as_ptr();
        let j = eight_streams(
            base,
            m,
            n,
            h,
            head,
            tail,
            |r, x| dot8_i8(r, x),
            |row, sum| {
                if let (Some(yr), Some(b), Some(s)) =
                    (y.get_mut(row), bias.get(row), scales.get(row))
                {
                    *yr = b + s * sum;
                }
            },
        );
        if let (Some(r), Some(s), Some(b), Some(y)) = (
            rows.get(j * n..m * n),
            scales.get(j..m),
            bias.get(j..m),
            y.get_mut(j..m),
        ) {
            super::portable_matvec_i8(r, s, head, tail, b, y, n);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_agree_on_odd_shapes() {
        let n_head = 37;
        let n_tail = 3;
        let n = n_head + n_tail;
        let m = 7;
        let rows: [f32; 280] = core::array::from_fn(|i| ((i * 7919) % 101) as f32 / 50.0 - 1.0);
        let x: [f32; 40] = core::array::from_fn(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0);
        let bias = [0.5f32; 7];
        let mut exact = [0.0f64; 7];
        for j in 0..m {
            exact[j] = 0.5
                + (0..n)
                    .map(|i| rows[j * n + i] as f64 * x[i] as f64)
                    .sum::<f64>();
        }
        let mut y = [0.0; 7];
        for k in [Kernel::Portable, Kernel::detect()] {
            k.matvec(&rows, &x[..n_head], &x[n_head..], &bias, &mut y);
            for j in 0..m {
                assert!((y[j] as f64 - exact[j]).abs() < 1e-4, "{k:?} row {j}");
            }
        }
    }

    #[test]
    fn f16_software_conversion_is_exact_and_round_trips() {
        for bits in 0..=u16::MAX {
            let h = F16(bits);
            let f = h.to_f32();
            // Reference widening through f64 arithmetic.
            let e = ((bits >> 10) & 0x1f) as i32;
            let m = (bits & 0x3ff) as f64;
            let mag = match e {
                0 => m * 2f64.powi(-24),
                31 => {
                    if m == 0.0 {
                        f64::INFINITY
                    } else {
                        f64::NAN
                    }
                }
                _ => (1.0 + m / 1024.0) * 2f64.powi(e - 15),
            };
            let want = if bits & 0x8000 != 0 { -mag } else { mag };
            if want.is_nan() {
                assert!(f.is_nan(), "{bits:#06x}");
                assert!(F16::from_f32(f).to_f32().is_nan());
            } else {
                assert_eq!(f as f64, want, "{bits:#06x}");
                assert_eq!(F16::from_f32(f), h, "{bits:#06x} round trip");
            }
        }
    }

    #[test]
    fn f16_rounding_is_to_nearest_even() {
        // Halfway between 1.0 and the next f16 (1 + 2^-10): ties to even (1.0).
        assert_eq!(F16::from_f32(1.0 + 2f32.powi(-11)), F16(0x3c00));
        assert_eq!(F16::from_f32(1.0 + 3.0 * 2f32.powi(-11)), F16(0x3c02));
        assert_eq!(F16::from_f32(65504.0), F16(0x7bff));
        assert_eq!(F16::from_f32(65519.0), F16(0x7bff));
        assert_eq!(F16::from_f32(65520.0), F16(0x7c00));
        assert_eq!(F16::from_f32(-1e9), F16(0xfc00));
        assert_eq!(F16::from_f32(2f32.powi(-25)), F16(0)); // tie to even (zero)
        assert_eq!(F16::from_f32(2f32.powi(-24)), F16(1));
        // Every f32 rounds to one of its two f16 neighbours, the nearer one.
        let mut x = 1.2345e-7f32;
        while x < 7e4 {
            for v in [x, -x] {
                let h = F16::from_f32(v).to_f32() as f64;
                let err = (h - v as f64).abs();
                let next = F16(F16::from_f32(v).0 ^ 1).to_f32() as f64;
                if h.is_finite() && next.is_finite() {
                    assert!(err <= (next - v as f64).abs(), "{v}");
                }
            }
            x *= 1.0137;
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn f16_software_conversion_matches_f16c() {
        if !x86::avx2_fma_f16c_available() {
            return;
        }
        #[target_feature(enable = "avx2,f16c")]
        unsafe fn hw(bits: [u16; 8]) -> [f32; 8] {
            use core::arch::x86_64::*;
            let mut out = [0.0f32; 8];
            // SAFETY: 8 u16 read, 8 f32 written, within the arrays.
            unsafe {
                let v = _mm256_cvtph_ps(_mm_loadu_si128(bits.as_ptr() as *const __m128i));
                _mm256_storeu_ps(out.as_mut_ptr(), v);
            }
            out
        }
        for base in (0..=u16::MAX).step_by(8) {
            let bits: [u16; 8] = core::array::from_fn(|k| base + k as u16);
            // SAFETY: F16C and AVX2 checked above.
            let h = unsafe { hw(bits) };
            for k in 0..8 {
                let s = F16(bits[k]).to_f32();
                assert!(s.to_bits() == h[k].to_bits() || (s.is_nan() && h[k].is_nan()));
            }
        }
    }

    #[test]
    fn reduced_precision_kernels_agree_on_odd_shapes() {
        let (n_head, n_tail, m) = (37, 3, 11);
        let n = n_head + n_tail;
        let rows: [f32; 440] = core::array::from_fn(|i| ((i * 7919) % 101) as f32 / 50.0 - 1.0);
        let x: [f32; 40] = core::array::from_fn(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0);
        let bias: [f32; 11] = core::array::from_fn(|j| j as f32 * 0.1);
        let h: [F16; 440] = core::array::from_fn(|i| F16::from_f32(rows[i]));
        let mut q = [0i8; 440];
        let mut scales = [0.0f32; 11];
        for j in 0..m {
            scales[j] = quantize_row_i8(&rows[j * n..(j + 1) * n], &mut q[j * n..(j + 1) * n]);
        }
        let exact = |w: &dyn Fn(usize) -> f64, j: usize| {
            bias[j] as f64 + (0..n).map(|i| w(j * n + i) * x[i] as f64).sum::<f64>()
        };
        let (mut yh, mut yq) = ([0.0; 11], [0.0; 11]);
        for k in [Kernel::Portable, Kernel::detect()] {
            k.matvec_f16(&h, &x[..n_head], &x[n_head..], &bias, &mut yh);
            k.matvec_i8(&q, &scales, &x[..n_head], &x[n_head..], &bias, &mut yq);
            for j in 0..m {
                let wh = exact(&|i| h[i].to_f32() as f64, j);
                let wq = exact(&|i| q[i] as f64 * scales[i / n] as f64, j);
                assert!((yh[j] as f64 - wh).abs() < 1e-4, "{k:?} f16 row {j}");
                assert!((yq[j] as f64 - wq).abs() < 1e-4, "{k:?} i8 row {j}");
                // And both near the f32 product.
                let w32 = exact(&|i| rows[i] as f64, j);
                assert!((yh[j] as f64 - w32).abs() < 1e-2, "f16 vs f32 row {j}");
                assert!((yq[j] as f64 - w32).abs() < 0.1, "i8 vs f32 row {j}");
            }
        }
    }

    #[test]
    fn int8_quantisation_is_symmetric_per_row() {
        let row = [0.5f32, -1.27, 0.0, 1.0];
        let mut q = [0i8; 4];
        let s = quantize_row_i8(&row, &mut q);
        assert!((s - 0.01).abs() < 1e-7);
        assert_eq!(q, [50, -127, 0, 100]);
        assert_eq!(quantize_row_i8(&[0.0; 4], &mut q), 0.0);
        assert_eq!(q, [0; 4]);
    }

    #[test]
    fn bad_lengths_give_nan_not_panic() {
        let mut z = [0.0; 3];
        Kernel::detect().matvec_f16(&[F16(0); 5], &[1.0; 2], &[], &[0.0; 3], &mut z);
        assert!(z.iter().all(|v| v.is_nan()));
        let mut z = [0.0; 3];
        Kernel::detect().matvec_i8(&[0; 6], &[1.0; 2], &[1.0; 2], &[], &[0.0; 3], &mut z);
        assert!(z.iter().all(|v| v.is_nan()));
        let mut y = [0.0; 3];
        Kernel::detect().matvec(&[1.0; 5], &[1.0; 2], &[], &[0.0; 3], &mut y);
        assert!(y.iter().all(|v| v.is_nan()));
    }
}

//! f32 matrix products for the MLP engine: `C = op(A)·op(B)` with the bias, ReLU or
//! accumulation fused into the store, on a register-blocked microkernel picked at run time
//! (AVX-512, AVX2+FMA, or portable Rust).
//!
//! The one buffer a product needs, B packed in panels, lives in a caller-owned [`Workspace`],
//! allocated once, so a product never allocates.
//!
//! Determinism: every element of C is one chain of multiply-adds over k in increasing order,
//! started from C itself when accumulating (k is cut into blocks, but the chain goes on from
//! the stored partial sum, so the cut is invisible). No element depends on where its tile sits
//! or on how many rows the call has, so splitting rows over threads gives the same bits. The
//! AVX-512 and AVX2 kernels both fuse the multiply-add and so agree bit for bit; the portable
//! kernel rounds the product separately. Single-column products are dot products with 16
//! lanes in a fixed order, the same on every instruction set.

/// Widest panel of B any kernel takes: two AVX-512 vectors.
const PANEL: usize = 32;
/// Rows of k packed at a time: a 12 x 256 block of A stays in L1 while B panels stream from L2
/// (AVX-512), or a 256 x 16 panel of B stays in L1 while A streams from L2 (AVX2).
const K_BLOCK: usize = 256;
/// Most columns of B packed at a time (a workspace sized for fewer packs fewer).
const MAX_N_BLOCK: usize = 512;

pub use crate::isa::Isa;

impl Isa {
    /// How a product's C is cut into kernel calls.
    fn blocking(self) -> Blocking {
        match self {
            Isa::Avx512 => Blocking {
                tile_rows: 12,
                panel: PANEL,
                row_block: 12,
            },
            // A 6 x 16 tile loads 64 bytes of B per 12 multiply-adds, twice the AVX-512 tile's
            // rate: streaming B from L2 for every tile held the kernel to ~55 % of the FMA
            // peak on Zen 3 (1 MiB B reads per 6 rows). Each 16-column panel, packed (16 KiB),
            // stays in L1 instead while 96 rows of A go past it.
            Isa::Avx2Fma => Blocking {
                tile_rows: 6,
                panel: 16,
                row_block: 96,
            },
            Isa::Portable => Blocking {
                tile_rows: 4,
                panel: PANEL,
                row_block: 4,
            },
        }
    }
}

/// The loop order of a product. When `row_block` is one tile, one kernel call per tile of
/// `tile_rows` rows covers all panels of `panel` columns, B streaming past each tile (a
/// row-major B whose panels are whole is read where it is). When it is more, for each block of
/// `row_block` rows, for each panel, one call per tile of the block: each panel is read once
/// per block, so it is packed contiguous, to stay in L1.
struct Blocking {
    tile_rows: usize,
    panel: usize,
    /// A multiple of `tile_rows`.
    row_block: usize,
}

impl Blocking {
    fn streams_b(&self) -> bool {
        self.row_block == self.tile_rows
    }

    fn reads_b_in_place(&self, b_cs: usize, nb: usize) -> bool {
        self.streams_b() && b_cs == 1 && nb.is_multiple_of(self.panel)
    }
}

/// A row-major dense operand, read as it is or transposed.
#[derive(Clone, Copy, Debug)]
pub enum Operand<'a> {
    Rows(&'a [f32]),
    Transposed(&'a [f32]),
}

impl<'a> Operand<'a> {
    fn data(self) -> &'a [f32] {
        match self {
            Operand::Rows(d) | Operand::Transposed(d) => d,
        }
    }

    /// (row stride, column stride) of the `rows x cols` matrix this operand stands for.
    fn strides(self, rows: usize, cols: usize) -> (usize, usize) {
        match self {
            Operand::Rows(_) => (cols, 1),
            Operand::Transposed(_) => (1, rows),
        }
    }
}

/// What the product does with C.
#[derive(Clone, Copy, Debug)]
pub enum Epilogue<'a> {
    /// `C = A·B`.
    Overwrite,
    /// `C += A·B`.
    Accumulate,
    /// `C = A·B + bias` (one bias per column).
    Bias(&'a [f32]),
    /// `C = max(A·B + bias, 0)`.
    BiasRelu(&'a [f32]),
}

/// A row-wise pass over finished rows of a product's C (see [`Workspace::gemm_then`]). Its
/// `finish` is inlined into the product's instruction-set build (mark it `#[inline(always)]`),
/// so it vectorizes for that instruction set as well.
pub trait FinishRows {
    /// `rows` holds whole rows `first_row..` of C, final.
    fn finish(&mut self, first_row: usize, rows: &mut [f32]);
}

/// No pass.
impl FinishRows for () {
    #[inline(always)]
    fn finish(&mut self, _first_row: usize, _rows: &mut [f32]) {}
}

impl<F: FinishRows> FinishRows for &mut F {
    #[inline(always)]
    fn finish(&mut self, first_row: usize, rows: &mut [f32]) {
        (**self).finish(first_row, rows)
    }
}

/// `m x k` times `k x n`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    pub m: usize,
    pub k: usize,
    pub n: usize,
}

/// The packing buffers of one thread's products, and the instruction set it multiplies with.
#[derive(Clone, Debug)]
pub struct Workspace {
    isa: Isa,
    n_block: usize,
    /// Packed B (`K_BLOCK x n_block`, panel by panel), with slack to start it on a 64-byte
    /// boundary.
    buffer: Vec<f32>,
    /// B operands packed once for several products (see [`Workspace::keep`]).
    kept: [KeptB; KEPT_SLOTS],
}

/// How many packed B operands a [`Workspace`] keeps at a time.
pub const KEPT_SLOTS: usize = 2;

/// A whole `k x n` B packed as the products read it: for each column block of `n_block`
/// columns, for each block of `K_BLOCK` rows, its panels.
#[derive(Clone, Debug, Default)]
struct KeptB {
    /// The kept B's shape (0 x 0 until something is kept).
    k: usize,
    n: usize,
    /// Room for `max_n x max_n` (padded to whole panels), with alignment slack.
    buffer: Vec<f32>,
}

impl KeptB {
    /// The packed floats, from the buffer's first 64-byte boundary.
    fn packed(&self) -> &[f32] {
        &self.buffer[aligned_start(&self.buffer)..]
    }
}

/// Floats one packed piece of `kb` rows and `nb` columns takes.
fn piece_len(kb: usize, nb: usize, panel: usize) -> usize {
    kb * nb.next_multiple_of(panel)
}

/// Where B comes from in a product.
#[derive(Clone, Copy)]
enum SourceOfB<'a> {
    /// Packed by the product, block by block.
    Operand(Operand<'a>),
    /// Already packed in a kept slot.
    Kept(usize),
}

/// Floats of slack that let a buffer start on a 64-byte boundary.
const ALIGN_SLACK: usize = 16;

fn aligned_start(buffer: &[f32]) -> usize {
    buffer.as_ptr().align_offset(64).min(ALIGN_SLACK)
}

impl Workspace {
    /// A workspace for products whose B has up to `max_n` columns (wider ones are done in
    /// column blocks), multiplying with the CPU's fastest instruction set.
    pub fn new(max_n: usize) -> Self {
        Self::with_isa(Isa::detect(), max_n)
    }

    /// As [`Workspace::new`] with a given instruction set. Panics if this CPU lacks it.
    pub fn with_isa(isa: Isa, max_n: usize) -> Self {
        assert!(isa.is_available(), "{isa:?} is not available on this CPU");
        let n_block = max_n.max(1).next_multiple_of(PANEL).min(MAX_N_BLOCK);
        let len = K_BLOCK * n_block + ALIGN_SLACK;
        let widest = max_n.max(1);
        let kept_len = widest * widest.next_multiple_of(PANEL) + ALIGN_SLACK;
        Workspace {
            isa,
            n_block,
            buffer: vec![0.0; len],
            kept: std::array::from_fn(|_| KeptB {
                buffer: vec![0.0; kept_len],
                ..KeptB::default()
            }),
        }
    }

    /// Packs the `k x n` matrix `op(b)` into kept slot `slot` (replacing what it held), for
    /// [`Workspace::gemm_kept_then`]: a layer's weights multiplied block of rows by block of
    /// rows are packed once per pass instead of once per block. `k` and `n` are at most the
    /// workspace's `max_n`.
    ///
    /// Unlike a product, the packing is not compiled for the ISA as well: it is a copy bound by
    /// memory, and an AVX2 build of it measured the same in an update.
    pub fn keep(&mut self, slot: usize, k: usize, n: usize, b: Operand<'_>) {
        let panel = self.isa.blocking().panel;
        let kept = &mut self.kept[slot];
        let start = aligned_start(&kept.buffer);
        let room = kept.buffer.len() - start;
        assert!(
            piece_len(k, n, panel) <= room && b.data().len() >= k * n,
            "keep {k} x {n} from {} floats: room for {room} packed",
            b.data().len()
        );
        (kept.k, kept.n) = (k, n);
        if n == 1 {
            // A single column is multiplied as a vector, as it is (see `gemm_impl`).
            kept.buffer[start..start + k].copy_from_slice(&b.data()[..k]);
            return;
        }
        let (rs, cs) = b.strides(k, n);
        let mut offset = start;
        for n0 in (0..n).step_by(self.n_block) {
            let nb = self.n_block.min(n - n0);
            for k0 in (0..k).step_by(K_BLOCK) {
                let kb = K_BLOCK.min(k - k0);
                let block = BlockOfB {
                    b: b.data(),
                    rs,
                    cs,
                    k0,
                    kb,
                    n0,
                    nb,
                };
                let len = piece_len(kb, nb, panel);
                pack_b(
                    &block,
                    panel,
                    &mut kept.buffer[offset..offset + len],
                    self.isa != Isa::Portable,
                );
                offset += len;
            }
        }
    }

    /// `C (m x n, row-major) = op(A) (m x k) · op(B) (k x n)`, then the epilogue. `A` and `B`
    /// are dense row-major as stored (`Transposed(b)` holds an `n x k` matrix).
    pub fn gemm(
        &mut self,
        dims: Dims,
        a: Operand<'_>,
        b: Operand<'_>,
        c: &mut [f32],
        epilogue: Epilogue<'_>,
    ) {
        self.gemm_then(dims, a, b, c, epilogue, ())
    }

    /// As [`Workspace::gemm`], then `finish.finish(first_row, rows)` on every row of C once, in
    /// blocks of whole finished rows (`rows` holds rows `first_row..` of C): a row-wise pass
    /// such as a LayerNorm then runs on each block while it is still in L1 when the product
    /// takes one pass over C (k <= 256 and n within one column block), else once on all of C
    /// at the end. Nothing is called when C is empty.
    pub fn gemm_then<F: FinishRows>(
        &mut self,
        dims: Dims,
        a: Operand<'_>,
        b: Operand<'_>,
        c: &mut [f32],
        epilogue: Epilogue<'_>,
        mut finish: F,
    ) {
        self.gemm_from(dims, a, SourceOfB::Operand(b), c, epilogue, &mut finish)
    }

    /// As [`Workspace::gemm_then`] with B the `dims.k x dims.n` matrix kept in `slot` (see
    /// [`Workspace::keep`]): the same bits as passing that B.
    pub fn gemm_kept_then<F: FinishRows>(
        &mut self,
        slot: usize,
        dims: Dims,
        a: Operand<'_>,
        c: &mut [f32],
        epilogue: Epilogue<'_>,
        mut finish: F,
    ) {
        let kept = &self.kept[slot];
        assert!(
            (kept.k, kept.n) == (dims.k, dims.n),
            "gemm {dims:?} with the kept {} x {} B of slot {slot}",
            kept.k,
            kept.n
        );
        self.gemm_from(dims, a, SourceOfB::Kept(slot), c, epilogue, &mut finish)
    }

    fn gemm_from<F: FinishRows>(
        &mut self,
        dims: Dims,
        a: Operand<'_>,
        b: SourceOfB<'_>,
        c: &mut [f32],
        epilogue: Epilogue<'_>,
        finish: &mut F,
    ) {
        // The packing and single-column loops, and `finish` (inlined), vectorize wider when
        // compiled for the ISA too.
        let isa = self.isa;
        isa.compiled_for(
            #[inline(always)]
            || self.gemm_impl(dims, a, b, c, epilogue, finish),
        )
    }

    #[inline(always)]
    fn gemm_impl<F: FinishRows>(
        &mut self,
        dims: Dims,
        a: Operand<'_>,
        b_source: SourceOfB<'_>,
        c: &mut [f32],
        epilogue: Epilogue<'_>,
        finish: &mut F,
    ) {
        let Dims { m, k, n } = dims;
        let (b, b_len) = match b_source {
            SourceOfB::Operand(b) => (b, b.data().len()),
            // An operand that is never read stands in for a kept B (its packed copy is read).
            SourceOfB::Kept(_) => (Operand::Rows(&[]), k * n),
        };
        assert!(
            a.data().len() >= m * k && b_len >= k * n && c.len() >= m * n,
            "gemm {dims:?}: operands of {}, {b_len} and {} floats",
            a.data().len(),
            c.len()
        );
        let (bias, relu) = match epilogue {
            Epilogue::Bias(bias) => (Some(bias), false),
            Epilogue::BiasRelu(bias) => (Some(bias), true),
            Epilogue::Overwrite | Epilogue::Accumulate => (None, false),
        };
        if let Some(bias) = bias {
            assert!(bias.len() >= n, "gemm {dims:?}: bias of {}", bias.len());
        }
        if m == 0 || n == 0 {
            return;
        }
        let (a_rs, a_cs) = a.strides(m, k);
        let (b_rs, b_cs) = b.strides(k, n);
        let (a, b) = (a.data(), b.data());
        if n == 1 {
            // A single column (a critic's output layer) would fill 1 of 32 lanes of a tile.
            let accumulate = matches!(epilogue, Epilogue::Accumulate);
            let column = match b_source {
                SourceOfB::Kept(slot) => &self.kept[slot].packed()[..k],
                SourceOfB::Operand(_) => &b[..k],
            };
            matrix_vector(m, k, a, a_cs == 1, column, &mut c[..m], accumulate);
            if let Some(bias) = bias {
                for v in &mut c[..m] {
                    *v += bias[0];
                    if relu {
                        *v = v.max(0.0);
                    }
                }
            }
            finish.finish(0, &mut c[..m]);
            return;
        }
        let isa = self.isa;
        let blocking = isa.blocking();
        let (tile_rows, panel) = (blocking.tile_rows, blocking.panel);
        let one_pass = k <= K_BLOCK && n <= self.n_block;
        let start = aligned_start(&self.buffer);
        let packed_b = &mut self.buffer[start..start + K_BLOCK * self.n_block];
        let mut kept_pieces = match b_source {
            SourceOfB::Kept(slot) => Some(self.kept[slot].packed()),
            SourceOfB::Operand(_) => None,
        };
        for n0 in (0..n).step_by(self.n_block) {
            let nb = self.n_block.min(n - n0);
            // One pass even when k = 0, so the epilogue still writes C.
            let mut k0 = 0;
            loop {
                let kb = K_BLOCK.min(k - k0);
                let last = k0 + kb == k;
                let (b_ptr, b_stride, b_panel_step) = if let Some(pieces) = kept_pieces.as_mut() {
                    // The next piece, in the order `keep` packed them.
                    let (piece, rest) = pieces.split_at(piece_len(kb, nb, panel));
                    *pieces = rest;
                    (piece.as_ptr(), panel, kb * panel)
                } else if blocking.reads_b_in_place(b_cs, nb) {
                    // Each k row of a panel is `panel` contiguous floats either way.
                    (b[k0 * b_rs + n0..].as_ptr(), b_rs, panel)
                } else {
                    let block = BlockOfB {
                        b,
                        rs: b_rs,
                        cs: b_cs,
                        k0,
                        kb,
                        n0,
                        nb,
                    };
                    pack_b(&block, panel, packed_b, isa != Isa::Portable);
                    (packed_b.as_ptr(), panel, kb * panel)
                };
                // The kernel call for rows `m0..` and columns `j0..j0 + cols` (whole panels),
                // writing C at `c_tile` (element (m0, n0 + j0)).
                let tile_at = |m0: usize, j0: usize, cols: usize, c_tile: *mut f32| {
                    // A is read in place, row by row or (transposed) column by column: a
                    // column of a tile is `rows` contiguous floats. Packing it measured slower.
                    let (a_start, a_columns, a_stride) = if a_cs == 1 {
                        (m0 * a_rs + k0, false, a_rs)
                    } else {
                        (k0 * a_cs + m0, true, a_cs)
                    };
                    Tile {
                        k: kb,
                        // With k = 0 nothing of A is read (and A may be empty).
                        a: a[a_start.min(a.len())..].as_ptr(),
                        a_columns,
                        a_stride,
                        b: b_ptr.wrapping_add(j0 / panel * b_panel_step),
                        b_stride,
                        b_panel_step,
                        panel,
                        c: c_tile,
                        ldc: n,
                        cols,
                        load_c: k0 > 0 || matches!(epilogue, Epilogue::Accumulate),
                        bias: match bias {
                            Some(bias) if last => bias[n0 + j0..].as_ptr(),
                            _ => std::ptr::null(),
                        },
                        relu: relu && last,
                    }
                };
                // SAFETY (both loops): the asserts above keep each tile's `rows x k` block of
                // A, its panels of B (in place, or packed), its `rows x cols` block of C and
                // `cols` biases inside their slices; `c` is a unique borrow.
                if blocking.streams_b() {
                    // One call per row tile for all its panels.
                    for m0 in (0..m).step_by(tile_rows) {
                        let rows = tile_rows.min(m - m0);
                        let c_tile = c[m0 * n + n0..].as_mut_ptr();
                        unsafe { run_tile(isa, rows, &tile_at(m0, 0, nb, c_tile)) };
                        if k0 == 0 {
                            let next = (m0 + tile_rows).min(m);
                            let next_end = (m0 + 2 * tile_rows).min(m);
                            prefetch_rows(&c[next * n..next_end * n]);
                        }
                        if one_pass {
                            finish.finish(m0, &mut c[m0 * n..(m0 + rows) * n]);
                        }
                    }
                } else {
                    // Each panel once per row block, in L1 while the block's tiles go by.
                    for block_start in (0..m).step_by(blocking.row_block) {
                        let block_end = (block_start + blocking.row_block).min(m);
                        for j0 in (0..nb).step_by(panel) {
                            let cols = panel.min(nb - j0);
                            let c_tile = c[block_start * n + n0 + j0..].as_mut_ptr();
                            let first_tile = tile_at(block_start, j0, cols, c_tile);
                            unsafe {
                                run_column_of_tiles(isa, block_end - block_start, first_tile)
                            };
                        }
                        if one_pass {
                            finish.finish(block_start, &mut c[block_start * n..block_end * n]);
                        }
                    }
                }
                k0 += kb;
                if last {
                    break;
                }
            }
        }
        if !one_pass {
            finish.finish(0, &mut c[..m * n]);
        }
    }
}

/// `c = A·b (+ c when accumulating)` for an `m x k` A, stored row-major (`a_rows`) or as its
/// `k x m` transpose.
#[inline(always)] // into the ISA builds of `gemm_impl`, so it vectorizes for them
fn matrix_vector(
    m: usize,
    k: usize,
    a: &[f32],
    a_rows: bool,
    b: &[f32],
    c: &mut [f32],
    accumulate: bool,
) {
    if a_rows {
        for (i, c_i) in c.iter_mut().enumerate() {
            let d = dot(&a[i * k..(i + 1) * k], b);
            *c_i = if accumulate { *c_i + d } else { d };
        }
    } else {
        if !accumulate {
            c.fill(0.0);
        }
        for (a_row, &b_p) in a.chunks_exact(m).zip(b) {
            for (c_i, &a_ip) in c.iter_mut().zip(a_row) {
                *c_i += a_ip * b_p;
            }
        }
    }
}

/// Independent addition chains of a row reduction ([`dot`], [`sum_map`]), in a fixed order, so
/// the result does not depend on the vector width: one AVX-512 or two AVX2 vectors. (Eight
/// lanes took half-width vectors; 32, or a pairwise total, made the compiler pair scalars.)
const REDUCTION_LANES: usize = 16;

/// Dot product in [`REDUCTION_LANES`] independent chains, so it vectorizes.
#[inline(always)]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; REDUCTION_LANES];
    let (a_chunks, b_chunks) = (
        a.chunks_exact(REDUCTION_LANES),
        b.chunks_exact(REDUCTION_LANES),
    );
    let tail: f32 = a_chunks
        .remainder()
        .iter()
        .zip(b_chunks.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in a_chunks.zip(b_chunks) {
        for l in 0..REDUCTION_LANES {
            lanes[l] += x[l] * y[l];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// Sum of `term(x)` over `x`, in [`REDUCTION_LANES`] independent chains like [`dot`].
#[inline(always)]
pub(crate) fn sum_map(x: &[f32], term: impl Fn(f32) -> f32) -> f32 {
    let mut lanes = [0.0f32; REDUCTION_LANES];
    let chunks = x.chunks_exact(REDUCTION_LANES);
    let tail: f32 = chunks.remainder().iter().map(|&v| term(v)).sum();
    for chunk in chunks {
        for l in 0..REDUCTION_LANES {
            lanes[l] += term(chunk[l]);
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// Asks for the cache lines of `rows` ahead of writing them: the rows a pass writes next are
/// usually cold in an update, and a store that misses waits for its line.
#[inline(always)]
pub(crate) fn prefetch_rows(rows: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    for line in rows.chunks(16) {
        // SAFETY: a prefetch of an address inside a slice has no effect but on the caches.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                line.as_ptr() as *const i8
            )
        };
    }
}

/// The block `B[k0..k0+kb, n0..n0+nb]` of a B stored with strides `rs` (rows) and `cs`.
struct BlockOfB<'a> {
    b: &'a [f32],
    rs: usize,
    cs: usize,
    k0: usize,
    kb: usize,
    n0: usize,
    nb: usize,
}

/// Copies `block` into panels of `panel` columns, each `kb x panel` row-major, zero-padded on
/// the right.
#[inline(always)] // into the ISA builds of `gemm_impl`, so it vectorizes for them
fn pack_b(block: &BlockOfB<'_>, panel: usize, out: &mut [f32], transpose_in_registers: bool) {
    match panel {
        16 => pack_b_panels::<16>(block, out, transpose_in_registers),
        PANEL => pack_b_panels::<PANEL>(block, out, transpose_in_registers),
        _ => unreachable!("panels of {panel} columns"),
    }
}

/// [`pack_b`] for panels of `P` columns.
#[inline(always)]
fn pack_b_panels<const P: usize>(
    block: &BlockOfB<'_>,
    out: &mut [f32],
    transpose_in_registers: bool,
) {
    let &BlockOfB {
        b,
        rs,
        cs,
        k0,
        kb,
        n0,
        nb,
    } = block;
    for (panel, j0) in (0..nb).step_by(P).enumerate() {
        let cols = P.min(nb - j0);
        let dst = &mut out[panel * kb * P..(panel + 1) * kb * P];
        if cs == 1 && cols == P {
            // Fixed-size copies: a few vector moves per row instead of a memcpy call.
            for (p, row) in dst.chunks_exact_mut(P).enumerate() {
                let src = (k0 + p) * rs + n0 + j0;
                let src: &[f32; P] = b[src..src + P].try_into().expect("P floats");
                let row: &mut [f32; P] = row.try_into().expect("P floats");
                *row = *src;
            }
        } else if cs == 1 {
            for (p, row) in dst.chunks_exact_mut(P).enumerate() {
                let src = (k0 + p) * rs + n0 + j0;
                row[..cols].copy_from_slice(&b[src..src + cols]);
                row[cols..].fill(0.0);
            }
        } else {
            // B read transposed: each column is a contiguous run of the stored matrix. Whole
            // 8 x 8 blocks go through vector registers, the rest one float at a time.
            let (full_cols, full_k) = if rs == 1 && transpose_in_registers {
                (cols / 8 * 8, kb / 8 * 8)
            } else {
                (0, 0)
            };
            for j in (0..full_cols).step_by(8) {
                let src = &b[(n0 + j0 + j) * cs + k0..];
                for p in (0..full_k).step_by(8) {
                    assert!(src.len() >= 7 * cs + p + 8 && dst.len() >= (p + 7) * P + j + 8);
                    // SAFETY: the assert keeps the 8 x 8 blocks inside the slices, and
                    // `transpose_in_registers` says the CPU has AVX.
                    #[cfg(target_arch = "x86_64")]
                    unsafe {
                        transpose_8x8(src[p..].as_ptr(), cs, dst[p * P + j..].as_mut_ptr(), P)
                    };
                }
            }
            for j in 0..P {
                if j < full_cols {
                    let src = &b[(n0 + j0 + j) * cs + k0 * rs..];
                    for p in full_k..kb {
                        dst[p * P + j] = src[p * rs];
                    }
                    continue;
                }
                if j < cols {
                    let src = &b[(n0 + j0 + j) * cs + k0 * rs..];
                    for (p, d) in dst.iter_mut().skip(j).step_by(P).enumerate() {
                        *d = src[p * rs];
                    }
                } else {
                    for d in dst.iter_mut().skip(j).step_by(P) {
                        *d = 0.0;
                    }
                }
            }
        }
    }
}

/// Writes the transpose of the 8 x 8 block at `src` (rows `src_stride` apart) into rows
/// `dst_stride` apart at `dst`: 24 shuffles instead of 64 scalar strided loads and stores.
///
/// # Safety
/// The CPU must have AVX, and both blocks must lie inside their allocations.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn transpose_8x8(src: *const f32, src_stride: usize, dst: *mut f32, dst_stride: usize) {
    use std::arch::x86_64::*;
    unsafe {
        let r: [__m256; 8] = std::array::from_fn(|i| _mm256_loadu_ps(src.add(i * src_stride)));
        let t: [__m256; 8] = std::array::from_fn(|i| {
            let (x, y) = (r[i / 2 * 2], r[i / 2 * 2 + 1]);
            if i % 2 == 0 {
                _mm256_unpacklo_ps(x, y)
            } else {
                _mm256_unpackhi_ps(x, y)
            }
        });
        // Rows 0-3 and 4-7 of the block, each as [lanes 0-3 | lanes 4-7] halves.
        let u: [__m256; 8] = std::array::from_fn(|i| {
            let group = i / 4 * 4;
            let (x, y) = (t[group + i % 4 / 2], t[group + 2 + i % 4 / 2]);
            if i % 2 == 0 {
                _mm256_shuffle_ps::<0x44>(x, y)
            } else {
                _mm256_shuffle_ps::<0xEE>(x, y)
            }
        });
        for i in 0..4 {
            _mm256_storeu_ps(
                dst.add(i * dst_stride),
                _mm256_permute2f128_ps::<0x20>(u[i], u[4 + i]),
            );
            _mm256_storeu_ps(
                dst.add((4 + i) * dst_stride),
                _mm256_permute2f128_ps::<0x31>(u[i], u[4 + i]),
            );
        }
    }
}

/// One kernel call: `rows x cols` of C from a `rows x k` block of A and a `k x cols` block of
/// B, panel after panel of `panel` columns (the last one may be narrower).
#[derive(Clone, Copy)]
struct Tile {
    k: usize,
    a: *const f32,
    /// A is stored column after column (element (i, p) at `i + p * a_stride`), else row after
    /// row (at `i * a_stride + p`).
    a_columns: bool,
    a_stride: usize,
    /// Element (p, j) of panel q of B is at `b + q * b_panel_step + p * b_stride + j`, and
    /// every panel holds `panel` readable columns (zero-padded when packed).
    b: *const f32,
    b_stride: usize,
    b_panel_step: usize,
    panel: usize,
    c: *mut f32,
    ldc: usize,
    cols: usize,
    /// Start from C (accumulate) instead of 0.
    load_c: bool,
    /// Add `bias[..cols]` at the end (null: none).
    bias: *const f32,
    relu: bool,
}

impl Tile {
    /// The tile `rows` rows further down (A and C; B is the same).
    fn moved_down(&self, rows: usize) -> Tile {
        let a_row_step = if self.a_columns { 1 } else { self.a_stride };
        Tile {
            // With k = 0 nothing of A is read, and A may be empty: no offset is dereferenced.
            a: self.a.wrapping_add(rows * a_row_step),
            c: self.c.wrapping_add(rows * self.ldc),
            ..*self
        }
    }

    /// (offset of panel q's first column, its column count) for each panel.
    fn panels(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.cols)
            .step_by(self.panel)
            .map(|j0| (j0, self.panel.min(self.cols - j0)))
    }
}

/// Calls `$kernel::<R, $extra..>` for the runtime row count, R in the listed range.
macro_rules! by_rows {
    ($rows:expr, $tile:expr, $kernel:ident[$e1:tt], [$($r:literal)*]) => {
        match $rows {
            $($r => $kernel::<$r, $e1>($tile),)*
            rows => unreachable!("{rows} rows in one tile"),
        }
    };
    ($rows:expr, $tile:expr, $kernel:ident[$e1:tt, $e2:tt], [$($r:literal)*]) => {
        match $rows {
            $($r => $kernel::<$r, $e1, $e2>($tile),)*
            rows => unreachable!("{rows} rows in one tile"),
        }
    };
}

/// # Safety
/// `tile` must satisfy [`Tile`]'s bounds for `rows` rows, and `isa` must be available.
unsafe fn run_tile(isa: Isa, rows: usize, tile: &Tile) {
    unsafe {
        match (isa, tile.cols <= 16, tile.a_columns) {
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, true, true) => {
                by_rows!(rows, tile, tile_avx512[1, true], [1 2 3 4 5 6 7 8 9 10 11 12])
            }
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, true, false) => {
                by_rows!(rows, tile, tile_avx512[1, false], [1 2 3 4 5 6 7 8 9 10 11 12])
            }
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, false, true) => {
                by_rows!(rows, tile, tile_avx512[2, true], [1 2 3 4 5 6 7 8 9 10 11 12])
            }
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512, false, false) => {
                by_rows!(rows, tile, tile_avx512[2, false], [1 2 3 4 5 6 7 8 9 10 11 12])
            }
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2Fma, _, true) => by_rows!(rows, tile, tile_avx2[true], [1 2 3 4 5 6]),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2Fma, _, false) => by_rows!(rows, tile, tile_avx2[false], [1 2 3 4 5 6]),
            (Isa::Portable, _, true) => by_rows!(rows, tile, tile_portable[true], [1 2 3 4]),
            (Isa::Portable, _, false) => by_rows!(rows, tile, tile_portable[false], [1 2 3 4]),
            #[allow(unreachable_patterns)]
            _ => unreachable!("{isa:?} is compiled for x86_64 only"),
        }
    }
}

/// The tiles of `rows` rows from `first`'s down, one under another: `first` with A and C
/// moved down by `tile_rows` rows at a time.
///
/// # Safety
/// As [`run_tile`], for the whole column of `rows` rows.
unsafe fn run_column_of_tiles(isa: Isa, rows: usize, first: Tile) {
    unsafe {
        match (isa, first.a_columns) {
            // One call per column: a call per 6-row tile cost a few % of an update on Zen 3.
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2Fma, true) => column_of_tiles_avx2::<true>(rows, first),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2Fma, false) => column_of_tiles_avx2::<false>(rows, first),
            _ => {
                let tile_rows = isa.blocking().tile_rows;
                let mut tile = first;
                for m0 in (0..rows).step_by(tile_rows) {
                    run_tile(isa, tile_rows.min(rows - m0), &tile);
                    tile = tile.moved_down(tile_rows);
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn column_of_tiles_avx2<const A_COLUMNS: bool>(rows: usize, first: Tile) {
    let mut tile = first;
    let mut left = rows;
    unsafe {
        while left >= 6 {
            tile_avx2::<6, A_COLUMNS>(&tile);
            tile = tile.moved_down(6);
            left -= 6;
        }
        if left > 0 {
            by_rows!(left, &tile, tile_avx2[A_COLUMNS], [1 2 3 4 5]);
        }
    }
}

/// (stride between rows, stride between columns) of a tile's A.
#[inline(always)]
fn a_strides<const A_COLUMNS: bool>(t: &Tile) -> (usize, usize) {
    if A_COLUMNS {
        (1, t.a_stride)
    } else {
        (t.a_stride, 1)
    }
}

/// `R` rows x `V` vectors of 16 columns per panel (`V` = 1 for a narrow output layer: half
/// the work), panel after panel.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tile_avx512<const R: usize, const V: usize, const A_COLUMNS: bool>(t: &Tile) {
    use std::arch::x86_64::*;
    let (a_rs, a_cs) = a_strides::<A_COLUMNS>(t);
    for (q, (j0, cols)) in t.panels().enumerate() {
        let masks: [__mmask16; V] = std::array::from_fn(|v| {
            let n = cols.saturating_sub(16 * v).min(16);
            ((1u32 << n) - 1) as __mmask16
        });
        unsafe {
            let c0 = t.c.add(j0);
            let mut acc = [[_mm512_setzero_ps(); V]; R];
            if t.load_c {
                for (i, row) in acc.iter_mut().enumerate() {
                    let c = c0.add(i * t.ldc);
                    for (v, (acc, &mask)) in row.iter_mut().zip(&masks).enumerate() {
                        *acc = _mm512_maskz_loadu_ps(mask, c.add(16 * v));
                    }
                }
            }
            let (mut a, mut b) = (t.a, t.b.add(q * t.b_panel_step));
            for _ in 0..t.k {
                let bv: [__m512; V] = std::array::from_fn(|v| _mm512_loadu_ps(b.add(16 * v)));
                for (i, row) in acc.iter_mut().enumerate() {
                    let x = _mm512_set1_ps(*a.add(i * a_rs));
                    for (acc, &bv) in row.iter_mut().zip(&bv) {
                        *acc = _mm512_fmadd_ps(x, bv, *acc);
                    }
                }
                a = a.add(a_cs);
                b = b.add(t.b_stride);
            }
            if !t.bias.is_null() {
                let bias: [__m512; V] = std::array::from_fn(|v| {
                    _mm512_maskz_loadu_ps(masks[v], t.bias.add(j0 + 16 * v))
                });
                for row in acc.iter_mut() {
                    for (acc, &bias) in row.iter_mut().zip(&bias) {
                        *acc = _mm512_add_ps(*acc, bias);
                        if t.relu {
                            *acc = _mm512_max_ps(*acc, _mm512_setzero_ps());
                        }
                    }
                }
            }
            for (i, row) in acc.iter().enumerate() {
                let c = c0.add(i * t.ldc);
                for (v, (&acc, &mask)) in row.iter().zip(&masks).enumerate() {
                    _mm512_mask_storeu_ps(c.add(16 * v), mask, acc);
                }
            }
        }
    }
}

/// `R` rows x 16 columns in 2R ymm accumulators (R = 6 fills 12 of the 16 registers), panel
/// after panel of at most 16 columns.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile_avx2<const R: usize, const A_COLUMNS: bool>(t: &Tile) {
    use std::arch::x86_64::*;
    let (a_rs, a_cs) = a_strides::<A_COLUMNS>(t);
    for (q, (j0, cols)) in t.panels().enumerate() {
        debug_assert!(cols <= 16);
        unsafe {
            let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            let m0 = _mm256_cmpgt_epi32(_mm256_set1_epi32(cols as i32), lanes);
            let m1 = _mm256_cmpgt_epi32(_mm256_set1_epi32(cols as i32 - 8), lanes);
            let c0 = t.c.add(j0);
            let mut acc = [[_mm256_setzero_ps(); 2]; R];
            if t.load_c {
                for (i, row) in acc.iter_mut().enumerate() {
                    let c = c0.add(i * t.ldc);
                    row[0] = _mm256_maskload_ps(c, m0);
                    row[1] = _mm256_maskload_ps(c.add(8), m1);
                }
            }
            let (mut a, mut b) = (t.a, t.b.add(q * t.b_panel_step));
            for _ in 0..t.k {
                let b0 = _mm256_loadu_ps(b);
                let b1 = _mm256_loadu_ps(b.add(8));
                for (i, row) in acc.iter_mut().enumerate() {
                    let x = _mm256_set1_ps(*a.add(i * a_rs));
                    row[0] = _mm256_fmadd_ps(x, b0, row[0]);
                    row[1] = _mm256_fmadd_ps(x, b1, row[1]);
                }
                a = a.add(a_cs);
                b = b.add(t.b_stride);
            }
            if !t.bias.is_null() {
                let bias = t.bias.add(j0);
                let bias = [
                    _mm256_maskload_ps(bias, m0),
                    _mm256_maskload_ps(bias.add(8), m1),
                ];
                for row in acc.iter_mut() {
                    for (v, b) in row.iter_mut().zip(bias) {
                        *v = _mm256_add_ps(*v, b);
                        if t.relu {
                            *v = _mm256_max_ps(*v, _mm256_setzero_ps());
                        }
                    }
                }
            }
            for (i, row) in acc.iter().enumerate() {
                let c = c0.add(i * t.ldc);
                // A masked store is microcoded on Zen 3 (~12 cycles; 12 of them are ~10 % of
                // a 6 x 16 x 256 tile): full panels, nearly all of them, store plainly.
                if cols == 16 {
                    _mm256_storeu_ps(c, row[0]);
                    _mm256_storeu_ps(c.add(8), row[1]);
                } else {
                    _mm256_maskstore_ps(c, m0, row[0]);
                    _mm256_maskstore_ps(c.add(8), m1, row[1]);
                }
            }
        }
    }
}

unsafe fn tile_portable<const R: usize, const A_COLUMNS: bool>(t: &Tile) {
    // Strips of eight columns: R x 8 accumulators fit the baseline's 16 vector registers
    // (a whole 32-column row of them does not, and the compiler then leaves them scalar).
    const STRIP: usize = 8;
    let (a_rs, a_cs) = a_strides::<A_COLUMNS>(t);
    for (q, (p0, panel_cols)) in t.panels().enumerate() {
        for s0 in (0..panel_cols).step_by(STRIP) {
            let (j0, cols) = (p0 + s0, STRIP.min(panel_cols - s0));
            unsafe {
                let mut acc = [[0.0f32; STRIP]; R];
                if t.load_c {
                    for (i, row) in acc.iter_mut().enumerate() {
                        let c = t.c.add(i * t.ldc + j0);
                        for (j, v) in row.iter_mut().enumerate().take(cols) {
                            *v = *c.add(j);
                        }
                    }
                }
                let (mut a, mut b) = (t.a, t.b.add(q * t.b_panel_step + s0));
                for _ in 0..t.k {
                    let bv = *(b as *const [f32; STRIP]);
                    for (i, row) in acc.iter_mut().enumerate() {
                        let x = *a.add(i * a_rs);
                        for j in 0..STRIP {
                            row[j] += x * bv[j];
                        }
                    }
                    a = a.add(a_cs);
                    b = b.add(t.b_stride);
                }
                for (i, row) in acc.iter().enumerate() {
                    let c = t.c.add(i * t.ldc + j0);
                    for (j, &v) in row.iter().enumerate().take(cols) {
                        *c.add(j) = if t.bias.is_null() {
                            v
                        } else {
                            let v = v + *t.bias.add(j0 + j);
                            if t.relu {
                                v.max(0.0)
                            } else {
                                v
                            }
                        };
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn isas() -> Vec<Isa> {
        [Isa::Avx512, Isa::Avx2Fma, Isa::Portable]
            .into_iter()
            .filter(|isa| isa.is_available())
            .collect()
    }

    fn random(rng: &mut Rng, len: usize) -> Vec<f32> {
        (0..len).map(|_| rng.symmetric(1.0)).collect()
    }

    /// f64 reference of `epilogue(op(A)·op(B))`.
    fn reference(
        dims: Dims,
        a: Operand<'_>,
        b: Operand<'_>,
        c: &[f32],
        epilogue: Epilogue<'_>,
    ) -> Vec<f64> {
        let Dims { m, k, n } = dims;
        let at = |i: usize, p: usize| match a {
            Operand::Rows(d) => d[i * k + p],
            Operand::Transposed(d) => d[p * m + i],
        } as f64;
        let bt = |p: usize, j: usize| match b {
            Operand::Rows(d) => d[p * n + j],
            Operand::Transposed(d) => d[j * k + p],
        } as f64;
        let mut out = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                let s: f64 = (0..k).map(|p| at(i, p) * bt(p, j)).sum();
                out[i * n + j] = match epilogue {
                    Epilogue::Overwrite => s,
                    Epilogue::Accumulate => s + c[i * n + j] as f64,
                    Epilogue::Bias(bias) => s + bias[j] as f64,
                    Epilogue::BiasRelu(bias) => (s + bias[j] as f64).max(0.0),
                };
            }
        }
        out
    }

    const SIZES: [(usize, usize, usize); 16] = [
        (257, 1, 255),
        (257, 255, 1),
        (13, 513, 1),
        (31, 0, 1),
        (1, 1, 1),
        (7, 31, 255),
        (257, 7, 31),
        (31, 257, 7),
        (255, 255, 257),
        (12, 256, 32),
        (13, 513, 33),
        (6, 0, 5),
        (1, 300, 1),
        (257, 24, 256),
        (24, 257, 256),
        (100, 256, 6),
    ];

    #[test]
    fn products_match_a_naive_reference_for_every_isa_layout_and_epilogue() {
        let mut rng = Rng::seed_from(7);
        for isa in isas() {
            // Narrow blocks of B, so products wider than 64 run in several column blocks.
            for max_n in [40, 256] {
                let mut ws = Workspace::with_isa(isa, max_n);
                for (m, k, n) in SIZES {
                    let dims = Dims { m, k, n };
                    let a_data = random(&mut rng, m * k);
                    let b_data = random(&mut rng, k * n);
                    let bias = random(&mut rng, n);
                    let start = random(&mut rng, m * n);
                    for (a_t, b_t) in [(false, false), (false, true), (true, false), (true, true)] {
                        let a = if a_t {
                            Operand::Transposed(&a_data)
                        } else {
                            Operand::Rows(&a_data)
                        };
                        let b = if b_t {
                            Operand::Transposed(&b_data)
                        } else {
                            Operand::Rows(&b_data)
                        };
                        for epilogue in [
                            Epilogue::Overwrite,
                            Epilogue::Accumulate,
                            Epilogue::Bias(&bias),
                            Epilogue::BiasRelu(&bias),
                        ] {
                            let expected = reference(dims, a, b, &start, epilogue);
                            let mut c = start.clone();
                            ws.gemm(dims, a, b, &mut c, epilogue);
                            let tolerance = 1e-6 * (k as f64 + 1.0) * 4.0;
                            for (idx, (&got, &want)) in c.iter().zip(&expected).enumerate() {
                                assert!(
                                    (got as f64 - want).abs() <= tolerance,
                                    "{isa:?} max_n {max_n} {dims:?} a_t {a_t} b_t {b_t} \
                                     {epilogue:?}: C[{idx}] = {got}, expected {want}"
                                );
                            }
                            // The same B kept (in either slot, the other holding something
                            // else) gives the same bits.
                            if k <= max_n && n <= max_n {
                                let slot = (m + k) % KEPT_SLOTS;
                                ws.keep(slot, k, n, b);
                                ws.keep(1 - slot, 2, 2, Operand::Rows(&[1.0; 4]));
                                let mut c_kept = start.clone();
                                ws.gemm_kept_then(slot, dims, a, &mut c_kept, epilogue, ());
                                assert!(
                                    c_kept
                                        .iter()
                                        .zip(&c)
                                        .all(|(x, y)| x.to_bits() == y.to_bits()),
                                    "{isa:?} max_n {max_n} {dims:?} a_t {a_t} b_t {b_t} \
                                     {epilogue:?}: kept B gave other bits"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_kept_b_of_several_row_and_column_blocks_gives_the_bits_of_the_operand() {
        let mut rng = Rng::seed_from(11);
        // k = 513: three blocks of rows; n = 520 > 512: two blocks of columns.
        let dims = Dims {
            m: 13,
            k: 513,
            n: 520,
        };
        let a_data = random(&mut rng, dims.m * dims.k);
        let b_data = random(&mut rng, dims.k * dims.n);
        let start = random(&mut rng, dims.m * dims.n);
        for isa in isas() {
            let mut ws = Workspace::with_isa(isa, dims.n);
            for (layout, b) in [
                ("rows", Operand::Rows(&b_data)),
                ("transposed", Operand::Transposed(&b_data)),
            ] {
                let a = Operand::Rows(&a_data);
                let mut c = start.clone();
                ws.gemm(dims, a, b, &mut c, Epilogue::Accumulate);
                ws.keep(1, dims.k, dims.n, b);
                let mut c_kept = start.clone();
                ws.gemm_kept_then(1, dims, a, &mut c_kept, Epilogue::Accumulate, ());
                assert!(
                    c_kept
                        .iter()
                        .zip(&c)
                        .all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{isa:?}, B as {layout}"
                );
            }
        }
    }

    #[test]
    fn reductions_give_the_same_bits_on_every_isa() {
        let reductions =
            |a: &[f32], b: &[f32]| (dot(a, b), sum_map(a, |v| (v - 0.25) * (v - 0.25)));
        let mut rng = Rng::seed_from(13);
        for len in [0, 1, 15, 16, 17, 30, 256, 300] {
            let (a, b) = (random(&mut rng, len), random(&mut rng, len));
            let portable = reductions(&a, &b);
            let want: f64 = a.iter().zip(&b).map(|(&x, &y)| x as f64 * y as f64).sum();
            assert!((portable.0 as f64 - want).abs() <= 1e-5 * (len as f64 + 1.0));
            for isa in isas() {
                let got = isa.compiled_for(
                    #[inline(always)]
                    || reductions(&a, &b),
                );
                assert_eq!(got.0.to_bits(), portable.0.to_bits(), "{isa:?} dot, {len}");
                assert_eq!(got.1.to_bits(), portable.1.to_bits(), "{isa:?} sum, {len}");
            }
        }
    }

    #[test]
    fn products_do_not_write_outside_c_and_read_only_m_k_n() {
        let mut rng = Rng::seed_from(8);
        for isa in isas() {
            let mut ws = Workspace::with_isa(isa, 64);
            let (m, k, n) = (5, 9, 37);
            let a = random(&mut rng, m * k);
            let b = random(&mut rng, k * n);
            let mut c = vec![7.0f32; m * n + 50];
            ws.gemm(
                Dims { m, k, n },
                Operand::Rows(&a),
                Operand::Rows(&b),
                &mut c,
                Epilogue::Overwrite,
            );
            assert!(c[m * n..].iter().all(|&v| v == 7.0), "{isa:?}");
        }
    }

    #[test]
    fn results_are_bit_identical_across_row_splits_repeats_and_fused_isas() {
        let mut rng = Rng::seed_from(9);
        // 70 columns: B packed; 64: read in place.
        for (m, k, n) in [(131, 300, 70), (131, 300, 64)] {
            bit_identical_across_row_splits_repeats_and_fused_isas(&mut rng, Dims { m, k, n });
        }
    }

    fn bit_identical_across_row_splits_repeats_and_fused_isas(rng: &mut Rng, dims: Dims) {
        let Dims { m, k, n } = dims;
        let a = random(rng, m * k);
        let b = random(rng, k * n);
        let bias = random(rng, n);
        let mut fused_results = Vec::new();
        for isa in isas() {
            let mut ws = Workspace::with_isa(isa, n);
            let mut whole = vec![0.0; m * n];
            ws.gemm(
                dims,
                Operand::Rows(&a),
                Operand::Rows(&b),
                &mut whole,
                Epilogue::BiasRelu(&bias),
            );
            let mut again = vec![0.0; m * n];
            ws.gemm(
                dims,
                Operand::Rows(&a),
                Operand::Rows(&b),
                &mut again,
                Epilogue::BiasRelu(&bias),
            );
            assert_eq!(whole, again, "{isa:?}: repeat");
            let split = 50;
            let mut parts = vec![0.0; m * n];
            let (top, bottom) = parts.split_at_mut(split * n);
            let top_dims = Dims { m: split, ..dims };
            let bottom_dims = Dims {
                m: m - split,
                ..dims
            };
            ws.gemm(
                top_dims,
                Operand::Rows(&a),
                Operand::Rows(&b),
                top,
                Epilogue::BiasRelu(&bias),
            );
            ws.gemm(
                bottom_dims,
                Operand::Rows(&a[split * k..]),
                Operand::Rows(&b),
                bottom,
                Epilogue::BiasRelu(&bias),
            );
            assert_eq!(whole, parts, "{isa:?}: row split");
            if isa != Isa::Portable {
                fused_results.push((isa, whole));
            }
        }
        for pair in fused_results.windows(2) {
            assert_eq!(pair[0].1, pair[1].1, "{:?} vs {:?}", pair[0].0, pair[1].0);
        }
    }

    /// Records every row it is given, with the values it saw, and scales the block in place.
    struct RowLog {
        cols: usize,
        seen: Vec<(usize, Vec<f32>)>,
    }

    impl FinishRows for RowLog {
        fn finish(&mut self, first_row: usize, rows: &mut [f32]) {
            for (r, row) in rows.chunks_exact_mut(self.cols).enumerate() {
                self.seen.push((first_row + r, row.to_vec()));
                row.iter_mut().for_each(|v| *v *= 2.0);
            }
        }
    }

    #[test]
    fn finishing_passes_see_every_final_row_once() {
        let mut rng = Rng::seed_from(11);
        // One pass over C (blocks of tile rows), several k blocks, several column blocks, and
        // a single column.
        for (m, k, n) in [(131, 30, 256), (131, 300, 70), (40, 20, 300), (37, 9, 1)] {
            let dims = Dims { m, k, n };
            let a = random(&mut rng, m * k);
            let b = random(&mut rng, k * n);
            let bias = random(&mut rng, n);
            for isa in isas() {
                let mut ws = Workspace::with_isa(isa, 256);
                let mut plain = vec![0.0; m * n];
                let (a_op, b_op) = (Operand::Rows(&a), Operand::Rows(&b));
                ws.gemm(dims, a_op, b_op, &mut plain, Epilogue::Bias(&bias));
                let mut finished = vec![0.0; m * n];
                let mut log = RowLog {
                    cols: n,
                    seen: Vec::new(),
                };
                ws.gemm_then(
                    dims,
                    a_op,
                    b_op,
                    &mut finished,
                    Epilogue::Bias(&bias),
                    &mut log,
                );
                let rows: Vec<usize> = log.seen.iter().map(|(r, _)| *r).collect();
                assert_eq!(rows, (0..m).collect::<Vec<_>>(), "{isa:?} {dims:?}");
                for (r, values) in &log.seen {
                    assert_eq!(
                        values[..],
                        plain[r * n..(r + 1) * n],
                        "{isa:?} {dims:?} row {r}"
                    );
                }
                let doubled: Vec<f32> = plain.iter().map(|v| v * 2.0).collect();
                assert_eq!(finished, doubled, "{isa:?} {dims:?}");
            }
        }
    }
}

//! The tiles of the linear-layer products (`shaders/linear.wgsl`): the fixed set of candidates,
//! their override constants, their workgroup counts and their fit to an adapter's limits.
//!
//! A tile is a pure speed choice: every tile computes each element of C as the same chain of
//! fused multiply-adds over k in order, so all give the same bits on an adapter
//! (`tests/linear_tiles.rs` holds them to it). Which one an adapter runs is chosen by timing
//! (`gpu::tiles`).

use std::fmt;

use crate::error::{Error, Result};

/// One tile: a workgroup computes `bm x bn` of C, `bk` of k per step (through workgroup memory
/// when `staged`, else read straight from the storage buffers), each invocation a `tm x tn`
/// register block. A `subgroup` tile is the products of `linear_subgroup.wgsl`: 8 rows per
/// workgroup (`bm = tm = 8`), A's elements handed across a subgroup by broadcast, read straight
/// from the storage buffers; a candidate only where the device has subgroups of 8 or more.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LinearTile {
    pub bm: u32,
    pub bn: u32,
    pub bk: u32,
    pub tm: u32,
    pub tn: u32,
    pub staged: bool,
    pub subgroup: bool,
}

const fn tile(bm: u32, bn: u32, bk: u32, tm: u32, tn: u32) -> LinearTile {
    LinearTile { bm, bn, bk, tm, tn, staged: true, subgroup: false }
}

const fn direct(bm: u32, bn: u32, bk: u32, tm: u32, tn: u32) -> LinearTile {
    LinearTile { bm, bn, bk, tm, tn, staged: false, subgroup: false }
}

/// A subgroup tile of `bn` columns per workgroup, `tn` per invocation (k is read 4 at a time).
const fn subgroup(bn: u32, tn: u32) -> LinearTile {
    LinearTile { bm: 8, bn, bk: 4, tm: 8, tn, staged: false, subgroup: true }
}

/// Subgroup tiles read lanes 0-7 of every subgroup (`linear_subgroup.wgsl`).
pub const SUBGROUP_LANES: u32 = 8;

impl LinearTile {
    /// Any tile of this shape, candidate or not (for experiments; training takes candidates).
    pub const fn new(bm: u32, bn: u32, bk: u32, tm: u32, tn: u32, staged: bool) -> LinearTile {
        LinearTile { bm, bn, bk, tm, tn, staged, subgroup: false }
    }

    /// Any subgroup tile (for experiments, as [`LinearTile::new`]).
    pub const fn new_subgroup(bn: u32, tn: u32) -> LinearTile {
        subgroup(bn, tn)
    }
}

/// Largest register block side (`MAX_T` in the shader).
pub const MAX_T: u32 = 8;

impl LinearTile {
    /// The candidates. Staged through workgroup memory, the usual design of a GPU product:
    /// 64 to 256 invocations, register blocks of 16 to 64 floats, 5.6 to 16 KiB of workgroup
    /// memory. Read straight from the storage buffers (`/direct`): no workgroup memory and no
    /// barrier, which CPU adapters run faster (BENCHMARKS.md, issue 29). All fit WebGPU's
    /// guaranteed limits (256 invocations, 16 KiB).
    pub const CANDIDATES: &'static [LinearTile] = &[
        tile(32, 32, 16, 4, 4),
        tile(64, 128, 16, 4, 8),
        tile(64, 64, 16, 8, 8),
        tile(128, 128, 8, 8, 8),
        direct(32, 64, 16, 4, 8),
        direct(64, 64, 16, 8, 4),
        direct(64, 128, 16, 4, 8),
        subgroup(32, 4),
        subgroup(64, 4),
        subgroup(128, 4),
    ];

    /// The tile of products too small to time (`gpu::tiles::MIN_TUNED_FLOPS`): the smallest
    /// workgroup block, so that even a small product spreads over several workgroups.
    pub const SMALL: LinearTile = tile(32, 32, 16, 4, 4);

    /// The tile of products too small to time on a CPU adapter with subgroups: there a
    /// workgroup of 8 invocations is one pass of the 8-lane SIMD loop, and this tile ran small
    /// products 2-3x faster than [`LinearTile::SMALL`] on lavapipe (BENCHMARKS.md, issue 29);
    /// on a GPU it would leave most of a wave idle.
    pub const SMALL_SUBGROUP: LinearTile = subgroup(32, 4);

    /// Invocations along the columns (x) and rows (y) of a workgroup.
    pub fn workgroup(self) -> (u32, u32) {
        (self.bn / self.tn, self.bm / self.tm)
    }

    pub fn invocations(self) -> u32 {
        let (x, y) = self.workgroup();
        x * y
    }

    /// vec4s of the workgroup tiles of A and of B (`TILE_A_LEN`, `TILE_B_LEN`): either layout,
    /// rows of k or rows of m / n, each row padded by four floats (one vec4 each, unused, when
    /// the tile is not staged).
    pub fn tile_lens(self) -> (u32, u32) {
        if !self.staged {
            return (1, 1);
        }
        let len = |side: u32| (side + 4) * (self.bk + 4) / 4;
        (len(self.bm), len(self.bn))
    }

    /// Bytes of workgroup memory the two tiles take.
    pub fn workgroup_bytes(self) -> u32 {
        let (a, b) = self.tile_lens();
        (a + b) * 16
    }

    /// Floating-point operations per byte read from the storage buffers by a workgroup: a step
    /// of `bk` reads `(bm + bn) bk` floats for `2 bm bn bk` operations when staged; unstaged,
    /// each invocation reads its own `(tm + tn) bk` floats for `2 tm tn bk` (what the caches
    /// then save is the adapter's).
    pub fn arithmetic_intensity(self) -> f64 {
        if self.subgroup {
            // each invocation reads one float of A (broadcast to the subgroup) and tn of B
            return (2 * SUBGROUP_LANES * self.tn) as f64 / (4 * (1 + self.tn)) as f64;
        }
        let (m, n) = if self.staged { (self.bm, self.bn) } else { (self.tm, self.tn) };
        (2 * m * n) as f64 / (4 * (m + n)) as f64
    }

    /// The tile named `name` (as [`fmt::Display`] writes it, e.g. `64x64x16/8x8`); the error
    /// names it and lists the candidates.
    pub fn parse(name: &str, what: &str) -> Result<LinearTile> {
        Self::CANDIDATES.iter().copied().find(|t| t.to_string() == name.trim()).ok_or_else(|| {
            let known: Vec<String> = Self::CANDIDATES.iter().map(|t| t.to_string()).collect();
            Error::Config {
                key: what.into(),
                msg: format!(
                    "no linear tile `{name}`: the tiles are {} (BMxBNxBK/TMxTN)",
                    known.join(", ")
                ),
            }
        })
    }

    /// Checks the tile against an adapter's limits and, for a subgroup tile, its subgroups
    /// (`subgroup_min_size`: `None` without subgroup operations); the error names the tile and
    /// the limit.
    pub fn check_limits(
        self,
        adapter: &str,
        limits: &wgpu::Limits,
        subgroup_min_size: Option<u32>,
    ) -> Result<()> {
        let (x, y) = self.workgroup();
        let lanes = if self.subgroup { SUBGROUP_LANES } else { 0 };
        let need = [
            (
                "subgroup operations, invocations per subgroup",
                subgroup_min_size.unwrap_or(0),
                lanes,
            ),
            (
                "max_compute_workgroup_storage_size",
                limits.max_compute_workgroup_storage_size,
                self.workgroup_bytes(),
            ),
            (
                "max_compute_invocations_per_workgroup",
                limits.max_compute_invocations_per_workgroup,
                self.invocations(),
            ),
            ("max_compute_workgroup_size_x", limits.max_compute_workgroup_size_x, x),
            ("max_compute_workgroup_size_y", limits.max_compute_workgroup_size_y, y),
        ];
        for (limit, have, need) in need {
            if have < need {
                return Err(Error::Limit {
                    adapter: format!("{adapter}, linear tile {self}"),
                    limit: limit.into(),
                    have: have as u64,
                    need: need as u64,
                });
            }
        }
        Ok(())
    }

    /// The override constants of the product entry points, with whether A's and B's rows are
    /// read as whole vec4s.
    pub fn constants(self, a_vec4: bool, b_vec4: bool) -> Vec<(&'static str, f64)> {
        let ((x, y), (a_len, b_len)) = (self.workgroup(), self.tile_lens());
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        vec![
            ("BM", self.bm as f64),
            ("BN", self.bn as f64),
            ("BK", self.bk as f64),
            ("TM", self.tm as f64),
            ("TN", self.tn as f64),
            ("WG_X", x as f64),
            ("WG_Y", y as f64),
            ("TILE_A_LEN", a_len as f64),
            ("TILE_B_LEN", b_len as f64),
            ("STAGED", b(self.staged)),
            ("A_VEC4", b(a_vec4)),
            ("B_VEC4", b(b_vec4)),
        ]
    }

    /// Workgroups giving each workgroup one `bm x bn` block of a `rows x cols` C (each
    /// dimension kept under the dispatch limit; the shader's grid-stride loops cover the rest).
    pub fn groups(self, rows: usize, cols: usize) -> [u32; 3] {
        const MAX: usize = 65535;
        let x = cols.div_ceil(self.bn as usize).min(MAX);
        let y = rows.div_ceil(self.bm as usize).min(MAX);
        [x as u32, y as u32, 1]
    }
}

impl fmt::Display for LinearTile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}x{}/{}x{}", self.bm, self.bn, self.bk, self.tm, self.tn)?;
        if self.subgroup {
            f.write_str("/subgroup")?;
        } else if !self.staged {
            f.write_str("/direct")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_candidate_is_well_formed_and_fits_webgpu_defaults() {
        let limits = wgpu::Limits::default();
        for &t in LinearTile::CANDIDATES {
            assert!(t.tm % 4 == 0 && t.tn % 4 == 0 && t.tm <= MAX_T && t.tn <= MAX_T, "{t}");
            assert!(t.bm % t.tm == 0 && t.bn % t.tn == 0 && t.bk % 4 == 0, "{t}");
            t.check_limits("default", &limits, Some(SUBGROUP_LANES)).unwrap();
            assert!(!t.subgroup || (t.bm == SUBGROUP_LANES && t.tm == t.bm && !t.staged), "{t}");
            assert_eq!(LinearTile::parse(&t.to_string(), "k").unwrap(), t);
        }
        assert!(LinearTile::CANDIDATES.contains(&LinearTile::SMALL));
        assert!(LinearTile::CANDIDATES.contains(&LinearTile::SMALL_SUBGROUP));
    }

    #[test]
    fn unknown_or_oversized_tiles_are_named() {
        let e = LinearTile::parse("16x16x16/2x2", "MVLIFT_LINEAR_TILE").unwrap_err().to_string();
        assert!(e.contains("16x16x16/2x2") && e.contains("32x32x16/4x4"), "{e}");
        let small = wgpu::Limits { max_compute_workgroup_storage_size: 8192, ..Default::default() };
        let big = LinearTile::parse("64x64x16/8x8", "k").unwrap();
        let e = big.check_limits("tiny", &small, None).unwrap_err().to_string();
        assert!(e.contains("64x64x16/8x8") && e.contains("max_compute_workgroup_storage_size"));
        let sg = LinearTile::parse("8x64x4/8x4/subgroup", "k").unwrap();
        sg.check_limits("some", &wgpu::Limits::default(), Some(8)).unwrap();
        for lanes in [None, Some(4)] {
            let e = sg.check_limits("some", &wgpu::Limits::default(), lanes).unwrap_err();
            let e = e.to_string();
            assert!(e.contains("8x64x4/8x4/subgroup") && e.contains("subgroup"), "{e}");
        }
    }
}

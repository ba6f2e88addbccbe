//! Row-compressed sparse matrices with `f64` weights, built in parallel row chunks.

use rayon::prelude::*;

/// A sparse matrix in CSR form: row `r` is `cols/weights[offsets[r]..offsets[r + 1]]`,
/// columns sorted and unique within a row, no explicit zeros.
#[derive(Clone, Debug, Default)]
pub(crate) struct Csr {
    pub offsets: Vec<usize>,
    pub cols: Vec<u32>,
    pub weights: Vec<f64>,
}

impl Csr {
    /// Number of rows.
    pub fn num_rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Row `r` as `(columns, weights)`.
    #[inline]
    pub fn row(&self, r: usize) -> (&[u32], &[f64]) {
        let (s, e) = (self.offsets[r], self.offsets[r + 1]);
        (&self.cols[s..e], &self.weights[s..e])
    }

    /// Build `num_rows` rows, row `r` from the entries `fill(r, ..)` pushes (in any order,
    /// with repeats); rows are evaluated in parallel chunks, each worker with its own `S`.
    pub fn build<S, I, F>(num_rows: usize, init: I, fill: F) -> Csr
    where
        S: Send,
        I: Fn() -> S + Sync,
        F: Fn(&mut S, usize, &mut Vec<(u32, f64)>) + Sync,
    {
        const CHUNK: usize = 1024;
        let parts: Vec<(Vec<usize>, Vec<u32>, Vec<f64>)> = (0..num_rows.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut state = init();
                let mut row = Vec::new();
                let rows = c * CHUNK..((c + 1) * CHUNK).min(num_rows);
                let mut lens = Vec::with_capacity(rows.len());
                let mut cols = Vec::with_capacity(rows.len() * 8);
                let mut weights = Vec::with_capacity(rows.len() * 8);
                for r in rows {
                    row.clear();
                    fill(&mut state, r, &mut row);
                    let before = cols.len();
                    merge_row(&mut row, &mut cols, &mut weights);
                    lens.push(cols.len() - before);
                }
                (lens, cols, weights)
            })
            .collect();
        let nnz = parts.iter().map(|p| p.1.len()).sum();
        let mut out = Csr {
            offsets: Vec::with_capacity(num_rows + 1),
            cols: Vec::with_capacity(nnz),
            weights: Vec::with_capacity(nnz),
        };
        out.offsets.push(0);
        for (lens, cols, weights) in parts {
            for l in lens {
                let last = *out.offsets.last().unwrap_or(&0);
                out.offsets.push(last + l);
            }
            out.cols.extend(cols);
            out.weights.extend(weights);
        }
        out
    }
}

/// Sort `row` by column, sum repeated columns, drop exact zeros, append to `cols/weights`.
fn merge_row(row: &mut [(u32, f64)], cols: &mut Vec<u32>, weights: &mut Vec<f64>) {
    row.sort_unstable_by_key(|&(c, _)| c);
    let mut i = 0;
    while i < row.len() {
        let (c, mut w) = row[i];
        let mut j = i + 1;
        while j < row.len() && row[j].0 == c {
            w += row[j].1;
            j += 1;
        }
        if w != 0.0 {
            cols.push(c);
            weights.push(w);
        }
        i = j;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_merged_sorted_and_zero_free() {
        let m = Csr::build(
            3000,
            || (),
            |_, r, out| {
                out.extend([(5, 1.0), (r as u32 % 7, 2.0), (5, -1.0), (1, 0.5)]);
            },
        );
        assert_eq!(m.num_rows(), 3000);
        let (c, w) = m.row(5);
        // r = 5: (5, 1) + (5, 2) + (5, −1) → (5, 2); plus (1, 0.5).
        assert_eq!(c, &[1, 5]);
        assert_eq!(w, &[0.5, 2.0]);
        let (c, w) = m.row(2001); // 2001 % 7 = 6
        assert_eq!(c, &[1, 6]);
        assert_eq!(w, &[0.5, 2.0]);
    }
}

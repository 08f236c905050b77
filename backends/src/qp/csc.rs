//! Compressed sparse column matrices with a fixed pattern.

/// A CSC matrix: column `j` holds rows `rowval[colptr[j]..colptr[j+1]]` (sorted, no duplicates).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Csc {
    /// Rows.
    pub m: usize,
    /// Columns.
    pub n: usize,
    /// Column starts (`n + 1`).
    pub colptr: Vec<usize>,
    /// Row indices.
    pub rowval: Vec<usize>,
    /// Values.
    pub nzval: Vec<f64>,
}

impl Csc {
    /// An empty `m × n` matrix ready for [`Csc::push`] / [`Csc::end_column`].
    pub fn building(m: usize, n: usize) -> Self {
        Csc { m, n, colptr: vec![0], rowval: Vec::new(), nzval: Vec::new() }
    }

    /// Appends an entry to the column being built.
    pub fn push(&mut self, row: usize, value: f64) {
        self.rowval.push(row);
        self.nzval.push(value);
    }

    /// Closes the column being built: sorts its rows and merges duplicates by summing.
    pub fn end_column(&mut self) {
        let start = *self.colptr.last().unwrap_or(&0);
        let mut entries: Vec<(usize, f64)> =
            self.rowval[start..].iter().copied().zip(self.nzval[start..].iter().copied()).collect();
        entries.sort_by_key(|e| e.0);
        self.rowval.truncate(start);
        self.nzval.truncate(start);
        for (r, v) in entries {
            if self.rowval.len() > start && *self.rowval.last().unwrap_or(&usize::MAX) == r {
                if let Some(last) = self.nzval.last_mut() {
                    *last += v;
                }
            } else {
                self.rowval.push(r);
                self.nzval.push(v);
            }
        }
        self.colptr.push(self.rowval.len());
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.rowval.len()
    }

    /// Whether `colptr` has `n + 1` entries (every column closed).
    pub fn is_complete(&self) -> bool {
        self.colptr.len() == self.n + 1
    }

    /// `out += A z`.
    pub fn times(&self, z: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        for j in 0..self.n {
            for k in self.colptr[j]..self.colptr[j + 1] {
                out[self.rowval[k]] += self.nzval[k] * z[j];
            }
        }
    }

    /// `out += Aᵀ y`.
    pub fn transpose_times_add(&self, y: &[f64], out: &mut [f64]) {
        for j in 0..self.n {
            let mut s = 0.0;
            for k in self.colptr[j]..self.colptr[j + 1] {
                s += self.nzval[k] * y[self.rowval[k]];
            }
            out[j] += s;
        }
    }

    /// `out += S z` where this matrix is the upper triangle of the symmetric S.
    pub fn symmetric_upper_times(&self, z: &[f64], out: &mut [f64]) {
        for j in 0..self.n {
            for k in self.colptr[j]..self.colptr[j + 1] {
                let i = self.rowval[k];
                let v = self.nzval[k];
                out[i] += v * z[j];
                if i != j {
                    out[j] += v * z[i];
                }
            }
        }
    }

    /// Position of entry (i, j) in `nzval`, if stored.
    pub fn find(&self, i: usize, j: usize) -> Option<usize> {
        let rows = &self.rowval[self.colptr[j]..self.colptr[j + 1]];
        rows.binary_search(&i).ok().map(|p| self.colptr[j] + p)
    }

    /// A dense column-major copy.
    pub fn to_dense(&self) -> Vec<f64> {
        let mut d = vec![0.0; self.m * self.n];
        for j in 0..self.n {
            for k in self.colptr[j]..self.colptr[j + 1] {
                d[j * self.m + self.rowval[k]] += self.nzval[k];
            }
        }
        d
    }
}

//! The rows of a lower-triangular factor, packed (row i holds i + 1 entries, contiguous), whose
//! leading rows may be shared with other factors. Cloning shares the rows and copies nothing;
//! rows pushed afterwards go to the clone's own tail. So a posterior with fantasies appended
//! (a few rows) costs a few rows of memory, not a second copy of the model's factor (half a
//! gigabyte at n = 11,000; 100 MB at the 5,000-observation cap).
//!
//! Rows are only ever read through `row`, pushed at the end, or cut from the end, so the
//! shared rows are never written: a clone, and the factor it was cloned from, see exactly the
//! rows they saw before.

use std::sync::Arc;

/// The rows of L, the leading ones possibly shared (see the module docs).
#[derive(Debug, Clone, Default)]
pub(crate) struct PackedRows {
    /// Rows 0..shared_rows live here (its first `shared_len` entries are ours).
    shared: Arc<Vec<f64>>,
    shared_len: usize,
    /// The rows after those, owned.
    tail: Vec<f64>,
}

/// Where row i starts in the packed layout.
fn start(i: usize) -> usize {
    i * (i + 1) / 2
}

impl PackedRows {
    /// Entries held (rows 0..r hold r(r + 1)/2).
    pub(crate) fn len(&self) -> usize {
        self.shared_len + self.tail.len()
    }

    /// Row i: L[i][0..=i].
    pub(crate) fn row(&self, i: usize) -> &[f64] {
        let s = start(i);
        if s < self.shared_len {
            &self.shared[s..s + i + 1]
        } else {
            let t = s - self.shared_len;
            &self.tail[t..t + i + 1]
        }
    }

    /// Appends the next row. It goes to the shared part while nobody else holds it, so the
    /// factor stays in one piece for the blocked algorithm.
    pub(crate) fn push_row(&mut self, row: &[f64]) {
        if self.tail.is_empty() {
            if let Some(v) = Arc::get_mut(&mut self.shared) {
                v.truncate(self.shared_len);
                v.extend_from_slice(row);
                self.shared_len = v.len();
                return;
            }
        }
        self.tail.extend_from_slice(row);
    }

    /// Keeps the first `len` entries (a row boundary).
    pub(crate) fn truncate(&mut self, len: usize) {
        if len <= self.shared_len {
            self.shared_len = len;
            self.tail.clear();
        } else {
            self.tail.truncate(len - self.shared_len);
        }
    }

    /// Drops every row; the shared ones stay with whoever else holds them.
    pub(crate) fn clear(&mut self) {
        *self = PackedRows::default();
    }

    /// All rows as one vector to append to, for the blocked factorisation. Free while nobody
    /// else holds the rows (the model catching up); otherwise they are copied once.
    pub(crate) fn contiguous(&mut self) -> Contiguous<'_> {
        if !self.tail.is_empty() || Arc::get_mut(&mut self.shared).is_none() {
            let mut v = Vec::with_capacity(self.len());
            v.extend_from_slice(&self.shared[..self.shared_len]);
            v.append(&mut self.tail);
            self.shared_len = v.len();
            self.shared = Arc::new(v);
        }
        let shared_len = &mut self.shared_len;
        let v = Arc::get_mut(&mut self.shared).expect("unique by construction");
        v.truncate(*shared_len);
        Contiguous { v, shared_len }
    }

    /// Every entry in order (for tests that compare factors entry by entry).
    #[cfg(test)]
    pub(crate) fn to_vec(&self) -> Vec<f64> {
        let mut v = self.shared[..self.shared_len].to_vec();
        v.extend_from_slice(&self.tail);
        v
    }
}

/// The rows as one `Vec`; the length is taken back when it is dropped.
pub(crate) struct Contiguous<'a> {
    v: &'a mut Vec<f64>,
    shared_len: &'a mut usize,
}

impl std::ops::Deref for Contiguous<'_> {
    type Target = Vec<f64>;
    fn deref(&self) -> &Vec<f64> {
        self.v
    }
}

impl std::ops::DerefMut for Contiguous<'_> {
    fn deref_mut(&mut self) -> &mut Vec<f64> {
        self.v
    }
}

impl Drop for Contiguous<'_> {
    fn drop(&mut self) {
        *self.shared_len = self.v.len();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(n: usize, offset: f64) -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| (0..=i).map(|j| offset + (i * 10 + j) as f64).collect())
            .collect()
    }

    #[test]
    fn a_clone_shares_the_rows_and_owns_only_what_it_appends() {
        let mut base = PackedRows::default();
        for r in rows(4, 0.0) {
            base.push_row(&r);
        }
        let mut fork = base.clone();
        assert!(Arc::ptr_eq(&base.shared, &fork.shared));
        let more = rows(6, 0.0);
        fork.push_row(&more[4]);
        fork.push_row(&more[5]);
        assert_eq!(fork.tail.len(), 5 + 6, "only the new rows are owned");
        assert_eq!(base.len(), 10);
        for (i, r) in more.iter().enumerate() {
            assert_eq!(fork.row(i), &r[..]);
        }
        // The original appends its own different row 4: the clone still sees its own.
        let other = rows(5, 100.0);
        base.push_row(&other[4]);
        assert_eq!(base.row(4), &other[4][..]);
        assert_eq!(fork.row(4), &more[4][..]);
        assert_eq!(fork.row(3), base.row(3));
    }

    #[test]
    fn cutting_into_shared_rows_and_regrowing_leaves_the_other_holder_intact() {
        let all = rows(5, 0.0);
        let mut base = PackedRows::default();
        for r in &all {
            base.push_row(r);
        }
        let mut fork = base.clone();
        fork.truncate(start(2));
        let new = rows(5, 0.5);
        for r in &new[2..] {
            fork.push_row(r);
        }
        for i in 0..5 {
            assert_eq!(base.row(i), &all[i][..]);
            assert_eq!(fork.row(i), if i < 2 { &all[i][..] } else { &new[i][..] });
        }
        // Made contiguous, the fork copies once and appends in place from then on.
        {
            let mut c = fork.contiguous();
            c.extend_from_slice(&rows(6, 0.5)[5]);
        }
        assert_eq!(fork.len(), start(6));
        let grown = rows(6, 0.5);
        let want = [all[..2].concat(), grown[2..].concat()].concat();
        assert_eq!(fork.to_vec(), want);
        assert_eq!(base.to_vec(), all.concat());
    }
}

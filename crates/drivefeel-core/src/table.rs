//! One-dimensional lookup tables: rows `[x, y]`, linear interpolation, linear extrapolation
//! from the first or last two rows (MSL `CombiTable1Ds` with linear segments and
//! `LastTwoPoints` extrapolation). A one-row table is constant.

use std::sync::atomic::{AtomicUsize, Ordering};

#[derive(Debug)]
pub struct Table1D {
    x: Vec<f64>,
    y: Vec<f64>,
    /// The segment of the last lookup, tried first: the arguments (an engine speed, a slip
    /// speed) move little from one evaluation to the next, and a binary search over them costs
    /// a mispredicted branch per level. Only a hint: it is checked, so a stale or shared value
    /// (several threads) changes the time of a lookup, never its result.
    hint: AtomicUsize,
}

impl Clone for Table1D {
    fn clone(&self) -> Self {
        Table1D {
            x: self.x.clone(),
            y: self.y.clone(),
            hint: AtomicUsize::new(self.hint.load(Ordering::Relaxed)),
        }
    }
}

/// Why a table was rejected; the caller adds file, line, element and key.
pub fn validate_rows(rows: &[Vec<f64>], ncols: usize) -> Result<(), String> {
    if rows.is_empty() {
        return Err("table has no rows".into());
    }
    for (i, r) in rows.iter().enumerate() {
        if r.len() != ncols {
            return Err(format!(
                "row {} has {} entries, expected {ncols}",
                i + 1,
                r.len()
            ));
        }
        if r.iter().any(|v| !v.is_finite()) {
            return Err(format!("row {} has a non-finite entry", i + 1));
        }
    }
    for (i, w) in rows.windows(2).enumerate() {
        if w[1][0] <= w[0][0] {
            return Err(format!(
                "abscissa is not strictly increasing: row {} has {} after {}",
                i + 2,
                w[1][0],
                w[0][0]
            ));
        }
    }
    Ok(())
}

impl Table1D {
    /// Rows `[x, y]`, x strictly increasing (checked by [`validate_rows`]).
    pub fn new(rows: &[Vec<f64>]) -> Result<Self, String> {
        validate_rows(rows, 2)?;
        Ok(Table1D {
            x: rows.iter().map(|r| r[0]).collect(),
            y: rows.iter().map(|r| r[1]).collect(),
            hint: AtomicUsize::new(0),
        })
    }

    pub fn constant(v: f64) -> Self {
        Table1D {
            x: vec![0.0],
            y: vec![v],
            hint: AtomicUsize::new(0),
        }
    }

    /// Index `i` of the segment `[x_i, x_{i+1}]` used for `x` (clamped to the end segments,
    /// which then extrapolate).
    fn segment(&self, x: f64) -> usize {
        let n = self.x.len();
        if n < 2 {
            return 0;
        }
        // segment i holds x_i <= x < x_(i+1), the first one all x below, the last all above
        let h = self.hint.load(Ordering::Relaxed).min(n - 2);
        if (h == 0 || self.x[h] <= x) && (h == n - 2 || x < self.x[h + 1]) {
            return h;
        }
        let i = self.search(x);
        self.hint.store(i, Ordering::Relaxed);
        i
    }

    /// The segment by binary search (`partition_point`: the first index with `x_i > x`).
    fn search(&self, x: f64) -> usize {
        let p = self.x.partition_point(|&xi| xi <= x);
        p.saturating_sub(1).min(self.x.len() - 2)
    }

    pub fn eval(&self, x: f64) -> f64 {
        if self.x.len() == 1 {
            return self.y[0];
        }
        let i = self.segment(x);
        let (x0, x1, y0, y1) = (self.x[i], self.x[i + 1], self.y[i], self.y[i + 1]);
        y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    }

    pub fn breakpoints(&self) -> &[f64] {
        &self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_extrapolates_linearly() {
        let t = Table1D::new(&[vec![0.0, 0.5], vec![1.0, 1.0], vec![2.0, 0.0]]).unwrap();
        assert_eq!(t.eval(0.5), 0.75);
        assert_eq!(t.eval(1.0), 1.0);
        assert_eq!(t.eval(-1.0), 0.0); // slope 0.5 from the first two rows
        assert_eq!(t.eval(3.0), -1.0); // slope -1 from the last two rows
    }

    #[test]
    fn segment_with_the_hint_is_the_searched_one() {
        // any order of lookups: rising, falling, jumps, the breakpoints themselves, both
        // extrapolations, NaN; the hint left by each lookup must not change the next one
        let t = Table1D::new(&[
            vec![0.0, 1.0],
            vec![1.0, 3.0],
            vec![2.5, 2.0],
            vec![4.0, 0.0],
            vec![7.0, 5.0],
        ])
        .unwrap();
        let mut xs = vec![
            -2.0,
            0.0,
            0.3,
            1.0,
            1.0,
            0.999,
            2.5,
            4.0,
            3.9,
            7.0,
            9.0,
            6.9,
            f64::NAN,
        ];
        xs.extend((0..200).map(|k| ((k * 37) % 101) as f64 * 0.09 - 0.5));
        for x in &xs {
            let (i, j) = (t.segment(*x), t.search(*x));
            assert_eq!(i, j, "x = {x}");
        }
        // the shortest tables: one segment (both ends extrapolate from it) and two
        for rows in [
            vec![vec![1.0, 0.0], vec![2.0, 1.0]],
            vec![vec![1.0, 0.0], vec![2.0, 1.0], vec![4.0, 0.0]],
        ] {
            let t = Table1D::new(&rows).unwrap();
            for x in xs
                .iter()
                .chain(&[1.0, 2.0, 4.0, 1.5, 3.0, f64::INFINITY, f64::NEG_INFINITY])
            {
                assert_eq!(t.segment(*x), t.search(*x), "{} rows, x = {x}", rows.len());
            }
        }
    }

    #[test]
    fn one_row_is_constant() {
        let t = Table1D::new(&[vec![0.0, 0.5]]).unwrap();
        assert_eq!(t.eval(-3.0), 0.5);
        assert_eq!(t.eval(7.0), 0.5);
    }

    #[test]
    fn rejects_non_increasing_abscissa() {
        let e = Table1D::new(&[vec![0.0, 0.5], vec![0.0, 1.0]]).unwrap_err();
        assert!(e.contains("strictly increasing"), "{e}");
    }
}

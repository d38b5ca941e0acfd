//! The initial velocities: solved from the speeds the elements prescribe, given ones first.

use crate::elements::Element;
use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};

/// Solve for the independent velocities from the speeds the elements prescribe: given ones
/// first, default zeros only where the given ones leave freedom. Inconsistent given speeds
/// are an error naming the elements.
/// The meshes of lossy gears (kept as constraint rows, not eliminated) come first, as given
/// zero relative speeds.
pub(super) fn initial_speeds(
    els: &[Box<dyn Element>],
    meshes: &[(&str, DVector<f64>)],
    n: usize,
    file: &str,
) -> Result<Vec<f64>> {
    // sparse rows: (nonzeros, value, given, element, key)
    type SpeedRow<'a> = (Vec<(usize, f64)>, f64, bool, &'a str, &'a str);
    let sparse = |r: &DVector<f64>| -> Vec<(usize, f64)> {
        r.iter()
            .enumerate()
            .filter(|(_, c)| **c != 0.0)
            .map(|(i, c)| (i, *c))
            .collect()
    };
    let mut rows: Vec<SpeedRow> = meshes
        .iter()
        .map(|(name, r)| (sparse(r), 0.0, true, *name, "ratio"))
        .collect();
    for e in els {
        for (row, v, given) in e.initial_speeds() {
            let nz = row
                .idx
                .iter()
                .copied()
                .zip(row.val.iter().copied())
                .collect();
            rows.push((nz, v, given, e.name(), e.speed_key()));
        }
    }
    rows.sort_by_key(|r| !r.2);
    // Speeds that no row links are independent: solve each group of linked speeds on its own
    // (the same arithmetic as one dense solve, where the other groups only add zeros; loading
    // then grows with the groups' sizes, not with the cube of the model's).
    let groups = crate::network::connected_groups(n, rows.iter().map(|r| r.0.iter().map(|x| x.0)));
    let mut u = vec![0.0; n];
    for cols in &groups {
        let local = |j: usize| cols.binary_search(&j).ok();
        let mine: Vec<&SpeedRow> = rows
            .iter()
            .filter(|r| r.0.first().is_some_and(|&(j, _)| local(j).is_some()))
            .collect();
        let dense = |r: &SpeedRow| {
            let mut v = DVector::zeros(cols.len());
            for &(j, c) in &r.0 {
                v[local(j).expect("a row's speeds are in one group")] = c;
            }
            v
        };
        let ug = solve_speed_group(&mine.iter().map(|r| (dense(r), r.1)).collect::<Vec<_>>());
        for (k, &j) in cols.iter().enumerate() {
            u[j] = ug[k];
        }
    }
    for (r, v, given, name, key) in &rows {
        if *given {
            let got: f64 = r.iter().map(|&(j, c)| c * u[j]).sum();
            if (got - v).abs() > 1e-9 * (1.0 + v.abs()) {
                let first = rows.iter().find(|x| x.2).map(|x| x.3).unwrap_or("?");
                return Err(Error::model(format!(
                    "inconsistent initial speeds: '{name}' is given {v} but the constraints and the speeds given to the other \
                     bodies (first: '{first}') imply {got}; give the speed of one body per rigid group"
                ))
                .with_file(file)
                .with_element(name)
                .with_key(key));
            }
        }
    }
    Ok(u)
}

/// The speeds of one group from its rows `(row, value)`, given rows first: the rows that are
/// independent (Gram-Schmidt, in order) are solved exactly; the rest are checked by the
/// caller.
pub(super) fn solve_speed_group(rows: &[(DVector<f64>, f64)]) -> DVector<f64> {
    let n = rows.first().map_or(0, |r| r.0.len());
    let mut basis: Vec<DVector<f64>> = Vec::new();
    let mut chosen: Vec<usize> = Vec::new();
    for (i, (r, _)) in rows.iter().enumerate() {
        let mut q = r.clone();
        for b in &basis {
            let c = b.dot(&q);
            q -= b * c;
        }
        let nq = q.norm();
        if nq > 1e-9 * r.norm().max(1e-300) {
            basis.push(q / nq);
            chosen.push(i);
        }
        if basis.len() == n {
            break;
        }
    }
    let mut a = DMatrix::zeros(chosen.len(), n);
    let mut b = DVector::zeros(chosen.len());
    for (k, &i) in chosen.iter().enumerate() {
        a.set_row(k, &rows[i].0.transpose());
        b[k] = rows[i].1;
    }
    if chosen.len() == n {
        a.lu().solve(&b).unwrap_or_else(|| DVector::zeros(n))
    } else {
        // fewer bodies than DOFs cannot happen with a positive definite mass matrix; keep
        // the least-squares answer
        a.svd(true, true)
            .solve(&b, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `J1 -- IdealGear(ratio 2) -- J2` with the start speeds given (TOML lines).
    fn geared(w1: &str, w2: &str) -> Result<Vec<f64>> {
        let src = format!(
            "[simulation]\nstop_time = 1.0\n\n[[element]]\nname = \"J1\"\ntype = \"Inertia\"\nJ = 1.0\n{w1}\n\n\
             [[element]]\nname = \"g\"\ntype = \"IdealGear\"\nratio = 2.0\n\n\
             [[element]]\nname = \"J2\"\ntype = \"Inertia\"\nJ = 1.0\n{w2}\n\n\
             [network]\nconnections = [[\"J1.flange_b\", \"g.flange_a\"], [\"g.flange_b\", \"J2.flange_a\"]]\n"
        );
        crate::model::compile(&src, "geared.toml").map(|c| c.u0)
    }

    #[test]
    fn a_given_speed_sets_its_rigid_group_through_the_gear() -> Result<()> {
        // w1 = 2 w2: one DOF; either given speed fixes it, consistent ones agree
        assert_eq!(geared("w_start = 10.0", "")?, vec![10.0]);
        assert_eq!(geared("", "w_start = 10.0")?, vec![20.0]);
        assert_eq!(geared("", "")?, vec![0.0]);
        assert_eq!(geared("w_start = 10.0", "w_start = 5.0")?, vec![10.0]);
        Ok(())
    }

    #[test]
    fn inconsistent_given_speeds_name_the_element_and_key() {
        let e = geared("w_start = 10.0", "w_start = 4.0").unwrap_err();
        assert_eq!(e.element.as_deref(), Some("J2"), "{e}");
        assert_eq!(e.key.as_deref(), Some("w_start"), "{e}");
        assert_eq!(e.line, Some(15), "{e}"); // J2's [[element]] header
        assert!(e.message.contains("imply 5"), "{e}");
    }

    #[test]
    fn dependent_rows_are_solved_by_the_independent_ones_in_order() {
        // rows over (a, b): a = 1; a + b = 3; 2a + 2b = 6 (implied): a = 1, b = 2
        let row = |x: &[f64]| DVector::from_column_slice(x);
        let rows = [
            (row(&[1.0, 0.0]), 1.0),
            (row(&[1.0, 1.0]), 3.0),
            (row(&[2.0, 2.0]), 6.0),
        ];
        let u = solve_speed_group(&rows);
        assert!(
            (u[0] - 1.0).abs() < 1e-15 && (u[1] - 2.0).abs() < 1e-15,
            "{u}"
        );
    }
}

//! The Lepelletier train's kinematics and static balance as the controller needs them: each
//! gear's ratio and, for each of its two shift elements, the element's torque per unit input
//! torque (its torque factor), from the tooth counts and the engagement table (module comment
//! of `mod.rs` for the derivation). Plain Gaussian elimination with partial pivoting on 6 x 6
//! systems; a singular system is a gear the table and the tooth counts make free or locked.

/// Members, in the order of the speed vector `w = (in, c1, s1, s2, c2, r)`: the input (PG1
/// ring, E's outer side), PG1's carrier (A's and B's drums), the small sun S1, the large sun
/// S2, the Ravigneaux carrier, the ring (output).
pub const IN: usize = 0;
const C1: usize = 1;
const S1: usize = 2;
const S2: usize = 3;
const C2: usize = 4;
pub const RING: usize = 5;

/// The shift elements by name, in the order of their slots.
pub const ELEMENTS: [&str; 5] = ["A", "B", "C", "D", "E"];

/// Tooth counts: PG1 sun and ring; Ravigneaux small sun, large sun, ring.
#[derive(Debug, Clone, Copy)]
pub struct Teeth {
    pub pg1: [f64; 2],
    pub rv: [f64; 3],
}

/// The 6HP26's counts (physics.md 5.1 [D]).
pub const TEETH_6HP26: Teeth = Teeth {
    pg1: [37.0, 71.0],
    rv: [31.0, 38.0, 85.0],
};

/// The 6HP26's engagement table (physics.md 5.1 [S]): gear label, its two elements.
pub const TABLE_6HP26: [(&str, [usize; 2]); 7] = [
    ("1", [0, 3]),
    ("2", [0, 2]),
    ("3", [0, 1]),
    ("4", [0, 4]),
    ("5", [1, 4]),
    ("6", [2, 4]),
    ("R", [1, 3]),
];

/// The three rows of the train (speeds relative to the case, PG1's sun held).
fn train_rows(z: &Teeth) -> [[f64; 6]; 3] {
    let [zs1, zr1] = z.pg1;
    let [zsa, zsb, zr] = z.rv;
    let mut pg1 = [0.0; 6];
    pg1[IN] = zr1;
    pg1[C1] = -(zs1 + zr1);
    let mut rv1 = [0.0; 6];
    rv1[S2] = zsb;
    rv1[C2] = -(zsb + zr);
    rv1[RING] = zr;
    let mut rv2 = [0.0; 6];
    rv2[S1] = zsa;
    rv2[C2] = zr - zsa;
    rv2[RING] = -zr;
    [pg1, rv1, rv2]
}

/// The slip row of element `k`: its `w_b - w_a` (A: c1 to s1, B: c1 to s2, C: case to s2,
/// D: case to c2, E: in to c2).
pub fn slip_row(k: usize) -> [f64; 6] {
    let mut r = [0.0; 6];
    match k {
        0 => (r[S1], r[C1]) = (1.0, -1.0),
        1 => (r[S2], r[C1]) = (1.0, -1.0),
        2 => r[S2] = 1.0,
        3 => r[C2] = 1.0,
        _ => (r[C2], r[IN]) = (1.0, -1.0),
    }
    r
}

/// Solves `m w = b`; None when the matrix is singular (pivot below 1e-9 of the largest).
fn solve(mut m: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    let scale = m.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs()));
    for c in 0..6 {
        let p = (c..6).max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))?;
        if m[p][c].abs() <= 1e-9 * scale {
            return None;
        }
        m.swap(c, p);
        b.swap(c, p);
        for r in 0..6 {
            if r != c {
                let f = m[r][c] / m[c][c];
                let pivot = m[c];
                for (x, y) in m[r].iter_mut().zip(pivot).skip(c) {
                    *x -= f * y;
                }
                b[r] -= f * b[c];
            }
        }
    }
    Some(std::array::from_fn(|k| b[k] / m[k][k]))
}

/// The member speeds with the train's rows, the rows `extra` (each `row . w = 0`) and the
/// given speeds `fixed` (member, value) making up six equations.
fn speeds(z: &Teeth, extra: &[[f64; 6]], fixed: &[(usize, f64)]) -> Option<[f64; 6]> {
    let mut m = [[0.0; 6]; 6];
    let mut b = [0.0; 6];
    let rows = train_rows(z);
    let mut n = 0;
    for r in rows.iter().chain(extra) {
        m[n] = *r;
        n += 1;
    }
    for &(k, v) in fixed {
        m[n][k] = 1.0;
        b[n] = v;
        n += 1;
    }
    debug_assert_eq!(n, 6);
    solve(m, b)
}

fn dot(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A gear's kinematics and static balance.
#[derive(Debug, Clone, Copy)]
pub struct GearTrain {
    /// Input speed over output speed.
    pub ratio: f64,
    /// Per element of the gear: `|tau_X| / |T_in|` in the static balance.
    pub factor: [f64; 2],
}

/// The ratio and element torque factors of the gear that closes `els`, or a message.
pub fn gear_train(z: &Teeth, els: [usize; 2]) -> Result<GearTrain, String> {
    let [x, y] = els;
    if x == y {
        return Err(format!(
            "closes {} twice: it leaves the train free",
            ELEMENTS[x]
        ));
    }
    let locked = || {
        format!(
            "{} + {} lock the train or leave it free: no single motion of the input against the output",
            ELEMENTS[x], ELEMENTS[y]
        )
    };
    // w_r = 1 with both closed: the input turns at the ratio
    let w = speeds(z, &[slip_row(x), slip_row(y)], &[(RING, 1.0)]).ok_or_else(locked)?;
    let ratio = w[IN];
    if !ratio.is_finite() || ratio.abs() < 1e-6 {
        return Err(locked());
    }
    // the factor of X: with only the other element closed and the output held, the slip of X
    // per unit input speed is a_X; the static torque is T_X = T_in / a_X (virtual work)
    let mut factor = [0.0; 2];
    for (k, (me, other)) in [(x, y), (y, x)].into_iter().enumerate() {
        let w = speeds(z, &[slip_row(other)], &[(IN, 1.0), (RING, 0.0)]).ok_or_else(locked)?;
        let a = dot(&slip_row(me), &w);
        if a.abs() < 1e-9 {
            return Err(locked());
        }
        factor[k] = 1.0 / a.abs();
    }
    Ok(GearTrain { ratio, factor })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 6HP26's ratios (docs/gearsets.md) and element torques per unit input torque
    /// (docs/vehicle-templates.md, the static balance of the member equations).
    #[test]
    fn six_hp26_ratios_and_factors() {
        let want = [
            (4.170831, [1.521127, 2.649705]),
            (2.339735, [1.521127, 0.818608]),
            (1.521127, [0.988927, 0.532200]),
            (1.142786, [0.416781, 0.726005]),
            (0.867183, [0.387682, 1.254865]),
            (0.691057, [0.308943, 1.000000]),
            (-3.402520, [1.521127, 4.923647]),
        ];
        for ((label, els), (i, f)) in TABLE_6HP26.iter().zip(want) {
            let g = gear_train(&TEETH_6HP26, *els).unwrap();
            assert!((g.ratio - i).abs() < 1e-6, "{label}: {}", g.ratio);
            for (got, want) in g.factor.iter().zip(f) {
                assert!((got - want).abs() < 1e-6, "{label}: {:?}", g.factor);
            }
        }
    }

    #[test]
    fn locked_and_free_gears_are_rejected() {
        assert!(gear_train(&TEETH_6HP26, [2, 3]).is_err()); // C + D hold the output
        assert!(gear_train(&TEETH_6HP26, [3, 4]).is_err()); // D + E hold the input
        assert!(gear_train(&TEETH_6HP26, [0, 0]).is_err());
    }
}

//! Tyre: longitudinal Magic Formula, pure slip (MF 5.2 / PAC2002; Pacejka, *Tyre and Vehicle
//! Dynamics*, 2nd ed., §4.3.2; physics.md §5.4), with a first-order transient slip (relaxation
//! length). The law is used by the `Chassis` element, one tyre per wheel (docs/tyre.md).
//!
//! With the nominal load `F_z0' = LFZO FNOMIN` and `dfz = (F_z - F_z0') / F_z0'`:
//!
//! ```text
//! F_x = D sin(C atan(B k - E (B k - atan(B k)))) + S_V,   k = kappa + S_H
//! C   = PCX1
//! D   = (PDX1 + PDX2 dfz) F_z
//! K   = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz)                 slip stiffness dF_x/dkappa
//! B   = K / (C D)
//! E   = (PEX1 + PEX2 dfz + PEX3 dfz^2)(1 - PEX4 sgn k),  E <= 1
//! S_H = PHX1 + PHX2 dfz,   S_V = F_z (PVX1 + PVX2 dfz)
//! ```
//!
//! Relaxation length (MF 5.2): `sigma = F_z (PTX1 + PTX2 dfz) exp(-PTX3 dfz) R0 / FNOMIN`, or a
//! fixed `relaxation_length` (m). The transient slip `kappa'` obeys
//! `sigma dkappa'/dt + |V_x| kappa' = -V_sx`, `V_sx = V_x - Omega r_e` (positive when driving:
//! `kappa' -> (Omega r_e - V_x)/|V_x|`); at `V_x = 0` it is the carcass deflection over `sigma`,
//! so that the tyre is a spring of stiffness `K / sigma` and a standing start has no singularity.
//!
//! Supported load range (checked at load): `0 < F_z <= 3 F_z0'` (`-1 < dfz <= 2`); there
//! `C > 0`, `D > 0`, `K > 0` and, from the MF formula, `sigma > 0` must hold. `E` is limited
//! to 1 as in PAC2002 (the default set reaches `E = 1` at `F_z = 2.52 F_z0'`). Above `3 F_z0'`
//! the coefficients are evaluated at `dfz = 2` (D, K, S_V still scale with `F_z`). At `F_z <= 0`
//! (wheel lift) the force is zero.
//!
//! Default coefficients: Chrono `Sedan_Pac02Tire.tir` (245/40 R18, R0 = 0.344 m, FNOMIN =
//! 4850 N, LFZO = 0.81), physics.md §5.4 [S].

use crate::error::Result;
use crate::spec::Item;

/// Upper end of the supported load range in `dfz` (`F_z <= 3 F_z0'`).
pub const DFZ_MAX: f64 = 2.0;

/// Smallest relaxation length used at run time (m): keeps the slip ODE regular when the load,
/// and with it the MF relaxation length, goes to zero.
pub const SIGMA_MIN: f64 = 0.01;

/// Longitudinal MF coefficients (names as in a `.tir` file) and the relaxation length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tyre {
    pub pcx1: f64,
    pub pdx1: f64,
    pub pdx2: f64,
    pub pex1: f64,
    pub pex2: f64,
    pub pex3: f64,
    pub pex4: f64,
    pub pkx1: f64,
    pub pkx2: f64,
    pub pkx3: f64,
    pub phx1: f64,
    pub phx2: f64,
    pub pvx1: f64,
    pub pvx2: f64,
    pub ptx1: f64,
    pub ptx2: f64,
    pub ptx3: f64,
    /// Nominal load FNOMIN (N) and its scale LFZO.
    pub fnomin: f64,
    pub lfzo: f64,
    /// Unloaded radius R0 (m), used by the MF relaxation length only.
    pub r0: f64,
    /// A fixed relaxation length (m) instead of the MF formula.
    pub relaxation_length: Option<f64>,
}

impl Default for Tyre {
    /// physics.md §5.4 (Chrono Sedan_Pac02Tire.tir).
    fn default() -> Self {
        Tyre {
            pcx1: 1.6411,
            pdx1: 1.1739,
            pdx2: -0.16395,
            pex1: 0.46403,
            pex2: 0.25022,
            pex3: 0.067842,
            pex4: -3.76e-5,
            pkx1: 22.303,
            pkx2: 0.48896,
            pkx3: 0.21253,
            phx1: 0.0012297,
            phx2: 0.0004318,
            pvx1: -8.81e-6,
            pvx2: 1.862e-5,
            ptx1: 2.3657,
            ptx2: 1.4112,
            ptx3: 0.56626,
            fnomin: 4850.0,
            lfzo: 0.81,
            r0: 0.344,
            relaxation_length: None,
        }
    }
}

/// Keys of a tyre table, in the order of [`Tyre`]'s fields.
const KEYS: [&str; 20] = [
    "PCX1",
    "PDX1",
    "PDX2",
    "PEX1",
    "PEX2",
    "PEX3",
    "PEX4",
    "PKX1",
    "PKX2",
    "PKX3",
    "PHX1",
    "PHX2",
    "PVX1",
    "PVX2",
    "PTX1",
    "PTX2",
    "PTX3",
    "FNOMIN",
    "LFZO",
    "UNLOADED_RADIUS",
];

impl Tyre {
    fn fields_mut(&mut self) -> [&mut f64; 20] {
        [
            &mut self.pcx1,
            &mut self.pdx1,
            &mut self.pdx2,
            &mut self.pex1,
            &mut self.pex2,
            &mut self.pex3,
            &mut self.pex4,
            &mut self.pkx1,
            &mut self.pkx2,
            &mut self.pkx3,
            &mut self.phx1,
            &mut self.phx2,
            &mut self.pvx1,
            &mut self.pvx2,
            &mut self.ptx1,
            &mut self.ptx2,
            &mut self.ptx3,
            &mut self.fnomin,
            &mut self.lfzo,
            &mut self.r0,
        ]
    }

    /// Nominal load `F_z0' = LFZO FNOMIN` (N).
    pub fn fz0(&self) -> f64 {
        self.lfzo * self.fnomin
    }

    /// `dfz` at load `fz`, limited to the supported range.
    fn dfz(&self, fz: f64) -> f64 {
        ((fz - self.fz0()) / self.fz0()).min(DFZ_MAX)
    }

    /// Peak factor `D / F_z = PDX1 + PDX2 dfz`.
    fn mu(&self, dfz: f64) -> f64 {
        self.pdx1 + self.pdx2 * dfz
    }

    /// Slip stiffness per load `K / F_z`.
    fn k_per_fz(&self, dfz: f64) -> f64 {
        (self.pkx1 + self.pkx2 * dfz) * (self.pkx3 * dfz).exp()
    }

    /// Curvature without the sign factor.
    fn e0(&self, dfz: f64) -> f64 {
        self.pex1 + self.pex2 * dfz + self.pex3 * dfz * dfz
    }

    /// Longitudinal force `F_x` (N) at slip `kappa` and load `fz` (N); 0 for `fz <= 0`.
    pub fn fx(&self, kappa: f64, fz: f64) -> f64 {
        fx_many([self], [kappa], [fz])[0]
    }

    /// Slip stiffness `K = dF_x/dkappa` at `k = 0` (N per unit slip).
    pub fn slip_stiffness(&self, fz: f64) -> f64 {
        if fz <= 0.0 {
            return 0.0;
        }
        self.k_per_fz(self.dfz(fz)) * fz
    }

    /// Relaxation length `sigma` (m) at load `fz`, at least [`SIGMA_MIN`].
    pub fn relaxation(&self, fz: f64) -> f64 {
        let s = match self.relaxation_length {
            Some(s) => s,
            None => {
                let fz = fz.max(0.0);
                let dfz = self.dfz(fz);
                fz * (self.ptx1 + self.ptx2 * dfz) * (-self.ptx3 * dfz).exp() * self.r0
                    / self.fnomin
            }
        };
        s.max(SIGMA_MIN)
    }

    /// The slip at which `F_x = 0` (the free-rolling slip, `-S_H - S_V/K` to first order),
    /// by Newton's method from the first-order estimate.
    pub fn free_rolling_slip(&self, fz: f64) -> f64 {
        if fz <= 0.0 {
            return 0.0;
        }
        let k = self.slip_stiffness(fz);
        let dfz = self.dfz(fz);
        let mut s = -(self.phx1 + self.phx2 * dfz) - fz * (self.pvx1 + self.pvx2 * dfz) / k;
        for _ in 0..20 {
            let h = 1e-7;
            let f = self.fx(s, fz);
            let df = (self.fx(s + h, fz) - self.fx(s - h, fz)) / (2.0 * h);
            if df <= 0.0 {
                break;
            }
            let step = f / df;
            s -= step;
            if step.abs() < 1e-15 {
                break;
            }
        }
        s
    }
}

/// `sgn k` of the curvature factor: -1, 0 or 1 (`f64::signum` gives 1 at 0).
fn sign(k: f64) -> f64 {
    if k > 0.0 {
        1.0
    } else if k < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// `F_x` of `N` tyres at once (`Tyre::fx` is the case `N = 1`): for each tyre the formula of
/// the module documentation, arranged phase by phase (the coefficients of every
/// tyre, then every first `atan`, every second `atan`, every `sin`). Each tyre's force is a
/// chain of three dependent libm calls; written one tyre after the other, the chains run one
/// after the other too, while side by side the CPU overlaps the independent calls (the chassis
/// evaluates its four corners this way).
pub fn fx_many<const N: usize>(tyres: [&Tyre; N], kappa: [f64; N], fz: [f64; N]) -> [f64; N] {
    let mut c = [0.0; N];
    let mut d = [0.0; N];
    let mut e = [0.0; N];
    let mut bk = [0.0; N];
    let mut sv = [0.0; N];
    for i in 0..N {
        let (t, fz) = (tyres[i], fz[i]);
        let dfz = t.dfz(fz);
        c[i] = t.pcx1;
        d[i] = t.mu(dfz) * fz;
        let b = t.k_per_fz(dfz) * fz / (c[i] * d[i]);
        let k = kappa[i] + t.phx1 + t.phx2 * dfz;
        e[i] = (t.e0(dfz) * (1.0 - t.pex4 * sign(k))).min(1.0);
        bk[i] = b * k;
        sv[i] = fz * (t.pvx1 + t.pvx2 * dfz);
    }
    let a1: [f64; N] = std::array::from_fn(|i| bk[i].atan());
    let a2: [f64; N] = std::array::from_fn(|i| (bk[i] - e[i] * (bk[i] - a1[i])).atan());
    let s: [f64; N] = std::array::from_fn(|i| (c[i] * a2[i]).sin());
    // no load, no force (the lane's coefficients above are then meaningless, e.g. 0/0)
    std::array::from_fn(|i| {
        if fz[i] <= 0.0 {
            0.0
        } else {
            d[i] * s[i] + sv[i]
        }
    })
}

/// Read a tyre table on top of `base` (defaults or the shared `tyre` table) and check it.
pub fn parse(item: &Item, base: Tyre) -> Result<Tyre> {
    let mut t = base;
    for (k, v) in KEYS.iter().zip(t.fields_mut()) {
        if let Some(x) = item.opt_f64(k)? {
            *v = x;
        }
    }
    if let Some(s) = item.opt_f64("relaxation_length")? {
        t.relaxation_length = Some(s);
    }
    item.finish(&[])?;
    check(item, &t)?;
    Ok(t)
}

/// Positivity of C, D, K and sigma over the supported range `-1 < dfz <= 2`.
pub fn check(item: &Item, t: &Tyre) -> Result<()> {
    for (key, v) in [
        ("PCX1", t.pcx1),
        ("FNOMIN", t.fnomin),
        ("LFZO", t.lfzo),
        ("UNLOADED_RADIUS", t.r0),
    ] {
        if v <= 0.0 {
            return Err(item.err(Some(key), format!("must be > 0, found {v}")));
        }
    }
    if let Some(s) = t.relaxation_length {
        if s <= 0.0 {
            return Err(item.err(
                Some("relaxation_length"),
                format!("must be > 0 (m), found {s}"),
            ));
        }
    }
    let range = format!(
        "over the supported load range 0 < F_z <= 3 F_z0' = {:.1} N (dfz from -1 to {DFZ_MAX})",
        3.0 * t.fz0()
    );
    let pick = |a: &'static str, b: &'static str| if item.has(b) { b } else { a };
    // linear in dfz: the end points decide
    for dfz in [-1.0, DFZ_MAX] {
        let mu = t.mu(dfz);
        if mu <= 0.0 {
            return Err(item.err(
                Some(pick("PDX1", "PDX2")),
                format!(
                    "the peak force D = (PDX1 + PDX2 dfz) F_z must be > 0 {range}; at dfz = {dfz} \
                     PDX1 + PDX2 dfz = {mu:.6} (PDX1 = {}, PDX2 = {})",
                    t.pdx1, t.pdx2
                ),
            ));
        }
        let k = t.pkx1 + t.pkx2 * dfz;
        if k <= 0.0 {
            return Err(item.err(
                Some(pick("PKX1", "PKX2")),
                format!(
                    "the slip stiffness K = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz) must be > 0 {range}; \
                     at dfz = {dfz} PKX1 + PKX2 dfz = {k:.6}"
                ),
            ));
        }
        if t.relaxation_length.is_none() && t.ptx1 + t.ptx2 * dfz <= 0.0 {
            return Err(item.err(
                Some(pick("PTX1", "PTX2")),
                format!(
                    "the relaxation length sigma = F_z (PTX1 + PTX2 dfz) exp(-PTX3 dfz) R0/FNOMIN \
                     must be > 0 {range}; at dfz = {dfz} PTX1 + PTX2 dfz = {:.6} (or give \
                     relaxation_length)",
                    t.ptx1 + t.ptx2 * dfz
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The force as `Tyre::fx` computed it before `fx_many`, one tyre and one expression.
    fn fx_one_chain(t: &Tyre, kappa: f64, fz: f64) -> f64 {
        if fz <= 0.0 {
            return 0.0;
        }
        let dfz = t.dfz(fz);
        let c = t.pcx1;
        let d = t.mu(dfz) * fz;
        let b = t.k_per_fz(dfz) * fz / (c * d);
        let k = kappa + t.phx1 + t.phx2 * dfz;
        let e = (t.e0(dfz) * (1.0 - t.pex4 * sign(k))).min(1.0);
        let bk = b * k;
        d * (c * (bk - e * (bk - bk.atan())).atan()).sin() + fz * (t.pvx1 + t.pvx2 * dfz)
    }

    #[test]
    fn phase_by_phase_is_the_formula_in_one_chain_to_the_bit() {
        // slips of both signs and 0, loads from lift-off to beyond the supported range
        let t = Tyre::default();
        for fz in [
            -50.0, 0.0, 1.0, 800.0, 3929.0, 4200.0, 7000.0, 12000.0, 20000.0,
        ] {
            for kappa in [-1.0, -0.12, -0.01, -1e-6, 0.0, 1e-6, 0.004, 0.08, 0.3, 2.0] {
                let (a, b) = (t.fx(kappa, fz), fx_one_chain(&t, kappa, fz));
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "kappa {kappa}, fz {fz}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn many_tyres_at_once_are_each_tyre_alone() {
        // the lanes must not mix: two tyres, four loads (one wheel lifted) and slips of both
        // signs; to the bit, since the arithmetic per tyre is the same
        let a = Tyre::default();
        let b = Tyre {
            pcx1: 1.5,
            pdx2: -0.1,
            pex4: 0.2,
            phx1: 0.002,
            ..a
        };
        let tyres = [&a, &b, &a, &b];
        let kappa = [0.05, -0.08, 0.01, 0.3];
        let fz = [4000.0, 5200.0, -10.0, 2500.0];
        let many = fx_many(tyres, kappa, fz);
        for i in 0..4 {
            assert_eq!(
                many[i].to_bits(),
                tyres[i].fx(kappa[i], fz[i]).to_bits(),
                "{i}"
            );
        }
        assert_eq!(many[2], 0.0);
        assert!(many[0] > 0.0 && many[1] < 0.0 && many[3] > 0.0, "{many:?}");
    }
}

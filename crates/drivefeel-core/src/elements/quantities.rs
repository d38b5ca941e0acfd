//! Output quantities by name. An element family declares its quantities once, as an enum
//! whose variants carry their names:
//!
//! ```ignore
//! crate::quantities! { pub enum Q { W = "w", Tau = "tau" } }
//! ```
//!
//! `Q::NAMES` (the element's `quantities()`) and `Q::ALL` are generated from that one list in
//! the same order, and `output` decodes its argument with `Q::ALL[q]` and matches on the
//! variants: reordering the list cannot change what a column holds. A family whose kinds
//! offer different subsets lists them as `[Q; N]` constants and takes their names with
//! `Q::names` (a `const fn`).

/// Declare an output-quantity enum; see the module documentation.
#[macro_export]
macro_rules! quantities {
    ($vis:vis enum $q:ident { $($v:ident = $name:literal),+ $(,)? }) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        $vis enum $q { $($v),+ }
        #[allow(dead_code)]
        impl $q {
            /// Every quantity, in declaration order.
            pub const ALL: &'static [$q] = &[$($q::$v),+];
            /// Their names, in the same order.
            pub const NAMES: &'static [&'static str] = &[$($name),+];
            /// The quantity's name as an output column writes it (`<element>.<name>`).
            pub const fn name(self) -> &'static str {
                match self { $($q::$v => $name),+ }
            }
            /// The names of a subset, in its order.
            pub const fn names<const N: usize>(qs: [$q; N]) -> [&'static str; N] {
                let mut out = [""; N];
                let mut i = 0;
                while i < N {
                    out[i] = qs[i].name();
                    i += 1;
                }
                out
            }
        }
    };
}

#[cfg(test)]
mod tests {
    quantities! { enum Q { Speed = "w", Torque = "tau", Mode = "mode" } }

    #[test]
    fn names_follow_the_declaration() {
        assert_eq!(Q::NAMES, ["w", "tau", "mode"]);
        for (k, q) in Q::ALL.iter().enumerate() {
            assert_eq!(q.name(), Q::NAMES[k]);
        }
        const SUB: [Q; 2] = [Q::Mode, Q::Speed];
        assert_eq!(Q::names(SUB), ["mode", "w"]);
    }
}

//! The symmetries of the square field: its four rotations, each mirrored or not (the
//! dihedral group D4). Both games are the same game under each of them (the resets are
//! uniform on a square centred on the origin, the physics has no preferred direction,
//! and `ranger_poacher_uav`'s ring of animals turns into itself), so a learner may replay
//! one experience under all eight.

/// One of the field's eight symmetries: mirror `y` first (if set), then turn a quarter
/// turn anticlockwise `quarter_turns` times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Symmetry {
    mirror: bool,
    quarter_turns: u8,
}

impl Symmetry {
    /// How many there are.
    pub const COUNT: usize = 8;
    /// The one that changes nothing.
    pub const IDENTITY: Symmetry = Symmetry {
        mirror: false,
        quarter_turns: 0,
    };

    /// Symmetry `index % 8`: 0-3 the rotations, 4-7 the same after mirroring `y`.
    pub fn from_index(index: usize) -> Self {
        Symmetry {
            mirror: index % Self::COUNT >= 4,
            quarter_turns: (index % 4) as u8,
        }
    }

    /// Every one, identity first.
    pub fn all() -> impl Iterator<Item = Symmetry> {
        (0..Self::COUNT).map(Self::from_index)
    }

    /// Whether it mirrors (turns the plane over).
    pub fn mirrors(self) -> bool {
        self.mirror
    }

    /// Quarter turns anticlockwise after the mirror, 0-3.
    pub fn quarter_turns(self) -> u8 {
        self.quarter_turns
    }

    /// The vector `(x, y)` moved by it. Exact in floating point: only swaps and signs.
    pub fn apply<T: Copy + std::ops::Neg<Output = T>>(self, [x, y]: [T; 2]) -> [T; 2] {
        let (mut x, mut y) = (x, if self.mirror { -y } else { y });
        for _ in 0..self.quarter_turns {
            (x, y) = (-y, x);
        }
        [x, y]
    }

    /// [`Symmetry::apply`] in place on the first two values of `v` (a position, a
    /// velocity, a control).
    pub fn apply_in_place(self, v: &mut [f32]) {
        if let [x, y, ..] = v {
            [*x, *y] = self.apply([*x, *y]);
        }
    }
}

/// Moves one agent's encoded observation by a symmetry, in place: what the agent would
/// observe had the whole world been moved by it. Each game declares its own
/// ([`crate::GameSpec::mirror_observation`]), since only it knows the layout.
pub type MirrorObservation = fn(Symmetry, &mut [f32]);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eight_are_distinct_and_closed_and_keep_lengths() {
        let probe = [3.0f64, 1.0];
        let images: Vec<[f64; 2]> = Symmetry::all().map(|s| s.apply(probe)).collect();
        for (i, a) in images.iter().enumerate() {
            assert_eq!(a[0] * a[0] + a[1] * a[1], 10.0);
            for b in &images[i + 1..] {
                assert_ne!(a, b);
            }
        }
        // Two of them in a row are a third: the set is a group.
        for s in Symmetry::all() {
            for t in Symmetry::all() {
                let twice = t.apply(s.apply(probe));
                assert!(images.contains(&twice), "{s:?} then {t:?}");
            }
        }
        assert_eq!(Symmetry::IDENTITY.apply(probe), probe);
        assert_eq!(Symmetry::from_index(1).apply([1.0, 0.0]), [0.0, 1.0]);
        assert_eq!(Symmetry::from_index(4).apply([1.0, 2.0]), [1.0, -2.0]);
    }
}

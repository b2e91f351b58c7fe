//! Reward shaping for `ranger_poacher_uav` (assignment part 3): dense terms that point each
//! agent toward what the sparse reward pays for. Used to train only; every report uses the
//! game's original reward.
//!
//! The shaped reward of agent `i` for a step from state `s` to `s'` is
//!
//! ```text
//! r_i + gamma * phi_i(s') - phi_i(s) + bonus_i(s')        (phi_i(s') = 0 when s' is terminal)
//! ```
//!
//! The potential part is potential-based shaping (Ng, Harada and Russell, 1999): it adds
//! guidance without changing which policies are optimal. The terms, with their scales:
//!
//! | agent | potential `phi` | why |
//! |---|---|---|
//! | poacher | `-0.5 * d(poacher, nearest animal) + 0.5 * progress` | walk to an animal and stay: `progress` is the highest capture counter / 20, so each step held earns about `0.5 / 20` |
//! | ranger | `-0.5 * d(ranger, poacher)` while the team sees the poacher, else `-0.5 * 1.5` | close in on a seen poacher; spotting it pays the jump from the unseen value |
//! | UAV | `-0.25 * d(uav, poacher)` while the team sees the poacher, else `-0.25 * 1.5` | lead the search and keep close enough to keep it seen |
//!
//! Three options, off in the documented design: `poacher_capture` pays the poacher a bonus on
//! the step it captures (not potential-based: it makes the capture worth the risk of being
//! caught), `poacher_step_cost` charges it for every step (not potential-based either: a
//! capture sooner pays more, where the discount alone barely tells a quick capture from a
//! slow one), and `chase_unseen` keeps the chase potentials on the true distance while the
//! poacher is hidden (the critics see it; the team learns where poachers tend to be).
//!
//! Per-step bonuses (not potential-based, so kept small against the catch reward of 1):
//! the UAV earns `+0.01` for each step the poacher is inside its own sight (keeping it in
//! view is what lets the ranger see it); every agent pays `-0.02` for each step it is
//! outside the field `[-1, 1]^2` (nothing in the original stops agents wandering off, and
//! exploring there teaches nothing).
//!
//! Why it should help: with the original reward almost every episode of early training
//! pays 0 to everyone (the original's policies caught the poacher in 4-9% of episodes and
//! never captured an animal), so the critics see no signal to tell good moves from bad.
//! The potentials give every step a signal in the direction of the sparse events.

use serde::{Deserialize, Serialize};

use crate::game::AgentId;
use crate::games::ranger_poacher_uav::{
    CAPTURE_STEPS, N_AGENTS, POACHER, RANGER, RangerPoacherUav, UAV, poacher_to_nearest_animal,
};

/// The weights of the shaped reward; `Default` is the documented design.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShapingWeights {
    /// Poacher: per unit of distance to the nearest animal.
    pub poacher_distance: f64,
    /// Poacher: per unit of capture progress (counter / 20).
    pub poacher_progress: f64,
    /// Ranger: per unit of distance to a seen poacher.
    pub ranger_distance: f64,
    /// UAV: per unit of distance to a seen poacher.
    pub uav_distance: f64,
    /// Distance the potentials assume while the poacher is unseen.
    pub unseen_distance: f64,
    /// UAV: per step with the poacher inside its own sight.
    pub uav_in_sight: f64,
    /// Every agent: per step outside `[-1, 1]^2` (a penalty, so positive means subtract).
    pub out_of_field: f64,
    /// Poacher: paid once, on the step it captures an animal, on top of the game's +1.25.
    /// Not potential-based, so it changes what is optimal: against a team that catches
    /// often the original reward makes hiding the best answer, and this makes the capture
    /// worth the risk. 0 in the documented design.
    pub poacher_capture: f64,
    /// Poacher: paid every step (a cost, so positive means subtract). Not potential-based:
    /// it makes a sooner capture worth more. 0 in the documented design.
    pub poacher_step_cost: f64,
    /// The chase potentials use the true distance while the poacher is unseen too, not
    /// `unseen_distance`. The critics see the whole state, so the team learns where a
    /// hidden poacher tends to be. Still potential-based. Off in the documented design.
    pub chase_unseen: bool,
}

impl Default for ShapingWeights {
    fn default() -> Self {
        Self {
            poacher_distance: 0.5,
            poacher_progress: 0.5,
            ranger_distance: 0.5,
            uav_distance: 0.25,
            unseen_distance: 1.5,
            uav_in_sight: 0.01,
            out_of_field: 0.02,
            poacher_capture: 0.0,
            poacher_step_cost: 0.0,
            chase_unseen: false,
        }
    }
}

/// The state-dependent parts of the shaped reward, per agent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShapingTerms {
    /// `phi_i(s)`.
    pub potential: [f64; N_AGENTS],
    /// `bonus_i(s)`, paid on arriving in `s`.
    pub bonus: [f64; N_AGENTS],
}

impl ShapingWeights {
    /// The terms of the current state of `game`.
    pub fn terms(&self, game: &RangerPoacherUav) -> ShapingTerms {
        let world = game.world_ref();
        let pos = |a: AgentId| world.bodies[a.0].pos;
        let poacher = pos(POACHER);
        let nearest = poacher_to_nearest_animal(world);
        let progress =
            game.capture_steps.iter().copied().max().unwrap_or(0) as f64 / f64::from(CAPTURE_STEPS);
        let seen = game.sees(RANGER, POACHER);
        let chase = |a: AgentId| {
            if seen || self.chase_unseen {
                (pos(a) - poacher).norm()
            } else {
                self.unseen_distance
            }
        };
        let mut terms = ShapingTerms {
            potential: [
                -self.poacher_distance * nearest + self.poacher_progress * progress,
                -self.ranger_distance * chase(RANGER),
                -self.uav_distance * chase(UAV),
            ],
            bonus: [0.0; N_AGENTS],
        };
        if (pos(UAV) - poacher).norm() < game.sight(UAV) {
            terms.bonus[UAV.0] += self.uav_in_sight;
        }
        // The catch wins a step that has both, as in the game's reward.
        if game.captured.iter().any(|&c| c) && !game.poacher_caught {
            terms.bonus[POACHER.0] += self.poacher_capture;
        }
        terms.bonus[POACHER.0] -= self.poacher_step_cost;
        for (i, b) in terms.bonus.iter_mut().enumerate() {
            let p = world.bodies[i].pos;
            if p.x.abs() > 1.0 || p.y.abs() > 1.0 {
                *b -= self.out_of_field;
            }
        }
        terms
    }

    /// The shaped rewards of a step from `before` to `after`.
    pub fn shape(
        &self,
        original: &[f64],
        before: &ShapingTerms,
        after: &ShapingTerms,
        terminal: bool,
        gamma: f64,
        out: &mut [f64],
    ) {
        for i in 0..out.len().min(N_AGENTS) {
            let next = if terminal { 0.0 } else { after.potential[i] };
            out[i] = original[i] + gamma * next - before.potential[i] + after.bonus[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::Game;
    use crate::physics::{Control, Vec2};

    #[test]
    fn closing_in_pays_and_drifting_away_costs() {
        let w = ShapingWeights::default();
        let mut g = RangerPoacherUav::with_agents_at(
            Vec2::new(0.0, 0.0),
            Vec2::new(0.25, 0.0),
            Vec2::new(0.0, 0.4),
        );
        let before = w.terms(&g);
        let mut rewards = [0.0; 3];
        // Ranger steps toward the poacher; poacher toward animal 0 at (0.647, 0.268).
        g.step(
            &[
                Control(Vec2::new(1.0, 0.4)),
                Control(Vec2::new(-1.0, 0.0)),
                Control::ZERO,
            ],
            &mut rewards,
        );
        let after = w.terms(&g);
        let mut shaped = [0.0; 3];
        w.shape(&rewards, &before, &after, false, 1.0, &mut shaped);
        assert!(shaped[0] > 0.0, "poacher closed on an animal: {shaped:?}");
        assert!(shaped[1] > 0.0, "ranger closed on the poacher: {shaped:?}");
        // The UAV sees the poacher (0.4 < 0.5): its bonus is paid.
        assert!(after.bonus[2] > 0.0);
    }

    #[test]
    fn terminal_step_drops_the_next_potential_and_keeps_the_original_reward() {
        let w = ShapingWeights::default();
        let before = ShapingTerms {
            potential: [-0.2, -0.1, -0.05],
            bonus: [0.0; 3],
        };
        let after = ShapingTerms {
            potential: [-0.3, -0.01, -0.01],
            bonus: [0.0, 0.0, 0.01],
        };
        let mut out = [0.0; 3];
        w.shape(&[-1.0, 1.0, 1.0], &before, &after, true, 0.95, &mut out);
        assert_eq!(out, [-1.0 + 0.2, 1.0 + 0.1, 1.0 + 0.05 + 0.01]);
    }

    #[test]
    fn the_capture_bonus_is_paid_on_the_capture_only_and_the_hidden_chase_sees_the_poacher() {
        let w = ShapingWeights {
            poacher_capture: 3.0,
            chase_unseen: true,
            ..ShapingWeights::default()
        };
        // The ranger is 1.0 from the poacher and the UAV 0.8: nobody sees it.
        let mut g = RangerPoacherUav::with_agents_at(
            Vec2::new(0.5, 0.0),
            Vec2::new(-0.5, 0.0),
            Vec2::new(0.5, 0.8),
        );
        let t = w.terms(&g);
        assert_eq!(t.bonus[0], 0.0);
        assert!((t.potential[1] + 0.5 * 1.0).abs() < 1e-12, "{t:?}");
        assert!((t.potential[2] + 0.25 * 0.8).abs() < 1e-12, "{t:?}");
        let hidden = ShapingWeights::default().terms(&g);
        assert_eq!(hidden.potential[1], -0.5 * 1.5);

        let mut steps = [0; crate::games::ranger_poacher_uav::N_ANIMALS];
        steps[0] = CAPTURE_STEPS;
        g.set_progress(steps, false);
        assert_eq!(w.terms(&g).bonus[0], 3.0);
        assert_eq!(ShapingWeights::default().terms(&g).bonus[0], 0.0);
        g.set_progress(steps, true);
        assert_eq!(w.terms(&g).bonus[0], 0.0, "the catch wins");
        let hurried = ShapingWeights {
            poacher_step_cost: 0.02,
            ..ShapingWeights::default()
        };
        assert_eq!(
            hurried.terms(&g).bonus,
            [-0.02, 0.0, 0.0],
            "every step, the poacher only"
        );
    }

    #[test]
    fn leaving_the_field_is_penalised() {
        let w = ShapingWeights::default();
        let g = RangerPoacherUav::with_agents_at(
            Vec2::new(1.2, 0.0),
            Vec2::new(0.0, 0.0),
            Vec2::new(0.0, -1.1),
        );
        let t = w.terms(&g);
        assert_eq!(t.bonus[0], -0.02);
        assert_eq!(t.bonus[1], 0.0);
        assert_eq!(t.bonus[2], -0.02);
    }
}

//! The whole mission's course, sans-IO: which round comes next, how the
//! operator's directives, a round that cannot start and a round's own ending
//! close the mission, and where each drone now stands. The drones land where a
//! round leaves them, and the next round takes off from there, so every plan is
//! shifted back by the way walked so far. The runner asks [`Campaign::next`]
//! before each round and tells it how the round ended; the rounds themselves are
//! [`Round`](super::round::Round)'s.

use mission::forager::Abort;

use super::report::RunState;
use super::round::{Directive, ended_by};

/// What the runner does next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// Fly the round of this index (from 0).
    Round(usize),
    /// The mission is over, in this state.
    End(RunState),
}

/// How a flown round ended, as the runner saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundEnd {
    /// Where the forager and the follower believe they landed, in the frame
    /// they took off in for this round (metres north and east).
    pub landed_at: [[f64; 2]; 2],
    /// Why the forager and the follower gave up their parts, if they did.
    pub aborts: [Option<Abort>; 2],
    /// The round's own ending: the operator's directive or a limit.
    pub ended: Option<RunState>,
}

/// The mission between and across its rounds.
#[derive(Debug, Clone)]
pub struct Campaign {
    rounds: usize,
    flown: usize,
    /// How far ahead of the follower's first take-off point the dances are.
    standoff: f64,
    /// Each drone's present take-off point in the frame of its first
    /// (forager, follower).
    homes: [[f64; 2]; 2],
    ended: Option<RunState>,
}

impl Campaign {
    pub fn new(rounds: usize, standoff: f64) -> Self {
        Self {
            rounds,
            flown: 0,
            standoff,
            homes: [[0.0; 2]; 2],
            ended: None,
        }
    }

    /// Before each round: the next one, or why the mission ends. An operator's
    /// directive other than [`Directive::Fly`] ends it before the next round.
    pub fn next(&mut self, directive: Directive) -> Next {
        if self.ended.is_none() && directive != Directive::Fly {
            self.ended = Some(ended_by(directive));
        }
        match self.ended {
            Some(state) => Next::End(state),
            None if self.flown == self.rounds => Next::End(RunState::Complete),
            None => Next::Round(self.flown),
        }
    }

    /// The round could not start (a drone not ready, no recogniser): the
    /// mission ends failed, for a drone that is not there now will not be for
    /// the next round either.
    pub fn could_not_start(&mut self) -> RunState {
        self.flown += 1;
        *self.ended.insert(RunState::Failed)
    }

    /// The round is over: where the drones now stand, and the mission's end if
    /// the round ended it. A safety abort of either drone ends the mission
    /// failed: what made one drone give up (a geofence, a low battery, a lost
    /// link) still holds for the next round.
    pub fn round_over(&mut self, end: RoundEnd) -> Option<RunState> {
        self.flown += 1;
        for (home, at) in self.homes.iter_mut().zip(end.landed_at) {
            home[0] += at[0];
            home[1] += at[1];
        }
        let unsafe_end = end
            .aborts
            .iter()
            .any(|a| matches!(a, Some(Abort::Safety(_))));
        self.ended = end
            .ended
            .or(unsafe_end.then_some(RunState::Failed))
            .or(self.ended);
        self.ended
    }

    /// The dance's centre in the forager's present take-off frame.
    pub fn forager_centre(&self) -> [f64; 2] {
        let [x, y] = self.homes[0];
        [-x, -y]
    }

    /// The follower's first take-off point in its present take-off frame: its
    /// stand-off spot.
    pub fn follower_spot(&self) -> [f64; 2] {
        let [x, y] = self.homes[1];
        [-x, -y]
    }

    /// The dance's centre in the follower's present take-off frame: `standoff`
    /// ahead of where it first took off.
    pub fn dance_from_follower(&self) -> [f64; 2] {
        let [x, y] = self.follower_spot();
        [self.standoff + x, y]
    }

    /// The follower's estimate `at` (in its present take-off frame) on the
    /// mission's map: metres north and east of its first take-off point.
    pub fn follower_on_map(&self, at: [f64; 3]) -> [f64; 3] {
        let [x, y] = self.homes[1];
        [x + at[0], y + at[1], at[2]]
    }

    /// The forager's estimate on the same map: it first took off `standoff`
    /// ahead of the follower, facing it, so its frame is turned half round.
    pub fn forager_on_map(&self, at: [f64; 3]) -> [f64; 3] {
        let [x, y] = self.homes[0];
        [self.standoff - (x + at[0]), -(y + at[1]), at[2]]
    }
}

#[cfg(test)]
mod tests {
    use mission::safety::Reason;

    use super::*;

    fn landed(forager: [f64; 2], follower: [f64; 2]) -> RoundEnd {
        RoundEnd {
            landed_at: [forager, follower],
            aborts: [None; 2],
            ended: None,
        }
    }

    #[test]
    fn every_round_in_turn_then_complete() {
        let mut campaign = Campaign::new(3, 5.0);
        for i in 0..3 {
            assert_eq!(campaign.next(Directive::Fly), Next::Round(i));
            assert_eq!(campaign.round_over(landed([0.0; 2], [0.0; 2])), None);
        }
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Complete));
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Complete));
    }

    #[test]
    fn an_empty_mission_is_complete_at_once() {
        assert_eq!(
            Campaign::new(0, 5.0).next(Directive::Fly),
            Next::End(RunState::Complete)
        );
    }

    #[test]
    fn a_directive_between_rounds_ends_the_mission_before_the_next() {
        for (directive, state) in [
            (Directive::Land, RunState::Landed),
            (Directive::Shutdown, RunState::Interrupted),
            (Directive::Emergency, RunState::Emergency),
        ] {
            let mut campaign = Campaign::new(3, 5.0);
            assert_eq!(campaign.next(Directive::Fly), Next::Round(0));
            campaign.round_over(landed([0.0; 2], [0.0; 2]));
            assert_eq!(campaign.next(directive), Next::End(state));
            // An ended mission stays ended, whatever the operator says next.
            assert_eq!(campaign.next(Directive::Fly), Next::End(state));
        }
    }

    #[test]
    fn a_directive_before_the_first_round_flies_nothing() {
        let mut campaign = Campaign::new(2, 5.0);
        assert_eq!(campaign.next(Directive::Land), Next::End(RunState::Landed));
    }

    #[test]
    fn a_round_that_cannot_start_fails_the_mission() {
        let mut campaign = Campaign::new(3, 5.0);
        assert_eq!(campaign.next(Directive::Fly), Next::Round(0));
        assert_eq!(campaign.could_not_start(), RunState::Failed);
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Failed));
    }

    #[test]
    fn a_round_ended_by_the_operator_or_a_limit_ends_the_mission_so() {
        let mut campaign = Campaign::new(3, 5.0);
        campaign.next(Directive::Fly);
        let end = RoundEnd {
            ended: Some(RunState::Emergency),
            ..landed([0.0; 2], [0.0; 2])
        };
        assert_eq!(campaign.round_over(end), Some(RunState::Emergency));
        // The directive still standing does not rename the end.
        assert_eq!(
            campaign.next(Directive::Land),
            Next::End(RunState::Emergency)
        );
    }

    #[test]
    fn a_safety_abort_fails_the_mission_and_other_aborts_do_not() {
        let mut campaign = Campaign::new(3, 5.0);
        campaign.next(Directive::Fly);
        let gave_up = RoundEnd {
            aborts: [None, Some(Abort::Timeout("watch"))],
            ..landed([0.0; 2], [0.0; 2])
        };
        assert_eq!(campaign.round_over(gave_up), None);
        assert_eq!(campaign.next(Directive::Fly), Next::Round(1));
        let unsafe_round = RoundEnd {
            aborts: [Some(Abort::Safety(Reason::Geofence)), None],
            ..landed([0.0; 2], [0.0; 2])
        };
        assert_eq!(campaign.round_over(unsafe_round), Some(RunState::Failed));
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Failed));
    }

    #[test]
    fn each_round_takes_off_where_the_last_landed() {
        let mut campaign = Campaign::new(3, 5.0);
        assert_eq!(campaign.forager_centre(), [0.0, 0.0]);
        assert_eq!(campaign.dance_from_follower(), [5.0, 0.0]);
        campaign.next(Directive::Fly);
        campaign.round_over(landed([0.5, -0.25], [2.0, 1.0]));
        assert_eq!(campaign.forager_centre(), [-0.5, 0.25]);
        assert_eq!(campaign.follower_spot(), [-2.0, -1.0]);
        assert_eq!(campaign.dance_from_follower(), [3.0, -1.0]);
        campaign.next(Directive::Fly);
        campaign.round_over(landed([0.5, 0.25], [-2.0, -1.0]));
        // Back on its first spot, the follower sees the dance where it was.
        assert_eq!(campaign.forager_centre(), [-1.0, 0.0]);
        assert_eq!(campaign.dance_from_follower(), [5.0, 0.0]);
    }

    #[test]
    fn both_drones_on_one_map_from_the_followers_first_spot() {
        let mut campaign = Campaign::new(2, 5.0);
        assert_eq!(campaign.follower_on_map([0.0, 0.0, 1.6]), [0.0, 0.0, 1.6]);
        // Facing the follower, the forager's "forward" is south.
        assert_eq!(campaign.forager_on_map([1.0, 0.5, 1.7]), [4.0, -0.5, 1.7]);
        campaign.next(Directive::Fly);
        campaign.round_over(landed([1.0, 0.5], [0.5, 0.0]));
        // Standing still where they landed, they are where they were.
        assert_eq!(campaign.forager_on_map([0.0, 0.0, 0.0]), [4.0, -0.5, 0.0]);
        assert_eq!(campaign.follower_on_map([0.0, 0.0, 0.0]), [0.5, 0.0, 0.0]);
    }
}

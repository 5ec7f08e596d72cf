//! The whole mission's course, sans-IO: which round comes next, how the
//! operator's directives, a round that cannot start and a round's own ending
//! close the mission, and where each drone now stands. The drones land where a
//! round leaves them, and the next round takes off from there, so every plan is
//! shifted back by the way walked so far. The runner asks [`Campaign::next`]
//! before each round and tells it how the round ended; the rounds themselves are
//! [`Round`](super::round::Round)'s.
//!
//! The drones are the mission's crew, by index; a round casts some of them as
//! foragers and some as followers (a relay recasts a follower as the next hop's
//! forager), and the campaign keeps each one's way walked.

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

/// Where a drone first takes off on the mission's map (metres, x north, y east)
/// and which way it faces then (radians clockwise from north): the operator's
/// placing of the crew, which the drones' own frames are turned and shifted by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    pub at: [f64; 2],
    pub heading: f64,
}

impl Spot {
    pub fn new(at: [f64; 2], heading_deg: f64) -> Self {
        Self {
            at,
            heading: heading_deg.to_radians(),
        }
    }

    /// A point of this drone's first take-off frame on the map.
    fn onto_map(self, [x, y]: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        [self.at[0] + c * x - s * y, self.at[1] + s * x + c * y]
    }

    /// A point of the map in this drone's first take-off frame.
    fn off_map(self, [x, y]: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.heading.sin_cos();
        let [dx, dy] = [x - self.at[0], y - self.at[1]];
        [c * dx + s * dy, -s * dx + c * dy]
    }
}

/// How a flown round ended, as the runner saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct RoundEnd {
    /// Each drone of the round (by crew index) where it believes it landed, in
    /// the frame it took off in for this round (metres forward and right), and
    /// why it gave up its part, if it did.
    pub landed: Vec<(usize, [f64; 2], Option<Abort>)>,
    /// The round's own ending: the operator's directive or a limit.
    pub ended: Option<RunState>,
}

/// The mission between and across its rounds.
#[derive(Debug, Clone)]
pub struct Campaign {
    rounds: usize,
    flown: usize,
    /// Each drone's first take-off spot on the map.
    spots: Vec<Spot>,
    /// Each drone's present take-off point in the frame of its first.
    homes: Vec<[f64; 2]>,
    ended: Option<RunState>,
}

impl Campaign {
    /// A mission of `rounds` rounds for a crew placed at `spots`.
    pub fn new(rounds: usize, spots: Vec<Spot>) -> Self {
        Self {
            rounds,
            flown: 0,
            homes: vec![[0.0; 2]; spots.len()],
            spots,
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
    /// the round ended it. A safety abort of any drone ends the mission
    /// failed: what made one drone give up (a geofence, a low battery, a lost
    /// link) still holds for the next round.
    pub fn round_over(&mut self, end: RoundEnd) -> Option<RunState> {
        self.flown += 1;
        for &(member, at, _) in &end.landed {
            let home = &mut self.homes[member];
            home[0] += at[0];
            home[1] += at[1];
        }
        let unsafe_end = end
            .landed
            .iter()
            .any(|(_, _, a)| matches!(a, Some(Abort::Safety(_))));
        self.ended = end
            .ended
            .or(unsafe_end.then_some(RunState::Failed))
            .or(self.ended);
        self.ended
    }

    /// Where `member` first took off, in its present take-off frame: a
    /// forager's dance is centred there, a follower's stand-off spot is there.
    pub fn first_spot(&self, member: usize) -> [f64; 2] {
        let [x, y] = self.homes[member];
        [-x, -y]
    }

    /// Where `forager` dances (its first take-off spot) in `follower`'s present
    /// take-off frame: where a recruited follower measures the place from.
    pub fn dance_seen_by(&self, forager: usize, follower: usize) -> [f64; 2] {
        let dance = self.spots[forager].at;
        let [x, y] = self.spots[follower].off_map(dance);
        let [hx, hy] = self.homes[follower];
        [x - hx, y - hy]
    }

    /// `member`'s estimate `at` (in its present take-off frame) on the map.
    pub fn on_map(&self, member: usize, at: [f64; 3]) -> [f64; 3] {
        let [hx, hy] = self.homes[member];
        let [x, y] = self.spots[member].onto_map([hx + at[0], hy + at[1]]);
        [x, y, at[2]]
    }
}

#[cfg(test)]
mod tests {
    use mission::safety::Reason;

    use super::*;

    /// The paper's pair: the follower on the map's origin facing north, the
    /// forager 5 m north of it facing it.
    fn pair(rounds: usize) -> Campaign {
        Campaign::new(
            rounds,
            vec![Spot::new([5.0, 0.0], 180.0), Spot::new([0.0, 0.0], 0.0)],
        )
    }

    fn landed(forager: [f64; 2], follower: [f64; 2]) -> RoundEnd {
        RoundEnd {
            landed: vec![(0, forager, None), (1, follower, None)],
            ended: None,
        }
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(a, b)| (a - b).abs() < 1e-9)
    }

    #[test]
    fn every_round_in_turn_then_complete() {
        let mut campaign = pair(3);
        for i in 0..3 {
            assert_eq!(campaign.next(Directive::Fly), Next::Round(i));
            assert_eq!(campaign.round_over(landed([0.0; 2], [0.0; 2])), None);
        }
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Complete));
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Complete));
    }

    #[test]
    fn an_empty_mission_is_complete_at_once() {
        assert_eq!(pair(0).next(Directive::Fly), Next::End(RunState::Complete));
    }

    #[test]
    fn a_directive_between_rounds_ends_the_mission_before_the_next() {
        for (directive, state) in [
            (Directive::Land, RunState::Landed),
            (Directive::Shutdown, RunState::Interrupted),
            (Directive::Emergency, RunState::Emergency),
        ] {
            let mut campaign = pair(3);
            assert_eq!(campaign.next(Directive::Fly), Next::Round(0));
            campaign.round_over(landed([0.0; 2], [0.0; 2]));
            assert_eq!(campaign.next(directive), Next::End(state));
            // An ended mission stays ended, whatever the operator says next.
            assert_eq!(campaign.next(Directive::Fly), Next::End(state));
        }
    }

    #[test]
    fn a_directive_before_the_first_round_flies_nothing() {
        let mut campaign = pair(2);
        assert_eq!(campaign.next(Directive::Land), Next::End(RunState::Landed));
    }

    #[test]
    fn a_round_that_cannot_start_fails_the_mission() {
        let mut campaign = pair(3);
        assert_eq!(campaign.next(Directive::Fly), Next::Round(0));
        assert_eq!(campaign.could_not_start(), RunState::Failed);
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Failed));
    }

    #[test]
    fn a_round_ended_by_the_operator_or_a_limit_ends_the_mission_so() {
        let mut campaign = pair(3);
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
        let mut campaign = pair(3);
        campaign.next(Directive::Fly);
        let gave_up = RoundEnd {
            landed: vec![
                (0, [0.0; 2], None),
                (1, [0.0; 2], Some(Abort::Timeout("watch"))),
            ],
            ended: None,
        };
        assert_eq!(campaign.round_over(gave_up), None);
        assert_eq!(campaign.next(Directive::Fly), Next::Round(1));
        let unsafe_round = RoundEnd {
            landed: vec![
                (0, [0.0; 2], Some(Abort::Safety(Reason::Geofence))),
                (1, [0.0; 2], None),
            ],
            ended: None,
        };
        assert_eq!(campaign.round_over(unsafe_round), Some(RunState::Failed));
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Failed));
    }

    #[test]
    fn each_round_takes_off_where_the_last_landed() {
        let mut campaign = pair(3);
        assert_eq!(campaign.first_spot(0), [0.0, 0.0]);
        assert_eq!(campaign.dance_seen_by(0, 1), [5.0, 0.0]);
        campaign.next(Directive::Fly);
        campaign.round_over(landed([0.5, -0.25], [2.0, 1.0]));
        assert_eq!(campaign.first_spot(0), [-0.5, 0.25]);
        assert_eq!(campaign.first_spot(1), [-2.0, -1.0]);
        assert_eq!(campaign.dance_seen_by(0, 1), [3.0, -1.0]);
        campaign.next(Directive::Fly);
        campaign.round_over(landed([0.5, 0.25], [-2.0, -1.0]));
        // Back on its first spot, the follower sees the dance where it was.
        assert_eq!(campaign.first_spot(0), [-1.0, 0.0]);
        assert_eq!(campaign.dance_seen_by(0, 1), [5.0, 0.0]);
    }

    #[test]
    fn both_drones_on_one_map_from_the_followers_first_spot() {
        let mut campaign = pair(2);
        assert!(close(campaign.on_map(1, [0.0, 0.0, 1.6]), [0.0, 0.0, 1.6]));
        // Facing the follower, the forager's "forward" is south.
        assert!(close(campaign.on_map(0, [1.0, 0.5, 1.7]), [4.0, -0.5, 1.7]));
        campaign.next(Directive::Fly);
        campaign.round_over(landed([1.0, 0.5], [0.5, 0.0]));
        // Standing still where they landed, they are where they were.
        assert!(close(campaign.on_map(0, [0.0, 0.0, 0.0]), [4.0, -0.5, 0.0]));
        assert!(close(campaign.on_map(1, [0.0, 0.0, 0.0]), [0.5, 0.0, 0.0]));
    }

    #[test]
    fn a_follower_beside_the_line_sees_the_dance_off_its_axis() {
        // A second watcher 1.5 m east of the first, facing north too, and a
        // third turned 90 degrees (facing east) 5 m west of the dance.
        let campaign = Campaign::new(
            1,
            vec![
                Spot::new([5.0, 0.0], 180.0),
                Spot::new([0.0, 0.0], 0.0),
                Spot::new([0.0, 1.5], 0.0),
                Spot::new([5.0, -5.0], 90.0),
            ],
        );
        assert_eq!(campaign.dance_seen_by(0, 2), [5.0, -1.5]);
        let [x, y] = campaign.dance_seen_by(0, 3);
        assert!((x - 5.0).abs() < 1e-9 && y.abs() < 1e-9, "{x} {y}");
        // Its forward is east on the map.
        assert!(close(campaign.on_map(3, [1.0, 0.0, 1.0]), [5.0, -4.0, 1.0]));
    }

    #[test]
    fn a_relay_hop_moves_only_the_drones_it_cast() {
        let mut campaign = Campaign::new(
            2,
            vec![
                Spot::new([5.0, 0.0], 180.0),
                Spot::new([0.0, 0.0], 0.0),
                Spot::new([-5.0, 0.0], 0.0),
            ],
        );
        campaign.next(Directive::Fly);
        campaign.round_over(landed([0.5, 0.0], [0.25, 0.0]));
        campaign.next(Directive::Fly);
        // The second hop: drone 1 dances for drone 2; drone 0 stays down.
        campaign.round_over(RoundEnd {
            landed: vec![(1, [0.0, 0.5], None), (2, [1.0, 0.0], None)],
            ended: None,
        });
        assert_eq!(campaign.first_spot(0), [-0.5, 0.0]);
        assert_eq!(campaign.first_spot(1), [-0.25, -0.5]);
        assert_eq!(campaign.first_spot(2), [-1.0, 0.0]);
        assert_eq!(campaign.next(Directive::Fly), Next::End(RunState::Complete));
    }
}

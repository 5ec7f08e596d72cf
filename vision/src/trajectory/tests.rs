//! The classifier on synthetic tracks, one test per nuisance.

use super::*;
use crate::synth::{Shape, along};

use crate::rng::Rng;

const CENTRE: [f64; 2] = [320.0, 180.0];

fn outline(shape: Shape, rotation: f64) -> Vec<[f64; 2]> {
    shape.outline(CENTRE, 110.0, rotation)
}

/// `n` points from `a` towards `b` (not reaching it).
fn line(a: [f64; 2], b: [f64; 2], n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let t = i as f64 / n as f64;
            [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]
        })
        .collect()
}

fn track(points: &[[f64; 2]]) -> Vec<TrackPoint> {
    points
        .iter()
        .map(|p| TrackPoint::seen(p[0], p[1]))
        .collect()
}

fn check(shape: Shape, points: &[TrackPoint], what: &str) {
    let c = classify(points, &ClassifierConfig::default());
    assert_eq!(
        c.pattern,
        shape.pattern(),
        "{what}: {shape:?} read as {:?} ({:?}) {:#?}",
        c.pattern,
        c.reason,
        c.features
    );
    assert!(
        (0.5..=1.0).contains(&c.confidence),
        "{what}: confidence {}",
        c.confidence
    );
}

fn check_none(points: &[TrackPoint], what: &str) {
    let c = classify(points, &ClassifierConfig::default());
    assert_eq!(
        c.pattern,
        Pattern::None,
        "{what}: read as {:?} {:#?}",
        c.pattern,
        c.features
    );
}

/// Views a shape's plane tilted by `tilt` about the image's horizontal axis from a
/// pinhole camera (f = 500 px, 5 m away, the shape about 1 m across).
fn tilted(points: &[[f64; 2]], tilt: f64) -> Vec<[f64; 2]> {
    let metres_per_px = 1.0 / 220.0;
    points
        .iter()
        .map(|p| {
            let (x, y) = (
                (p[0] - CENTRE[0]) * metres_per_px,
                (p[1] - CENTRE[1]) * metres_per_px,
            );
            let z = 5.0 + y * tilt.sin();
            [
                CENTRE[0] + 500.0 * x / z * 2.2,
                CENTRE[1] + 500.0 * y * tilt.cos() / z * 2.2,
            ]
        })
        .collect()
}

/// A box filter over `fraction` of the loop: corners become arcs.
fn rounded(points: &[[f64; 2]], fraction: f64) -> Vec<[f64; 2]> {
    let n = points.len();
    let half = ((n as f64 * fraction) / 2.0).max(1.0) as i64;
    (0..n)
        .map(|i| {
            let mut acc = [0.0; 2];
            for k in -half..=half {
                let p = points[(i as i64 + k).rem_euclid(n as i64) as usize];
                acc[0] += p[0];
                acc[1] += p[1];
            }
            let m = (2 * half + 1) as f64;
            [acc[0] / m, acc[1] / m]
        })
        .collect()
}

#[test]
fn ideal_shapes() {
    for shape in Shape::ALL {
        check(shape, &track(&along(&outline(shape, 0.0), 300)), "ideal");
    }
}

#[test]
fn in_plane_rotation() {
    for shape in Shape::ALL {
        for k in 0..12 {
            let r = k as f64 * std::f64::consts::PI / 12.0;
            check(
                shape,
                &track(&along(&outline(shape, r), 300)),
                &format!("rotated {r:.2}"),
            );
        }
    }
}

#[test]
fn viewing_angles_up_to_60_degrees() {
    for shape in Shape::ALL {
        for deg in [0.0f64, 20.0, 40.0, 50.0, 60.0] {
            for rot in [0.0, 0.4] {
                let pts = tilted(&along(&outline(shape, rot), 300), deg.to_radians());
                check(shape, &track(&pts), &format!("tilt {deg}° rot {rot}"));
            }
        }
    }
}

#[test]
fn rounded_corners() {
    for shape in Shape::ALL {
        // A box filter over 8 % of the perimeter rounds a square's corners with fillets of
        // about 16 % of its side, past the 15 % the stress tests call for.
        for fraction in [0.03, 0.06, 0.08] {
            let pts = rounded(&along(&outline(shape, 0.3), 300), fraction);
            check(shape, &track(&pts), &format!("rounded {fraction}"));
        }
    }
}

#[test]
fn none_a_sliver_out_along_one_line_and_back_along_another() {
    // What a path following one drone across the picture and another back
    // looks like: a closed, simple, straight-sided but hair-thin loop.
    let sliver = along(&[[60.0, 130.0], [420.0, 110.0], [425.0, 160.0]], 300);
    check_none(&track(&sliver), "sliver");
    let c = classify(&track(&sliver), &ClassifierConfig::default());
    assert_eq!(c.reason, Some("too thin"));
    // A 2:1 rectangle seen 60° off-axis is thin too, but not that thin.
    let wide: Vec<[f64; 2]> = along(&outline(Shape::Rectangle, 0.0), 300)
        .into_iter()
        .map(|p| [p[0], CENTRE[1] + (p[1] - CENTRE[1]) * 0.25])
        .collect();
    check(Shape::Rectangle, &track(&wide), "a 2:1 rectangle at 60°");
}

#[test]
fn a_triangle_with_a_corner_cut_off_is_still_a_triangle() {
    // A pillar or a late turn takes a quarter off one corner: four straight
    // sides, but nothing a rectangle seen from any angle would make.
    for rotation in [0.0, 0.7, 2.1] {
        for cut in [0.15, 0.25] {
            let t = outline(Shape::Triangle, rotation);
            let toward = |from: [f64; 2], to: [f64; 2]| {
                [
                    from[0] + cut * (to[0] - from[0]),
                    from[1] + cut * (to[1] - from[1]),
                ]
            };
            let blunted = [t[0], t[1], toward(t[2], t[1]), toward(t[2], t[0])];
            let pts = along(&blunted, 300);
            check(
                Shape::Triangle,
                &track(&pts),
                &format!("cut {cut} rot {rotation}"),
            );
        }
    }
}

#[test]
fn jitter_and_drift() {
    let mut rng = Rng::new(11);
    for shape in Shape::ALL {
        for _ in 0..10 {
            let pts: Vec<[f64; 2]> = along(&outline(shape, 0.2), 300)
                .into_iter()
                .enumerate()
                .map(|(i, p)| {
                    [
                        p[0] + rng.gaussian(2.0) + i as f64 * 0.01,
                        p[1] + rng.gaussian(2.0),
                    ]
                })
                .collect();
            check(shape, &track(&pts), "jitter");
        }
    }
}

#[test]
fn pauses_at_vertices() {
    for shape in [Shape::Triangle, Shape::Rectangle] {
        let corners = outline(shape, 0.1);
        let mut pts = Vec::new();
        let per_edge = along(&corners, 300);
        for (i, p) in per_edge.iter().enumerate() {
            // A second at every vertex: 30 frames on the same spot.
            let at_vertex = corners.iter().any(|c| dist(*c, *p) < 2.0);
            let repeats = if at_vertex { 30 } else { 1 };
            pts.extend(std::iter::repeat_n(*p, repeats));
            let _ = i;
        }
        check(shape, &track(&pts), "pauses");
    }
    // A circle flown with a pause is still a circle.
    let mut pts = along(&outline(Shape::Circle, 0.0), 300);
    let stop = pts[100];
    pts.splice(100..100, std::iter::repeat_n(stop, 40));
    check(Shape::Circle, &track(&pts), "pause on a circle");
}

#[test]
fn tracker_noise_outliers() {
    let mut rng = Rng::new(5);
    for shape in Shape::ALL {
        let pts: Vec<[f64; 2]> = along(&outline(shape, 0.5), 300)
            .into_iter()
            .map(|p| {
                if rng.unit() < 0.02 {
                    [p[0] + rng.gaussian(6.0), p[1] + rng.gaussian(6.0)]
                } else {
                    p
                }
            })
            .collect();
        check(shape, &track(&pts), "outliers");
    }
}

#[test]
fn up_to_15_percent_occluded() {
    for shape in Shape::ALL {
        for start in [0.0, 0.3, 0.55, 0.8] {
            let pts = along(&outline(shape, 0.25), 300);
            let (a, b) = ((start * 300.0) as usize, (start * 300.0) as usize + 45);
            let t: Vec<TrackPoint> = pts
                .iter()
                .enumerate()
                .map(|(i, p)| TrackPoint {
                    visible: !(a..b).contains(&i),
                    ..TrackPoint::seen(p[0], p[1])
                })
                .collect();
            check(shape, &t, &format!("occluded from {start}"));
        }
    }
}

#[test]
fn everything_at_once() {
    let mut rng = Rng::new(99);
    for shape in Shape::ALL {
        for k in 0..6 {
            let rot = k as f64 * 0.5;
            let tilt = (10.0 + 8.0 * k as f64).to_radians();
            let pts = tilted(&rounded(&along(&outline(shape, rot), 300), 0.1), tilt);
            let t: Vec<TrackPoint> = pts
                .iter()
                .enumerate()
                .map(|(i, p)| TrackPoint {
                    visible: !(100..130).contains(&i),
                    ..TrackPoint::seen(p[0] + rng.gaussian(1.5), p[1] + rng.gaussian(1.5))
                })
                .collect();
            check(shape, &t, &format!("all nuisances, k={k}"));
        }
    }
}

#[test]
fn none_open_arcs() {
    for turns in [0.8, 1.0, 1.2, 1.3] {
        let pts: Vec<[f64; 2]> = (0..200)
            .map(|i| {
                let a = i as f64 / 199.0 * turns * std::f64::consts::PI;
                [CENTRE[0] + 100.0 * a.cos(), CENTRE[1] + 100.0 * a.sin()]
            })
            .collect();
        check_none(&track(&pts), &format!("arc of {turns} pi"));
    }
}

#[test]
fn none_lines_and_back_and_forth() {
    let line: Vec<[f64; 2]> = (0..200)
        .map(|i| [100.0 + i as f64 * 2.0, 180.0 + i as f64 * 0.3])
        .collect();
    check_none(&track(&line), "a line");
    let back: Vec<[f64; 2]> = (0..300)
        .map(|i| {
            let t = (i % 100) as f64 / 100.0;
            let x = if (i / 100) % 2 == 0 { t } else { 1.0 - t };
            [100.0 + 300.0 * x, 180.0]
        })
        .collect();
    check_none(&track(&back), "back and forth");
}

#[test]
fn none_hovering() {
    let mut rng = Rng::new(3);
    let pts: Vec<[f64; 2]> = (0..300)
        .map(|_| [CENTRE[0] + rng.gaussian(3.0), CENTRE[1] + rng.gaussian(3.0)])
        .collect();
    check_none(&track(&pts), "hovering");
}

#[test]
fn none_random_motion_and_figure_eights() {
    let mut rng = Rng::new(17);
    for _ in 0..10 {
        let mut p = CENTRE;
        let mut v = [0.0, 0.0];
        let walk: Vec<[f64; 2]> = (0..300)
            .map(|_| {
                v = [
                    v[0] * 0.9 + rng.gaussian(3.0),
                    v[1] * 0.9 + rng.gaussian(3.0),
                ];
                p = [p[0] + v[0], p[1] + v[1]];
                p
            })
            .collect();
        let c = classify(&track(&walk), &ClassifierConfig::default());
        assert_eq!(
            c.pattern,
            Pattern::None,
            "random walk read as {:?} {:#?}",
            c.pattern,
            c.features
        );
    }
    let eight: Vec<[f64; 2]> = (0..300)
        .map(|i| {
            let a = i as f64 / 300.0 * std::f64::consts::TAU;
            [
                CENTRE[0] + 120.0 * a.sin(),
                CENTRE[1] + 60.0 * (2.0 * a).sin(),
            ]
        })
        .collect();
    check_none(&track(&eight), "figure eight");
}

#[test]
fn features_of_ideal_shapes_match_theory() {
    let f = |shape| {
        classify(
            &track(&along(&outline(shape, 0.0), 400)),
            &ClassifierConfig::default(),
        )
        .features
    };
    let (tri, circle, square) = (f(Shape::Triangle), f(Shape::Circle), f(Shape::Rectangle));
    assert!(tri.triangularity > 0.9, "{tri:?}");
    assert!(
        (circle.triangularity - 3.0 * 3f64.sqrt() / (4.0 * std::f64::consts::PI)).abs() < 0.02,
        "{circle:?}"
    );
    assert!((circle.quadrilaterality - 2.0 / std::f64::consts::PI).abs() < 0.02);
    assert!(
        square.quadrilaterality > 0.9 && (square.triangularity - 0.5).abs() < 0.05,
        "{square:?}"
    );
    assert!(circle.ellipse_residual < 0.01);
    assert!((circle.winding.abs() - 360.0).abs() < 1.0);
}

#[test]
fn the_dance_is_found_inside_an_arrival_and_a_departure() {
    for shape in Shape::ALL {
        let lap = along(&outline(shape, 0.3), 300);
        let start = lap[0];
        // Flying in from the lower left, the lap, then descending away.
        let mut pts: Vec<[f64; 2]> = (0..80)
            .map(|i| {
                let t = i as f64 / 80.0;
                [start[0] - 150.0 * (1.0 - t), start[1] + 120.0 * (1.0 - t)]
            })
            .collect();
        pts.extend(&lap);
        pts.push(start);
        pts.extend((0..60).map(|i| [start[0], start[1] + i as f64 * 2.0]));
        let whole = classify(&track(&pts), &ClassifierConfig::default());
        assert_eq!(
            whole.pattern,
            Pattern::None,
            "{shape:?}: the whole path is open"
        );
        let found = classify_loop(&track(&pts), &ClassifierConfig::default());
        assert_eq!(
            found.pattern,
            shape.pattern(),
            "{shape:?}: {:#?}",
            found.features
        );
    }
}

#[test]
fn the_dance_after_its_starting_pause_is_found_whatever_came_before() {
    // The forager flew in from the right, overshot into the circle, came back
    // to its start, settled there for a second and flew one lap, ending (lagging)
    // just short of it. The whole track closes (its first point is near its
    // last), so the longest "loop" is the whole track, approach included, and no
    // conic fits that; what follows the pause is the circle.
    let r = 100.0;
    let start = [CENTRE[0] + r, CENTRE[1]];
    let inside = [CENTRE[0] + 0.3 * r, CENTRE[1]];
    let mut pts = line([start[0] + 30.0, start[1] - 6.0], inside, 50);
    pts.extend(line(inside, start, 35));
    let mut jitter = Rng::new(3);
    pts.extend((0..30).map(|_| {
        [
            start[0] + jitter.gaussian(1.0),
            start[1] + jitter.gaussian(1.0),
        ]
    }));
    pts.extend((0..300).map(|i| {
        let a = i as f64 / 300.0 * 0.97 * std::f64::consts::TAU;
        [CENTRE[0] + r * a.cos(), CENTRE[1] + r * a.sin()]
    }));
    only_a_second_look_finds(Shape::Circle, &pts);
    // Without the pause, the lap is still the loop that closes at the end.
    let no_pause: Vec<[f64; 2]> = pts[..85].iter().chain(&pts[115..]).copied().collect();
    only_a_second_look_finds(Shape::Circle, &no_pause);
}

#[test]
fn the_dance_between_its_starting_pause_and_its_closing_hold_is_found() {
    // The demo's forager: it rises from the ground into view below its start,
    // settles there, flies one lap and holds its end, then lands where it took
    // off. The whole track closes (a stick up and down to the ground hangs off
    // the circle), so the longest loop is all of it; what follows the pause runs
    // down to the ground and is open. Between the pause and the hold: the circle.
    let r = 100.0;
    let start = [CENTRE[0] + r, CENTRE[1]];
    let ground = [start[0], start[1] + 160.0];
    let mut jitter = Rng::new(5);
    let mut still = |at: [f64; 2], n: usize| -> Vec<[f64; 2]> {
        (0..n)
            .map(|_| [at[0] + jitter.gaussian(1.0), at[1] + jitter.gaussian(1.0)])
            .collect()
    };
    let mut pts = line(ground, start, 60);
    pts.extend(still(start, 30));
    pts.extend((0..300).map(|i| {
        let a = i as f64 / 300.0 * std::f64::consts::TAU;
        [CENTRE[0] + r * a.cos(), CENTRE[1] + r * a.sin()]
    }));
    pts.extend(still(start, 40));
    pts.extend(line(start, ground, 60));
    pts.extend(still(ground, 40));
    only_a_second_look_finds(Shape::Circle, &pts);
    // Up and down without a lap between is still nothing.
    let no_lap: Vec<[f64; 2]> = pts[..90].iter().chain(&pts[390..]).copied().collect();
    check_none_loop(&track(&no_lap), "a climb, a pause and a landing");
}

#[test]
fn an_arc_with_tails_is_still_none() {
    let arc: Vec<[f64; 2]> = (0..200)
        .map(|i| {
            let a = i as f64 / 199.0 * 1.2 * std::f64::consts::PI;
            [CENTRE[0] + 100.0 * a.cos(), CENTRE[1] + 100.0 * a.sin()]
        })
        .collect();
    check_none_loop(&track(&arc), "arc");
}

/// The whole track is no shape; [`classify_loop`] finds `shape` inside it.
#[test]
fn the_lap_that_just_closed_is_found_without_the_loop_flown_arriving() {
    // The swarm demo's forager, seen face-on: it came in from above, swung
    // down through its first vertex, looped back over it while settling (never
    // still enough for a pause) and flew one lap, which has just closed. The
    // longest stretch that closes starts where the arrival first crossed the
    // vertex, and takes in the loop.
    let tri = Shape::Triangle.outline(CENTRE, 110.0, 0.0);
    let v = tri[0];
    let at = |dx: f64, dy: f64| [v[0] + dx, v[1] + dy];
    let mut pts = line(at(60.0, -45.0), at(-20.0, 20.0), 45);
    pts.extend(line(at(-20.0, 20.0), at(-40.0, -30.0), 25));
    pts.extend(line(at(-40.0, -30.0), at(25.0, -40.0), 30));
    pts.extend(line(at(25.0, -40.0), v, 25));
    pts.extend(along(&tri, 300));
    pts.push(v);
    only_a_second_look_finds(Shape::Triangle, &pts);
    // It begins on the lap's first leg, within 5 % of the lap of its end.
    let t = track(&pts);
    let lap = latest_loop_to_end(&t, 0.6).unwrap();
    assert_eq!(*lap.end(), t.len() - 1);
    assert!((125..145).contains(lap.start()), "{lap:?}");
}

fn only_a_second_look_finds(shape: Shape, points: &[[f64; 2]]) {
    let t = track(points);
    let config = ClassifierConfig::default();
    assert_eq!(classify(&t, &config).pattern, Pattern::None);
    let c = classify_loop(&t, &config);
    assert_eq!(c.pattern, shape.pattern(), "{:#?}", c.features);
}

fn check_none_loop(points: &[TrackPoint], what: &str) {
    let c = classify_loop(points, &ClassifierConfig::default());
    assert_eq!(c.pattern, Pattern::None, "{what}: read as {:?}", c.pattern);
}

#[test]
fn a_loop_smaller_than_two_drones_is_no_dance() {
    // The same clean triangle, 60 px across: a dance if the drone flying it looks
    // 12 px big (a far dancer), a wobble if it looks 50 px big (one settling
    // onto its spot, near).
    let pts = along(&Shape::Triangle.outline(CENTRE, 30.0, 0.2), 200);
    let with_span = |span: f64| -> Vec<TrackPoint> {
        pts.iter()
            .map(|p| TrackPoint {
                span,
                ..TrackPoint::seen(p[0], p[1])
            })
            .collect()
    };
    let config = ClassifierConfig::default();
    let far = classify(&with_span(12.0), &config);
    assert_eq!(far.pattern, Pattern::Triangle, "{:?}", far.reason);
    let near = classify(&with_span(50.0), &config);
    assert_eq!(near.pattern, Pattern::None);
    assert_eq!(near.reason, Some("too small: hovering"));
    assert!((near.features.body - 50.0).abs() < 1e-9);
    // Unmeasured spans (0) leave the fixed floor alone.
    assert_eq!(
        classify(&with_span(0.0), &config).pattern,
        Pattern::Triangle
    );
}

#[test]
fn corner_cut_measures_what_a_quadrilateral_leaves_of_a_triangle() {
    let square = [[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]];
    assert_eq!(corner_cut(&square), 1.0, "parallel sides never meet");
    // A triangle with a quarter of two sides cut off one corner leaves out
    // a sixteenth of it.
    let (a, b, c) = ([0.0, 0.0], [200.0, 0.0], [100.0, 170.0]);
    let toward = |from: [f64; 2], to: [f64; 2]| {
        [
            from[0] + 0.25 * (to[0] - from[0]),
            from[1] + 0.25 * (to[1] - from[1]),
        ]
    };
    let blunted = [a, b, toward(c, b), toward(c, a)];
    assert!((corner_cut(&blunted) - 0.0625).abs() < 1e-9);
    // A trapezoid whose top is half its base: the legs meet over a quarter.
    let trapezoid = [[0.0, 0.0], [200.0, 0.0], [150.0, 80.0], [50.0, 80.0]];
    assert!((corner_cut(&trapezoid) - 0.25).abs() < 1e-9);
}

/// `points` as tracked, coasted (unseen) within `reach` of `corner`: a pillar
/// in front of that corner.
fn hidden_about(points: &[[f64; 2]], corner: [f64; 2], reach: f64) -> Vec<TrackPoint> {
    points
        .iter()
        .map(|&p| {
            if dist(p, corner) < reach {
                TrackPoint::unseen(p[0], p[1])
            } else {
                TrackPoint::seen(p[0], p[1])
            }
        })
        .collect()
}

#[test]
fn a_corner_hidden_leaves_its_chord_unseen_and_a_flown_one_does_not() {
    let t = outline(Shape::Triangle, 0.4);
    let reach = 0.3 * dist(t[2], t[1]);
    // The triangle flown whole, the tracker coasting near its third corner
    // (a pillar there): the path seen jumps across a chord.
    let hidden = hidden_about(&along(&t, 300), t[2], reach);
    let c = classify(&hidden, &ClassifierConfig::default());
    assert!(c.features.corner_cut < 0.3, "{:#?}", c.features);
    assert_eq!(
        c.features.hidden_corner_cut, c.features.corner_cut,
        "{:#?}",
        c.features
    );
    // The same outline flown along the chord, every point seen.
    let toward = |from: [f64; 2], to: [f64; 2]| {
        let k = reach / dist(from, to);
        [
            from[0] + k * (to[0] - from[0]),
            from[1] + k * (to[1] - from[1]),
        ]
    };
    let blunted = [t[0], t[1], toward(t[2], t[1]), toward(t[2], t[0])];
    let c = classify(&track(&along(&blunted, 300)), &ClassifierConfig::default());
    assert!(c.features.corner_cut < 0.3, "{:#?}", c.features);
    assert_eq!(c.features.hidden_corner_cut, 1.0, "{:#?}", c.features);
    // Parallel sides cut nothing, seen or not.
    let square = Shape::Rectangle.outline(CENTRE, 110.0, 0.0);
    let c = classify(&track(&along(&square, 300)), &ClassifierConfig::default());
    assert_eq!(c.features.hidden_corner_cut, 1.0, "{:#?}", c.features);
}

#[test]
fn a_triangle_seen_askew_with_a_corner_hidden_is_a_triangle() {
    // 53° off axis (squashed to 0.6), 0.6 of the shorter side hidden about a
    // corner: cut too deep for a corner flown blunt, along a chord never seen.
    let without_the_rule = ClassifierConfig {
        max_hidden_side_seen: -1.0,
        ..ClassifierConfig::default()
    };
    for (rotation, corner) in [(0.3, 2), (1.2, 1), (2.5, 1), (4.0, 1)] {
        let t: Vec<[f64; 2]> = outline(Shape::Triangle, rotation)
            .into_iter()
            .map(|p| [p[0], CENTRE[1] + (p[1] - CENTRE[1]) * 0.6])
            .collect();
        let apex = t[corner];
        let reach = 0.6 * dist(apex, t[(corner + 1) % 3]).min(dist(apex, t[(corner + 2) % 3]));
        let hidden = hidden_about(&along(&t, 300), apex, reach);
        let c = classify(&hidden, &ClassifierConfig::default());
        assert_eq!(
            c.pattern,
            Pattern::Triangle,
            "{rotation}: {:#?}",
            c.features
        );
        let f = c.features;
        assert!(f.hidden_corner_cut > 0.3, "{rotation}: {f:#?}");
        assert_eq!(
            classify(&hidden, &without_the_rule).pattern,
            Pattern::Rectangle,
            "{rotation}: the flown-blunt rule alone reads a quadrilateral"
        );
    }
}

#[test]
fn a_quadrilateral_no_triangle_with_a_corner_cut_off_is_a_rectangle() {
    // Any convex quadrilateral is some view of a rectangle (a near, steep
    // camera's, or one whose first corner the arrival stretched out, live):
    // this one is 0.7 triangular, past the 0.65 of a blunted triangle, but
    // its sides, carried on past any one of them, leave out 0.41 of the
    // triangle they close.
    let quad = [
        [200.0, 40.0],
        [440.0, 120.0],
        [440.0, 240.0],
        [300.0, 240.0],
    ];
    let c = classify(&track(&along(&quad, 300)), &ClassifierConfig::default());
    assert!(c.features.triangularity >= 0.65, "{:#?}", c.features);
    assert!(
        (c.features.corner_cut - 0.41).abs() < 0.02,
        "{:#?}",
        c.features
    );
    assert_eq!(c.pattern, Pattern::Rectangle, "{:#?}", c.features);
}

#[test]
fn a_stretch_is_measured_against_the_object_over_the_whole_track() {
    // A near forager (50 px) flies in and settles, mostly absorbed by the
    // background model: its blobs shrink to 8 px, and its settling wobble
    // draws an 80 px loop after a pause. Measured by its own blobs, ten body
    // lengths; by the drone seen arriving, under two.
    let wobble = along(&Shape::Triangle.outline(CENTRE, 40.0, 0.3), 120);
    let start = wobble[0];
    let with_spans = |arriving: f64, settling: f64| -> Vec<TrackPoint> {
        let arrival = line([start[0] - 300.0, start[1] - 100.0], start, 200);
        let hold = vec![start; 25];
        let seen = |span: f64| {
            move |p: &[f64; 2]| TrackPoint {
                span,
                ..TrackPoint::seen(p[0], p[1])
            }
        };
        arrival
            .iter()
            .map(seen(arriving))
            .chain(
                hold.iter()
                    .chain(&wobble)
                    .chain([&start])
                    .map(seen(settling)),
            )
            .collect()
    };
    let config = ClassifierConfig::default();
    assert_eq!(
        classify(&with_spans(50.0, 8.0), &config).pattern,
        Pattern::None
    );
    assert_eq!(
        classify_loop(&with_spans(50.0, 8.0), &config).pattern,
        Pattern::None
    );
    // A far drone, 8 px throughout: the same loop is a dance.
    assert_eq!(
        classify_loop(&with_spans(8.0, 8.0), &config).pattern,
        Pattern::Triangle
    );
}

#[test]
fn a_loop_closed_in_sight_is_preferred_to_one_closed_unseen() {
    // A lap of a rectangle seen to its close, then half its first side again
    // before the tracker lost it and coasted: the whole track is a rectangle
    // too, but one whose closing went unseen.
    let rect = Shape::Rectangle.outline(CENTRE, 110.0, 0.0);
    let mut t = track(&along(&rect, 300));
    t.extend(track(&line(rect[0], rect[1], 20)));
    let last = *t.last().unwrap();
    t.extend((0..10).map(|_| TrackPoint::unseen(last.x, last.y)));
    let config = ClassifierConfig::default();
    let whole = classify(&t, &config);
    assert_eq!(whole.pattern, Pattern::Rectangle);
    assert!(whole.features.closed_unseen, "{:#?}", whole.features);
    let c = classify_loop(&t, &config);
    assert_eq!(c.pattern, Pattern::Rectangle);
    assert!(!c.features.closed_unseen, "{:#?}", c.features);
    // A lap seen whole is not flagged.
    assert!(
        !classify(&track(&along(&rect, 300)), &config)
            .features
            .closed_unseen
    );
}

#[test]
fn the_take_off_and_landing_on_one_spot_are_cut_off_the_dance() {
    // Up from the ground to the first vertex, a lap, and down again the same
    // way: the path closes, with a tail its two ends share.
    let tri = Shape::Triangle.outline(CENTRE, 110.0, 0.0);
    let (v, ground) = (tri[0], [tri[0][0] + 4.0, tri[0][1] + 160.0]);
    let spans = |p: &[f64; 2]| TrackPoint {
        span: 20.0,
        ..TrackPoint::seen(p[0], p[1])
    };
    let mut pts = line(ground, v, 60);
    pts.extend(along(&tri, 300));
    pts.extend(line(v, [ground[0] - 6.0, ground[1]], 60));
    let t: Vec<TrackPoint> = pts.iter().map(spans).collect();
    let config = ClassifierConfig::default();
    assert_eq!(
        classify(&t, &config).pattern,
        Pattern::None,
        "{:#?}",
        classify(&t, &config)
    );
    let cut = without_shared_tails(&t, 20.0).unwrap();
    assert!((55..=65).contains(cut.start()), "{cut:?}");
    assert!((355..=365).contains(cut.end()), "{cut:?}");
    assert_eq!(classify_loop(&t, &config).pattern, Pattern::Triangle);
}

#[test]
fn turning_legs_count_loops_turned_one_way_then_the_other() {
    let dance = |runs| {
        turning_legs(&crate::waggle::tests::figure_eight(
            60.0,
            6.0,
            runs,
            60.0,
            0.5,
            &|_| 0.0,
        ))
    };
    // A dance's lobes, left and right in turn: one leg each, but for the
    // last, whose return loop ends before it turns into another run.
    assert_eq!(dance(3), 2);
    assert_eq!(dance(6), 5);
    // A shape flown twice round turns one way throughout: one leg, however
    // long, and with tracker jitter on it.
    let mut rng = Rng::new(3);
    let laps: Vec<[f64; 2]> = along(&outline(Shape::Triangle, 0.4), 300)
        .into_iter()
        .cycle()
        .take(600)
        .map(|p| [p[0] + rng.gaussian(1.5), p[1] + rng.gaussian(1.5)])
        .collect();
    assert_eq!(turning_legs(&track(&laps)), 1);
    // A settling loop the other way before the lap and after it: three legs.
    let circle = |c: [f64; 2], r: f64, way: f64| -> Vec<[f64; 2]> {
        (0..60)
            .map(|i| {
                let a = way * i as f64 / 60.0 * std::f64::consts::TAU;
                [c[0] + r * a.sin(), c[1] - r + r * a.cos()]
            })
            .collect()
    };
    let tri = outline(Shape::Triangle, 0.0);
    let lap = along(&tri, 300);
    let way = if winding(&circle(tri[0], 20.0, 1.0)).signum() == winding(&lap).signum() {
        -1.0
    } else {
        1.0
    };
    let mut settled = circle(tri[0], 20.0, way);
    settled.extend(&lap);
    settled.extend(circle(tri[0], 20.0, way));
    assert_eq!(turning_legs(&track(&settled)), 3);
    // Hovering in place, however long, turns no loop's worth at all.
    let hover: Vec<[f64; 2]> = (0..900)
        .map(|_| [CENTRE[0] + rng.gaussian(2.0), CENTRE[1] + rng.gaussian(2.0)])
        .collect();
    assert_eq!(turning_legs(&track(&hover)), 0);
}

"""What a live waggle round's forager really flew, read off the simulator's truth.

    python3 bench/python/waggle_truth.py DEMO.json TRUTH.csv [DEMO.json TRUTH.csv ...]

DEMO.json is `mrocs demo --pattern waggle --json` output, TRUTH.csv the same
run's `--truth` file. For each round it fits the dance protocol's path
(mission::waggle, with docs/mission.md's defaults: six runs of 1.2 m swinging
0.2 m sideways at about 0.8 Hz, a whole number of swings a run, lasting
1.5 s + 0.4 s per metre, each followed by a 4 s return loop 0.8 m out) to the
forager's true track to find when the dance started, then prints each run's
direction as flown (least squares of its position over time, in the plane
facing the follower, clockwise from up), as the follower's camera saw it from
where it truly was (the parallax of its own drift left in), how far the
follower drifted over it, and how far the decoded bearing is from the mean of
the runs it saw (its last `runs_seen`: a follower starts watching late, not
early). Needs numpy.
"""

import csv
import json
import math
import sys

import numpy as np

RUNS, RUN_LENGTH, SWING, SWING_HZ = 6, 1.2, 0.2, 0.8
LOOP_SECONDS, LOOP_WIDTH = 4.0, 0.8
SECONDS_AT_ZERO, SECONDS_PER_METRE = 1.5, 0.4


def run_seconds(distance):
    return SECONDS_AT_ZERO + SECONDS_PER_METRE * distance


def protocol_position(bearing, distance, t):
    """The dancer's place t s into the dance: (right, up) metres from its middle."""
    run = run_seconds(distance)
    period = run + LOOP_SECONDS
    t = min(max(t, 0.0), RUNS * period)
    k = min(int(t // period), RUNS - 1)
    tau = t - k * period
    half = RUN_LENGTH / 2
    s, c = math.sin(math.radians(bearing)), math.cos(math.radians(bearing))

    def plane(a, b):
        return (a * s + b * c, a * c - b * s)

    if tau < run:
        u, v = plane(-half + RUN_LENGTH * tau / run, 0.0)
        rate = max(round(SWING_HZ * run), 1) / run
        return (u + SWING * (1 - math.cos(2 * math.pi * rate * tau)) / 2, v)
    side = 1.0 if k % 2 == 0 else -1.0
    along = RUN_LENGTH / run
    arc = LOOP_SECONDS / 2
    back = 0.9 * RUN_LENGTH / arc
    tau -= run
    if tau < arc:
        start, end, x = ((half, 0), (along, 0)), ((0, side * LOOP_WIDTH), (-back, 0)), tau / arc
    else:
        start, end, x = ((0, side * LOOP_WIDTH), (-back, 0)), ((-half, 0), (along, 0)), min((tau - arc) / arc, 1)
    h00, h10 = 2 * x**3 - 3 * x * x + 1, x**3 - 2 * x * x + x
    h01, h11 = -2 * x**3 + 3 * x * x, x**3 - x * x

    def at(i):
        return h00 * start[0][i] + h10 * arc * start[1][i] + h01 * end[0][i] + h11 * arc * end[1][i]

    return plane(at(0), at(1))


def direction(t, right, up):
    """Clockwise from up, degrees, of the least-squares velocity."""
    return math.degrees(math.atan2(np.polyfit(t, right, 1)[0], np.polyfit(t, up, 1)[0])) % 360


def circular_mean(degrees):
    r = np.radians(degrees)
    return math.degrees(math.atan2(np.mean(np.sin(r)), np.mean(np.cos(r)))) % 360


def signed(a):
    return (a + 180) % 360 - 180


def tracks(path):
    """Time, forager and follower (x north, y east, z up) while both fly."""
    poses = {"forager": {}, "follower": {}}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["name"] in poses:
                poses[row["name"]][row["t"]] = (float(row["x"]), float(row["y"]), float(row["z"]))
    both = sorted(set(poses["forager"]) & set(poses["follower"]), key=float)
    t = np.array([float(s) for s in both])
    forager = np.array([poses["forager"][s] for s in both])
    follower = np.array([poses["follower"][s] for s in both])
    flying = (forager[:, 2] > 0.5) & (follower[:, 2] > 0.5)
    return t[flying], forager[flying], follower[flying]


def analyse(demo, truth):
    waggle = json.load(open(demo))["rounds"][0]["waggle"]
    bearing, distance = waggle["true_bearing_deg"], waggle["true_distance_m"]
    t, forager, follower = tracks(truth)
    # The plane facing the follower: right across its line of sight, and up.
    sight = forager[:, :2].mean(0) - follower[0, :2]
    ahead = sight / np.linalg.norm(sight)
    across = np.array([-ahead[1], ahead[0]])

    def plane(p):
        return p[:, :2] @ across, p[:, 2]

    right, up = plane(forager)
    period = run_seconds(distance) + LOOP_SECONDS
    duration = RUNS * period
    best = None
    for t0 in np.arange(t[0], t[-1] - duration, 0.05):
        window = (t >= t0) & (t <= t0 + duration)
        model = np.array([protocol_position(bearing, distance, s - t0) for s in t[window]])
        seen = np.column_stack([right[window], up[window]])
        offset = (seen - model).mean(0)
        error = ((seen - model - offset) ** 2).sum(1).mean()
        if best is None or error < best[0]:
            best = (error, t0)
    error, start = best
    print(f"{demo}: {bearing:.0f}°, {distance:g} m; the protocol's path fits the flight within {math.sqrt(error):.2f} m RMS")
    flown, seen, drifts = [], [], []
    for k in range(RUNS):
        a = start + k * period
        w = (t >= a) & (t <= a + run_seconds(distance))
        flown.append(direction(t[w], right[w], up[w]))
        depth = (forager[w, :2] - follower[w, :2]) @ ahead
        r_f, u_f = plane(follower[w])
        seen.append(direction(t[w], (right[w] - r_f) / depth, (up[w] - u_f) / depth))
        drifts.append(math.hypot(r_f[-1] - r_f[0], u_f[-1] - u_f[0]))
    print("  flown  ", " ".join(f"{x:6.1f}" for x in flown))
    print("  seen   ", " ".join(f"{x:6.1f}" for x in seen))
    print("  drift  ", " ".join(f"{100 * x:4.0f}cm" for x in drifts))
    n = waggle.get("runs_seen") or RUNS
    decoded = waggle.get("decoded_bearing_deg")
    if decoded is not None:
        against = circular_mean(flown[-n:])
        print(
            f"  decoded {decoded:.1f}° from {n} runs: {signed(decoded - bearing):+.1f}° off the place, "
            f"{signed(decoded - against):+.1f}° off the last {n} runs flown ({against:.1f}°)"
        )


def main(args):
    if not args or len(args) % 2:
        sys.exit(__doc__)
    for demo, truth in zip(args[::2], args[1::2]):
        analyse(demo, truth)


if __name__ == "__main__":
    main(sys.argv[1:])

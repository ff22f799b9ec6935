"""A separate Python process that streams a circle reference into a running fleet (the live
test's client): ``stream_circle.py FLEET ENDPOINT ROBOT REFERENCE X0 Y0 RADIUS OMEGA RATE``.

It waits for the run's Start and the robot's first state (so the controller has held x0
for a tick and reports ``reference-stale`` then ``reference-resumed``), streams
x_ref(t) = c + r (cos ωt, sin ωt) with c = x0 − (r, 0) (so x_ref(0) = x0) until the run
is stopped, and prints the number of samples it sent.
"""

import math
import sys

from ppc_fleet import Fleet

TIMEOUT = 60.0


def main() -> int:
    fleet, endpoint, robot, reference = sys.argv[1:5]
    x0, y0, r, omega, rate = (float(a) for a in sys.argv[5:10])
    cx, cy = x0 - r, y0

    def circle(t: float):
        c, s = math.cos(omega * t), math.sin(omega * t)
        return [cx + r * c, cy + r * s, 0.0], [-r * omega * s, r * omega * c, 0.0]

    with Fleet(fleet, connect=[endpoint], open_timeout=TIMEOUT) as f:
        start = f.clock.wait_start(TIMEOUT)
        if start is None:
            print(f"no Start on {f.key('run')} within {TIMEOUT} s", file=sys.stderr)
            return 1
        with f.states(robot, idle_timeout=TIMEOUT) as states:
            first = next(states, None)
        if first is None:
            print(f"no state of {robot} within {TIMEOUT} s", file=sys.stderr)
            return 1
        sent = f.stream_reference(reference, circle, rate, until_stop=True)
        print(f"run {start.run_id}: first state seq {first.seq}, sent {sent} samples", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The loop stage as a mission meets it: loop formation from a gathered swarm.

A mission's loop stage starts where aggregation left the robots: packed together, somewhere
in the mission's arena. This runs loop formation alone from such a start (``packed_positions``:
a triangular grid of side 0.52 round a point, random roles, the mission's ``home_leash`` of
1) in the mission's arena for N robots (grown for the 11 catalogue shapes), samples the
founder's loop every ``--every`` simulated seconds while it grows, and prints each sample
(robots on the loop, turning number, simple or not) and one summary line per run. Only a
loop of turning 1 can be reshaped, and a loop that crosses itself on the way may end wound
round twice: issue 14 found both at 1,000 robots (at the centre, then near a corner).

    python bench/loop_gathered.py [--robots 1000] [--seeds 0,1] [--at centre|corner|X,Y]
                                  [--every 50] [--until 2000] [--set FIELD=VALUE ...]

``--at corner`` puts the disc's centre at (25 N / 1000, 25 N / 1000) for N robots (at least
the disc's own radius plus one from both walls). ``--set`` overrides a
:class:`LoopFormationParams` field (for example ``--set insert_beside=false`` or ``--set
drift_follow=0`` to see a fix's effect). Nothing is asserted (figures, not tests); at 1,000
robots a run takes three to four minutes of wall time on the 2-core machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

from protocols.loop_formation.protocol import LoopFormationParams
from protocols.loop_formation.run import packed_positions, run_loop_formation
from protocols.missions.run import mission_config
from swarm_des.config import SwarmConfig
from swarm_des.shapes import CATALOGUE, catalogue_shape


def _centre(at: str, robots: int, side: float) -> tuple[float, float]:
    if at == "centre":
        return side / 2, side / 2
    if at == "corner":
        radius = math.sqrt(robots * 0.52**2 * math.sqrt(3) / 2 / math.pi)
        c = max(25.0 * robots / 1000.0, radius + 1.0)
        return c, c
    try:
        x, y = (float(v) for v in at.split(","))
    except ValueError:
        raise SystemExit(f"--at: expected centre, corner or X,Y; got {at!r}") from None
    if not (0.0 < x < side and 0.0 < y < side):
        raise SystemExit(f"--at: ({x}, {y}) is outside the {side} x {side} arena")
    return x, y


def _params(overrides: list[str]) -> LoopFormationParams:
    fields = {f.name: f for f in dataclasses.fields(LoopFormationParams)}
    values: dict[str, object] = {"home_leash": 1.0}
    for item in overrides:
        name, sep, raw = item.partition("=")
        if not sep or name not in fields:
            raise SystemExit(
                f"--set: expected FIELD=VALUE, a LoopFormationParams field; got {item!r}"
            )
        kind = str(fields[name].type)
        if kind not in ("bool", "float"):
            raise SystemExit(f"--set {name}: only number and true/false fields can be set")
        if kind == "bool":
            if raw.lower() not in ("true", "false"):
                raise SystemExit(f"--set {name}: expected true or false; got {raw!r}")
            values[name] = raw.lower() == "true"
        else:
            try:
                values[name] = float(raw)
            except ValueError:
                raise SystemExit(f"--set {name}: expected a number; got {raw!r}") from None
    return LoopFormationParams(**values)  # type: ignore[arg-type]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=1000)
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--at", default="centre", help="centre, corner or X,Y")
    ap.add_argument("--every", type=float, default=50.0, help="seconds between samples")
    ap.add_argument("--until", type=float, default=2000.0, help="simulated-time cap")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    args = ap.parse_args(argv)
    n = args.robots
    side = mission_config(n, [catalogue_shape(k, n) for k in CATALOGUE]).arena[0]
    centre = _centre(args.at, n, side)
    params = _params(args.set)
    config = SwarmConfig(robots=n, arena=(side, side), dormant=(0.0, 0.0))
    print(f"{n} robots packed at ({centre[0]:.1f}, {centre[1]:.1f}) in the {side} x {side} arena")
    for seed in (int(s) for s in args.seeds.split(",")):
        positions = packed_positions(
            n, centre, params.spacing, rng=np.random.default_rng([seed, 7])
        )
        wall = time.perf_counter()
        out = run_loop_formation(
            n, seed=seed, config=config, params=params, positions=positions,
            until=args.until, sample_every=args.every,
        )  # fmt: skip
        wall = time.perf_counter() - wall
        for s in out.samples:
            print(
                f"  seed {seed}  t {s.time:7.1f}  on loop {s.size:5d}  turning {s.turning:2d}"
                f"  simple {s.simple}"
            )
        grown = [s for s in out.samples if s.size > 2]
        bad = [s for s in grown if s.turning != 1 or not s.simple]
        formed = f"{out.observer_time:.1f} s" if out.observer_time is not None else "never"
        print(
            f"seed {seed}: formed {formed}, final turning {out.turning}, simple {out.simple}, "
            f"sides {out.sides[0]:.2f}/{out.sides[1]:.2f}/{out.sides[2]:.2f}, "
            f"{len(bad)} of {len(grown)} samples not simple or not turning 1, wall {wall:.1f} s",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""A property-testing kit for swarm protocols.

* :class:`FakeContext` (and its :class:`FakeTimer` handles): unit-test a protocol's
  handlers with no simulator.
* Strategies (Hypothesis): connected :func:`placements` (triangle grid, line, loop,
  random geometric; size and diameter bounds), :func:`radio_configs`,
  :func:`fault_plans` (crashes of non-cut or any robots, partitions that heal, loss
  bursts), :func:`swarm_configs`.
* :class:`HypothesisSchedule`: a schedule source backed by ``st.data()`` that lets
  Hypothesis lose, delay and duplicate chosen message copies, so that a failing example
  shrinks to a few perturbed copies; it prints as a readable schedule and replays exactly
  (``Simulation(schedule=...)``, ``swarm-des replay-schedule``).
* Checkers: :func:`check_agreement`, :func:`check_validity`, :func:`check_integrity`,
  :func:`check_termination`, :class:`CommitWatch` (no commit before agreement),
  :func:`check_roles`, :func:`check_messages`; :func:`require` asserts them together.

Hypothesis is needed only by the strategies and :class:`HypothesisSchedule`, and is
imported when they are used. See ``docs/property-testing.md``.
"""

# the modules' public names, re-exported (each module's __all__ is the list)
from swarm_des.testing import checkers, fake, sources, strategies
from swarm_des.testing.checkers import *  # noqa: F403
from swarm_des.testing.fake import *  # noqa: F403
from swarm_des.testing.sources import *  # noqa: F403
from swarm_des.testing.strategies import *  # noqa: F403

__all__ = sorted([*checkers.__all__, *fake.__all__, *sources.__all__, *strategies.__all__])

"""Role assignment on a loop by one wave: roles are the loop order, counted from a root.

On a closed loop whose robots know their left and right neighbours, a bijection of roles in
loop order needs no negotiation: the root (robot 0, a design parameter as the consensus root
is) takes role 0 and sends a token to its right; the robot that receives it from its left
after h hops takes role h and passes it on. The token is relayed hop by hop reliably
(:mod:`protocols.blocks.ring`); the last robot does not send it back to the root.

This is the ``loop-first`` mission's role stage; the reference's demo 2 instead runs a
shifted-distribution consensus on the loop (each neighbour's vector rotated one role), which ends
in the same kind of assignment (roles in loop order up to a common offset).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from protocols.base import Context
from protocols.blocks.ring import RingAck, RingRelay, RingToken

__all__ = ["RingRoles"]


class RingRoles:
    """One robot's part in the role wave.

    Parameters
    ----------
    left, right : int
        Loop neighbours.
    root : bool
        Whether this robot starts the wave (and takes role 0).
    on_role : callable
        ``on_role(ctx, role)`` once the robot has its role.
    """

    def __init__(
        self,
        left: int,
        right: int,
        root: bool,
        on_role: Callable[[Context, int], None],
        rto: float = 0.1,
    ) -> None:
        self.left, self.right, self.root = left, right, root
        self.on_role = on_role
        self.role = -1
        self.relay = RingRelay("roles", rto)

    @property
    def hop_pending(self) -> bool:
        """Whether this robot's last wave hop still waits for its acknowledgement."""
        return self.relay.pending is not None

    def start(self, ctx: Context) -> None:
        """The root takes role 0 and starts the wave."""
        ctx.set_state("ring-roles")
        if self.root:
            self.role = 0
            self.relay.start(ctx, self.right, "roles")
            ctx.record("ring_role", role=0)
            self.on_role(ctx, 0)

    def tick(self, ctx: Context) -> None:
        """Nothing to do between messages (robots stand still)."""

    def message(self, ctx: Context, sender: int, msg: Any) -> bool:
        """Handle the wave's token and acks."""
        if not isinstance(msg, RingToken | RingAck) or msg.channel != self.relay.channel:
            return False
        token = self.relay.receive(ctx, sender, msg)
        if token is None or token.origin == ctx.id or self.role >= 0:
            return True
        self.role = token.hops
        ctx.record("ring_role", role=self.role)
        if self.right != token.origin:
            self.relay.forward(ctx, self.right, token)
        self.on_role(ctx, self.role)
        return True

    def timer(self, ctx: Context, name: str, data: Any) -> bool:
        """Retransmission of an unacknowledged hop."""
        if name == self.relay.timer_name:
            self.relay.retransmit(ctx, self.right)
            return True
        return False

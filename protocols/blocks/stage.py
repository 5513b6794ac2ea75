"""A stage of a mission as a robot's whole protocol.

Stages (loop formation, reshaping, ...) are objects with ``start``, ``tick``, ``message``
and ``timer`` methods, so a mission can run them one after another in one robot. This
wrapper runs a single stage as a :class:`~protocols.base.Protocol` on its own.
"""

from __future__ import annotations

from typing import Any

from protocols.base import Context, Protocol

__all__ = ["StageProtocol"]


class StageProtocol(Protocol):
    """Runs a stage object as the robot's protocol.

    Parameters
    ----------
    stage : object, optional
        The stage; subclasses may set ``self.stage`` themselves instead.
    """

    stage: Any

    def __init__(self, stage: Any = None) -> None:
        if stage is not None:
            self.stage = stage

    @property
    def hop_pending(self) -> bool:
        """Whether the stage's last wave hop still waits for its acknowledgement.

        A mission must not close a stage before then: closing cancels the retransmission.
        """
        return self.stage.hop_pending

    def on_start(self, ctx: Context) -> None:
        self.stage.start(ctx)

    def on_tick(self, ctx: Context) -> None:
        self.stage.tick(ctx)

    def on_message(self, ctx: Context, sender: int, msg: Any) -> None:
        self.stage.message(ctx, sender, msg)

    def on_timer(self, ctx: Context, name: str, data: Any) -> None:
        self.stage.timer(ctx, name, data)

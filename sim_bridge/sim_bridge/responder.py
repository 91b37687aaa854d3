"""A trivial learner: answers every Observation and every non-final Transition at once.

Used by the throughput benchmark (in its own process) and by the tests. Its actions follow the
same deterministic formula as the Rust wire peer, so a test can recompute what the bridge had to
apply: ``action[i] = low[i] + (high[i] - low[i]) * (0.5 + 0.4 * sin(0.37 * step + 1.3 * i + env_id))``.
"""

import json
import math
import sys
import time
from collections.abc import Callable

from . import msgs
from .bridge import TOPIC_ACTION, TOPIC_ENV_SPEC, TOPIC_OBSERVATION, TOPIC_TRANSITION
from .transport import Qos, Transport


def probe_action(low, high, env_id: int, step: int) -> list[float]:
    return [
        lo + (hi - lo) * (0.5 + 0.4 * math.sin(0.37 * step + 1.3 * i + env_id))
        for i, (lo, hi) in enumerate(zip(low, high, strict=True))
    ]


class Responder:
    def __init__(self, transport: Transport, echo: Callable[[dict], None] | None = None):
        self._transport = transport
        self._echo = echo
        self._spec_sub = transport.subscription(TOPIC_ENV_SPEC, msgs.EnvSpec, Qos.LATCHED)
        self._observation_sub = transport.subscription(TOPIC_OBSERVATION, msgs.Observation, Qos.STREAM)
        self._transition_sub = transport.subscription(TOPIC_TRANSITION, msgs.Transition, Qos.STREAM)
        self._action_pub = transport.publisher(TOPIC_ACTION, msgs.Action, Qos.STREAM)
        self.spec: msgs.EnvSpec | None = None
        self.transitions = 0
        self._pending: list = []

    def _print(self, topic: str, key: str, message) -> None:
        if self._echo is not None:
            self._echo({"topic": topic, key: msgs.to_dict(message)})

    def _answer(self, env_id: int, episode: int, step: int) -> None:
        action = msgs.Action(
            header=msgs.header_at(time.time_ns()),
            env_id=env_id,
            episode=episode,
            step=step,
            action=probe_action(self.spec.action_low, self.spec.action_high, env_id, step),
        )
        self._action_pub.publish(action)
        self._print(TOPIC_ACTION, "sent", action)

    def spin_once(self, timeout_s: float = 0.1) -> None:
        self._transport.wait(timeout_s)
        for spec in self._spec_sub.take():
            self.spec = spec
            self._print(TOPIC_ENV_SPEC, "msg", spec)
        self._pending.extend(self._observation_sub.take())
        self._pending.extend(self._transition_sub.take())
        # The bridge publishes once it matched our writer; our writer matches its reader on its
        # own, maybe later, and an action published before that is lost (a 5 s timeout).
        if self.spec is None or self._action_pub.subscriber_count() == 0:
            return
        pending, self._pending = self._pending, []
        for message in pending:
            if isinstance(message, msgs.Observation):
                self._print(TOPIC_OBSERVATION, "msg", message)
                self._answer(message.env_id, message.episode, 0)
            else:
                self._print(TOPIC_TRANSITION, "msg", message)
                self.transitions += 1
                if not (message.terminal or message.truncated):
                    self._answer(message.env_id, message.episode, message.step + 1)


def echo_json_line(record: dict) -> None:
    sys.stdout.write(json.dumps(record) + "\n")
    sys.stdout.flush()
